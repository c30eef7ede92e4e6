"""Outputs and options are checked before any work, and user errors never end in a traceback.

One table over every command that writes: each bad output path or option is refused with exit 2
and one line naming the option or file, nothing is written, and the work (training, simulating,
loading a model or the data) never starts: those functions are replaced by ones that fail the test.
"""

from __future__ import annotations

import errno
import os

import pytest
from typer.testing import CliRunner

from graspkit import console as common
from graspkit.cli.main import app
from graspkit.io.errors import DataFormatError

runner = CliRunner()

#: the functions that do each command's work: none of them may run when an output is bad
WORK = [
    "graspkit.material.train.train_material", "graspkit.grasp.train.train", "graspkit.points.train.train",
    "graspkit.verify.train.train_verifier", "graspkit.verify.train.plan_training", "graspkit.verify.data.load_many",
    "graspkit.sim.material_images.write_material_dataset", "graspkit.sim.tabletop.write_scenes",
    "graspkit.points.simulate.simulate", "graspkit.scene.simulate.write_scene_set",
    "graspkit.sim.container.simulate_dataset", "graspkit.material.predict.MaterialClassifier.load",
    "graspkit.grasp.inference.GraspPredictor.load", "graspkit.points.predict.Predictor.load",
    "graspkit.verify.predict.Verifier.load", "graspkit.grasp.sample.find_samples",
    "graspkit.grasp.export.export_bundle_onnx", "graspkit.grasp.extract.set_extraction",
    "graspkit.io.pointcloud.read_cloud", "graspkit.io.container_scans.read_scans",
    "graspkit.verify.search.open_storage", "graspkit.scene.evaluate.evaluate_scene_dir",
    "graspkit.cli.demo.run_demo",
]


@pytest.fixture
def no_work(monkeypatch):
    def started(*args, **kwargs):
        raise AssertionError("the command started its work before checking its outputs")

    for target in WORK:
        monkeypatch.setattr(target, started)


@pytest.fixture
def paths(tmp_path):
    """A regular file, a path under it (fails even for root), an existing folder, an empty one."""
    (tmp_path / "file.txt").write_text("keep me\n")
    (tmp_path / "folder").mkdir()
    (tmp_path / "ckpt").mkdir()
    (tmp_path / "table.tsv").mkdir()  # a folder named like a file output
    (tmp_path / "scenes" / "scene_0000").mkdir(parents=True)
    (tmp_path / "scenes" / "scene_0000" / "scene.json").write_text("{}")
    return tmp_path


def _snapshot(root) -> dict[str, bytes | None]:
    return {str(p.relative_to(root)): (p.read_bytes() if p.is_file() else None) for p in sorted(root.rglob("*"))}


FILE, UNDER, DIR = "{file}", "{file}/sub", "{folder}"

#: (command before the output, option, kind of output, what the command needs besides)
OUTPUTS = [
    (["material", "simulate", "--n", "2"], "--out", "dir", []),
    (["material", "train", "data"], "--out", "dir", []),
    (["material", "train", "data", "--out", "m"], "--checkpoint-dir", "dir", []),
    (["material", "eval", "data"], "--out", "file", []),
    (["material", "eval", "data"], "--png", "file", []),
    (["material", "eval", "data"], "--reliability", "file", []),
    (["material", "export"], "--out", "file", []),
    (["grasp", "simulate", "--n", "1"], "--out", "dir", []),
    (["grasp", "train", "data"], "--out", "dir", []),
    (["grasp", "train", "data", "--out", "m"], "--checkpoints", "dir", []),
    (["grasp", "eval", "data", "--format", "jacquard"], "--out", "file", []),
    (["grasp", "eval", "data", "--format", "jacquard"], "--vis", "dir", []),
    (["grasp", "export", "--model", "m"], "--out", "file", []),
    (["points", "simulate", "--kind", "conveyor", "--n", "1"], "--out", "dir", []),
    (["points", "train", "data", "--kind", "conveyor", "--val", "v"], "--out", "dir", []),
    (["points", "train", "data", "--kind", "conveyor", "--val", "v", "--out", "m"], "--checkpoint-dir", "dir", []),
    (["points", "eval", "data"], "--out", "file", []),
    (["points", "eval", "data"], "--png", "file", []),
    (["points", "predict", "image.png"], "--out", "dir", []),
    (["points", "export"], "--out", "file", []),
    (["scene", "segment", "cloud.pcd"], "--labels", "file", []),
    (["scene", "plan", "cloud.pcd"], "--png", "file", []),
    (["scene", "simulate", "--n", "1"], "--out", "dir", []),
    (["scene", "eval", "{scenes}"], "--out", "file", []),
    (["verify", "simulate", "--n", "1"], "--out", "dir", []),
    (["verify", "train", "data"], "--out", "dir", []),
    (["verify", "train", "data", "--out", "m"], "--checkpoint-dir", "dir", []),
    (["verify", "eval", "data"], "--out", "dir", []),
    (["verify", "search", "--data", "d"], "--out", "file", []),
    (["verify", "export"], "--out", "file", []),
    (["demo"], "--out", "dir", []),
]


def _cases():
    for cmd, option, kind, extra in OUTPUTS:
        bad = [(FILE, "is not a folder"), (UNDER, "is a file, not a folder")] if kind == "dir" else \
              [(DIR, "is a folder, expected a file"), (UNDER, "is a file, not a folder")]
        for value, fragment in bad:
            yield pytest.param([*cmd, option, value, *extra], option, fragment,
                               id=f"{' '.join(cmd[:2])} {option} {'under-a-file' if value == UNDER else kind}")
    # positional outputs
    yield pytest.param(["verify", "convert", "src.tsv", FILE], "DST", "is not a folder", id="verify convert DST dir")
    yield pytest.param(["verify", "convert", "src.tsv", "table.tsv"], "DST", "is a folder",
                       id="verify convert DST.tsv folder")
    yield pytest.param(["verify", "convert", "src.tsv", UNDER + ".tsv"], "DST", "is a file, not a folder",
                       id="verify convert DST under-a-file")
    yield pytest.param(["grasp", "configure", FILE, "--sigma", "1"], "MODEL", "is not a model folder",
                       id="grasp configure MODEL file")
    yield pytest.param(["grasp", "configure", "{folder}/missing", "--sigma", "1"], "MODEL", "no such model folder",
                       id="grasp configure MODEL missing")
    yield pytest.param(["verify", "search", "--data", "d", "--storage", "sqlite:///" + UNDER], "--storage",
                       "is a file, not a folder", id="verify search --storage under-a-file")


def _fill(args, root):
    return [a.format(file=root / "file.txt", folder=root / "folder", scenes=root / "scenes") for a in args]


@pytest.mark.parametrize("args, option, fragment", list(_cases()))
def test_bad_output_is_refused_before_any_work(args, option, fragment, paths, no_work, monkeypatch):
    monkeypatch.chdir(paths)
    before = _snapshot(paths)
    res = runner.invoke(app, _fill(args, paths))
    assert res.exit_code == 2, res.output
    text = " ".join(res.output.split())
    assert option in text and fragment in text, text
    assert text.count("error:") == 1 and "Traceback" not in text
    assert _snapshot(paths) == before  # nothing written, nothing created


@pytest.mark.parametrize("args, fragment", [
    (["material", "train", "data", "--out", "m", "--resume"], "--resume needs --checkpoint-dir"),
    (["material", "train", "data", "--out", "m", "--resume", "--checkpoint-dir", "ckpt"],
     "no checkpoint to continue from in --checkpoint-dir ckpt"),
    (["points", "train", "data", "--kind", "conveyor", "--val", "v", "--out", "m", "--resume"],
     "--resume needs --checkpoint-dir"),
    (["points", "train", "data", "--kind", "conveyor", "--val", "v", "--out", "m", "--pipeline", "two-stage",
      "--resume", "--checkpoint-dir", "ckpt"], "ckpt/stage1/last/state.json or ckpt/stage2/last/state.json"),
    (["verify", "train", "data", "--out", "m", "--resume", "--checkpoint-dir", "ckpt"],
     "no checkpoint to continue from"),
    (["grasp", "train", "data", "--out", "m", "--resume"], "in --checkpoints m/checkpoints"),
    (["grasp", "train", "data", "--out", "m", "--resume", "--checkpoints", "ckpt"], "ckpt/last/state.json"),
], ids=lambda v: " ".join(v[:2]) if isinstance(v, list) else None)
def test_resume_without_a_checkpoint_is_refused(args, fragment, paths, no_work, monkeypatch):
    monkeypatch.chdir(paths)
    res = runner.invoke(app, args)
    assert res.exit_code == 2, res.output
    assert fragment in " ".join(res.output.split())
    assert not (paths / "m").exists()


def test_resume_with_a_checkpoint_goes_on_to_train(paths, monkeypatch):
    import graspkit.material.train as mt

    (paths / "ckpt" / "last").mkdir()
    (paths / "ckpt" / "last" / "state.json").write_text("{}")
    seen = {}

    def fake_train(data, out, classes, settings, device, checkpoint_dir, resume, command, init=None):
        seen.update(resume=resume, checkpoint_dir=checkpoint_dir)
        return {"test_per_class": {}, "test_accuracy": 1.0}

    monkeypatch.setattr(mt, "train_material", fake_train)
    monkeypatch.chdir(paths)
    res = runner.invoke(app, ["material", "train", "data", "--out", "m", "--resume", "--checkpoint-dir", "ckpt",
                              "--json"])
    assert res.exit_code == 0, res.output
    assert seen == {"resume": True, "checkpoint_dir": paths.joinpath("ckpt").relative_to(paths)}


@pytest.mark.parametrize("args, option", [
    (["material", "simulate", "--out", "o", "--n", "0"], "--n"),
    (["material", "train", "data", "--out", "m", "--epochs", "0"], "--epochs"),
    (["material", "train", "data", "--out", "m", "--batch-size", "0"], "--batch-size"),
    (["grasp", "simulate", "--out", "o", "--n", "0"], "--n"),
    (["grasp", "train", "data", "--out", "m", "--epochs", "0"], "--epochs"),
    (["grasp", "train", "data", "--out", "m", "--input-size", "0"], "--input-size"),
    (["grasp", "train", "data", "--out", "m", "--lr", "-1"], "--lr"),
    (["grasp", "eval", "data", "--format", "jacquard", "--crop", "0"], "--crop"),
    (["points", "train", "data", "--kind", "conveyor", "--val", "v", "--out", "m", "--steps", "0"], "--steps"),
    (["points", "train", "data", "--kind", "conveyor", "--val", "v", "--out", "m", "--batch-size", "0"],
     "--batch-size"),
    (["points", "eval", "data", "--limit", "0"], "--limit"),
    (["points", "eval", "data", "--tolerance", "-1"], "--tolerance"),
    (["scene", "simulate", "--out", "o", "--n", "0"], "--n"),
    (["verify", "train", "data", "--out", "m", "--epochs", "0"], "--epochs"),
    (["verify", "search", "--data", "d", "--n-trials", "0"], "--n-trials"),
    (["verify", "search", "--data", "d", "--max-pairs", "0"], "--max-pairs"),
], ids=lambda v: " ".join(v[:2] + v[-2:]) if isinstance(v, list) else None)
def test_non_positive_options_are_refused(args, option, paths, no_work, monkeypatch):
    monkeypatch.chdir(paths)
    res = runner.invoke(app, args)
    assert res.exit_code == 2, res.output
    assert option in res.output
    assert not (paths / "m").exists() and not (paths / "o").exists()


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0, reason="root may write anywhere")
def test_read_only_folder_is_refused(paths, no_work):
    ro = paths / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        res = runner.invoke(app, ["material", "train", "data", "--out", str(ro / "m")])
        assert res.exit_code == 2 and "no permission to write in" in " ".join(res.output.split())
        res = runner.invoke(app, ["points", "eval", "data", "--out", str(ro / "r.json")])
        assert res.exit_code == 2 and "no permission" in res.output
    finally:
        ro.chmod(0o755)


def test_missing_parents_are_created_when_written(tmp_path):
    """A missing parent is no error: the output's folders are made when it is written."""
    res = runner.invoke(app, ["--seed", "1", "verify", "simulate", "--n", "1", "--out",
                              str(tmp_path / "a" / "b" / "sim"), "--json"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "a" / "b" / "sim" / "labels.csv").is_file()


# --- Ctrl-C ---------------------------------------------------------------------------------------

def test_ctrl_c_inside_a_command_is_one_line_and_exit_130_leaving_no_partial_file(tmp_path, monkeypatch):
    import graspkit.material.train as mt
    from graspkit.io.atomic import atomic_path

    out = tmp_path / "m"

    def interrupted_while_writing(data, out_, *args, **kwargs):
        out_.mkdir()
        with atomic_path(out_ / "weights.safetensors") as tmp:
            tmp.write_bytes(b"half a file")
            raise KeyboardInterrupt

    monkeypatch.setattr(mt, "train_material", interrupted_while_writing)
    res = runner.invoke(app, ["material", "train", str(tmp_path / "data"), "--out", str(out)])
    assert res.exit_code == 130, res.output
    assert res.output.strip() == "interrupted"
    assert list(out.iterdir()) == []  # the atomic writer removed its temporary file


def test_ctrl_c_outside_user_errors_is_exit_130_too(monkeypatch):
    def ctrl_c(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(common, "data_paths", ctrl_c)  # called before the command's user_errors block
    res = runner.invoke(app, ["verify", "eval", "data"])
    assert res.exit_code == 130 and res.output.strip() == "interrupted", res.output


# --- errors of the machine and of files: one line naming the file -----------------------------------

@pytest.mark.parametrize("exc, expected", [
    (PermissionError(errno.EACCES, "Permission denied", "/data/x.tsv"), "/data/x.tsv: Permission denied"),
    (IsADirectoryError(errno.EISDIR, "Is a directory", "/data/x"), "/data/x: Is a directory"),
    (NotADirectoryError(errno.ENOTDIR, "Not a directory", "/f/x"), "/f/x: Not a directory"),
    (FileNotFoundError(errno.ENOENT, "No such file or directory", "a.png"), "a.png: No such file or directory"),
    (FileNotFoundError("data: no such folder"), "data: no such folder"),
    (OSError(errno.ENOSPC, "No space left on device"), "No space left on device"),
    (FileExistsError("m: exists and is not a folder"), "m: exists and is not a folder"),
    (DataFormatError("bad", path="f.tsv", line=3), "f.tsv, line 3: bad"),
    (UnicodeDecodeError("utf-8", b"ab\xe9", 2, 3, "invalid continuation byte"),
     "input is not utf-8 text (byte 0xe9 at offset 2)"),
])
def test_user_error_messages(exc, expected):
    assert common.user_error_message(exc).startswith(expected)


@pytest.mark.parametrize("exc", [OSError(errno.EIO, "Input/output error"), TypeError("a bug"), KeyError("k")])
def test_bugs_keep_their_traceback(exc):
    assert common.user_error_message(exc) is None
    with pytest.raises(type(exc)):
        with common.user_errors():
            raise exc


def test_os_error_in_a_command_is_one_line(tmp_path, monkeypatch):
    import graspkit.material.train as mt

    def denied(*args, **kwargs):
        raise PermissionError(errno.EACCES, "Permission denied", str(tmp_path / "data" / "a.png"))

    monkeypatch.setattr(mt, "train_material", denied)
    res = runner.invoke(app, ["material", "train", str(tmp_path / "data"), "--out", str(tmp_path / "m")])
    assert res.exit_code == 2 and "a.png: Permission denied" in " ".join(res.output.split())


# --- text that is not UTF-8, binary garbage, ASCII PCD values that are not numbers ------------------

def test_latin1_table_names_file_and_line(tmp_path):
    bad = tmp_path / "table.tsv"
    bad.write_bytes("seq_num\tcomment\n1\tcaf\u00e9\n".encode("latin-1"))
    res = runner.invoke(app, ["verify", "check", str(bad)])
    assert res.exit_code == 2, res.output
    text = " ".join(res.output.split())
    assert "table.tsv, line 2: not UTF-8 text: byte 0xe9" in text and "Latin-1" in text
    assert "codec" not in text


def test_binary_where_text_is_expected_names_the_file(tmp_path):
    from graspkit.io.jsonfile import read_json_file

    bad = tmp_path / "config.json"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR")
    with pytest.raises(DataFormatError, match="config.json.*binary data where text is expected"):
        read_json_file(bad, "scene config")
    res = runner.invoke(app, ["scene", "segment", str(tmp_path / "cloud.pcd"), "--config", str(bad)])
    assert res.exit_code == 2 and "config.json" in res.output and "binary" in res.output


def test_latin1_grasp_labels_name_file_and_line(tmp_path):
    from graspkit.io.jacquard import read_grasps_txt

    bad = tmp_path / "0_a_grasps.txt"
    bad.write_bytes(b"1;2;3;4;5\n1;2;3;4;5\xb0\n")
    with pytest.raises(DataFormatError, match=r"0_a_grasps.txt, line 2: not UTF-8 text"):
        read_grasps_txt(bad)


def _ascii_pcd(path, rows):
    head = ["# .PCD v0.7", "VERSION 0.7", "FIELDS x y z", "SIZE 4 4 4", "TYPE F F F", "COUNT 1 1 1",
            f"WIDTH {len(rows)}", "HEIGHT 1", "VIEWPOINT 0 0 0 1 0 0 0", f"POINTS {len(rows)}", "DATA ascii"]
    path.write_text("\n".join(head + rows) + "\n")
    return path


def test_ascii_pcd_line_that_is_not_numbers_is_refused(tmp_path):
    from graspkit.io.pointcloud import read_cloud_file

    bad = _ascii_pcd(tmp_path / "bad.pcd", ["0.1 0.2 0.3", "abc def ghi", "0.4 0.5 0.6"])
    with pytest.raises(DataFormatError, match=r"bad.pcd, line 13, field 'x': not a number: 'abc'"):
        read_cloud_file(bad)
    short = _ascii_pcd(tmp_path / "short.pcd", ["0.1 0.2 0.3", "0.1 0.2", "0.4 0.5 0.6"])
    with pytest.raises(DataFormatError, match=r"short.pcd, line 13: expected 3 values"):
        read_cloud_file(short)
    res = runner.invoke(app, ["scene", "segment", str(bad)])
    assert res.exit_code == 2 and "bad.pcd, line 13" in " ".join(res.output.split())
    # numbers, nan (no return) included, still read
    good = read_cloud_file(_ascii_pcd(tmp_path / "good.pcd", ["0.1 0.2 0.3", "nan nan nan", "0.4 0.5 0.6"]))
    assert len(good) == 3 and good.points[2].tolist() == pytest.approx([0.4, 0.5, 0.6])


def test_scene_eval_reports_skipped_sub_folders(tmp_path, monkeypatch):
    import graspkit.scene.evaluate as se

    (tmp_path / "scene_0000").mkdir()
    (tmp_path / "scene_0000" / "scene.json").write_text("{}")
    (tmp_path / "notes").mkdir()
    seen = []
    monkeypatch.setattr(se, "evaluate_scene_dir", lambda d, cfg, seed: seen.append(d) or "score")
    monkeypatch.setattr(se, "summarise", lambda scores: {"scenes": len(scores)})
    res = runner.invoke(app, ["scene", "eval", str(tmp_path), "--json"])
    assert res.exit_code == 0, res.output
    assert "1 sub-folders skipped" in " ".join(res.output.split())
    import json

    doc = json.loads(res.stdout)
    assert doc["skipped"] == [{"path": str(tmp_path / "notes"), "reason": "no scene.json"}]


def test_grasp_export_into_a_bundle_checks_the_bundle_first(tmp_path):
    """Without --out the export goes into the bundle: a --model that is a file is refused before
    any network is loaded."""
    (tmp_path / "m").write_text("not a bundle")
    res = runner.invoke(app, ["grasp", "export", "--model", str(tmp_path / "m")])
    flat = res.output.replace("\n", "")
    assert res.exit_code == 2 and str(tmp_path / "m") in flat and "not a model bundle folder" in flat
    assert res.output.count("error:") == 1 and "Traceback" not in res.output
