"""Fault table of issue 15 ("Figures"): what a hostile but fair new user gets from broken input.

Every case runs one ``graspkit`` command on a deliberately broken variant of simulated data (or
on the valid data, for the control cases) and is classified:

* ``ok``        a control case (valid input) that succeeded (exit 0);
* ``clear``     refused (non-zero exit) with an ``error: ...`` line, no traceback, and the message
                names the faulty file or field; or, where refusing is not the only right answer,
                exit 0 with an explicit "no result" state (verify's ``outcome: "unknown"`` with a
                reason, no grasps / no points, a counted skip naming the file);
* ``vague``     non-zero exit without traceback, but the message names neither the file nor field;
* ``traceback`` a Python exception escaped (a user error must never show one);
* ``silent``    exit 0 although the data is broken (a wrong or over-confident answer);
* ``control-failed`` a control case that did not succeed (the harness or graspkit is wrong);
* ``skipped``   not meaningful here (e.g. permission checks when running as root), with a reason.

For every refused run the output paths the command was given are compared before and after:
a changed or newly created path (or a new hidden temporary file next to it) is a partial-output
violation. Train commands use tiny settings; a refusal must come before training, so the seconds
per case are recorded.

The CLI runs in-process (``typer.testing.CliRunner``), milliseconds per case after the first
import; only the Ctrl-C cases start a ``graspkit`` subprocess. Simulated inputs are cached in
``--work`` (default ./runs/faults/base); broken variants are rebuilt on every run under
``--work``/cases.

Run: PYTHONPATH=src .venv/bin/python benchmarks/faults.py [--only JOB] [--json FILE] [--work DIR]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time
import traceback as tb
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional

os.environ.setdefault("COLUMNS", "400")  # no wrapping of long paths in messages
os.environ.setdefault("NO_COLOR", "1")

import numpy as np  # noqa: E402

JOBS = ("verify", "grasp", "points", "scene", "material")
CLASSES = ("ok", "clear", "vague", "traceback", "silent", "control-failed", "skipped")
IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0
HAS_CUDA: Optional[bool] = None
SHIPPED = Path(__file__).resolve().parents[1] / "src" / "graspkit" / "models"
RUNNER: Any = None
APP: Any = None
BASE: Path = Path("runs/faults/base")


# ---------------------------------------------------------------------------------------------------
# cases


@dataclass
class Case:
    job: str
    group: str                      # fault class (file, values, model, options, output, ...)
    fault: str                      # what is broken, in words
    args: list[str]                 # graspkit arguments (global options first)
    names: tuple[str, ...] = ()     # the message must contain one of these (file or field name)
    control: bool = False
    watch: tuple[Path, ...] = ()    # output paths that a refused run must leave untouched
    accept: Optional[Callable[[Any], Optional[str]]] = None  # exit 0: explicit "no result"? -> reason
    skip: Optional[str] = None
    sigint_after: Optional[float] = None  # run as a subprocess and send SIGINT after this many s
    isolate: bool = False           # run as a subprocess under a 6 GiB address-space limit (memory hazards)
    tolerated: bool = False         # valid input with an oddity: success (ok) or a clear refusal are both right


@dataclass
class Outcome:
    job: str
    group: str
    fault: str
    command: str
    cls: str
    exit_code: Optional[int]
    line: str
    seconds: float
    partial_output: bool
    note: str = ""


# ---------------------------------------------------------------------------------------------------
# helpers: files


def write(path: Path, data: bytes | str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(data, str):
        data = data.encode("utf-8")
    path.write_bytes(data)
    return path


def garbage(n: int = 4096, seed: int = 1) -> bytes:
    return np.random.default_rng(seed).integers(0, 256, n, dtype=np.uint8).tobytes()


def truncate_copy(src: Path, dst: Path, frac: float = 0.5) -> Path:
    data = src.read_bytes()
    return write(dst, data[: max(1, int(len(data) * frac))])


def bitflip_copy(src: Path, dst: Path) -> Path:
    data = bytearray(src.read_bytes())
    for k in range(8):  # flip a few bits in the middle (inside the tensor data)
        data[len(data) // 2 + 997 * k] ^= 0x10
    return write(dst, bytes(data))


def png(path: Path, img: np.ndarray) -> Path:
    import cv2

    path.parent.mkdir(parents=True, exist_ok=True)
    if img.ndim == 3 and img.shape[2] == 3:
        img = img[:, :, ::-1]
    if not cv2.imwrite(str(path), img):
        raise RuntimeError(f"cannot write {path}")
    return path


def tiff(path: Path, depth: np.ndarray) -> Path:
    import cv2

    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), depth):
        raise RuntimeError(f"cannot write {path}")
    return path


def read_img(path: Path) -> np.ndarray:
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img.ndim == 3 and img.shape[2] == 3:
        img = img[:, :, ::-1]
    return img


def jdump(path: Path, obj: Any) -> Path:
    return write(path, json.dumps(obj, indent=1, allow_nan=True))


def jload(path: Path) -> Any:
    return json.loads(path.read_text())


def set_field(obj: dict, dotted: str, value: Any) -> dict:
    keys = dotted.split(".")
    cur = obj
    for k in keys[:-1]:
        cur = cur[k]
    cur[keys[-1]] = value
    return obj


def del_field(obj: dict, dotted: str) -> dict:
    keys = dotted.split(".")
    cur = obj
    for k in keys[:-1]:
        cur = cur[k]
    del cur[keys[-1]]
    return obj


def snapshot(paths: tuple[Path, ...]) -> Any:
    """State of each output path and of its parent's listing (to catch hidden temporary files)."""
    state = []
    for p in paths:
        if p.is_file():
            me: Any = ("file", hashlib.sha256(p.read_bytes()).hexdigest())
        elif p.is_dir():
            me = ("dir", sorted((str(q.relative_to(p)), q.stat().st_size, q.stat().st_mtime_ns)
                                for q in p.rglob("*")))
        elif p.exists():
            me = ("other",)
        else:
            me = None
        parent = sorted(q.name for q in p.parent.iterdir()) if p.parent.is_dir() else None
        state.append((str(p), me, parent))
    return state


# ---------------------------------------------------------------------------------------------------
# helpers: reading a command's output


def stdout_of(res: Any) -> str:
    try:
        return res.stdout
    except Exception:  # noqa: BLE001
        return res.output


def json_values(text: str) -> list[Any]:
    """Every JSON value in ``text``: the whole text, or JSON lines, or the part after the logs."""
    text = text.strip()
    out: list[Any] = []
    for candidate in (text, text[text.find("{"):] if "{" in text else ""):
        try:
            return [json.loads(candidate)]
        except ValueError:
            pass
    for line in text.splitlines():
        line = line.strip()
        if line.startswith("{"):
            try:
                out.append(json.loads(line))
            except ValueError:
                pass
    return out


def walk(obj: Any):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield k, v
            yield from walk(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from walk(v)


def reason_in(obj: Any) -> Optional[str]:
    for k, v in walk(obj):
        if k in ("reason", "reasons", "warning", "warnings", "no_result") and v:
            return f"{k}: {str(v)[:120]}"
    return None


def accept_verify_unknown(res: Any) -> Optional[str]:
    """verify predict: every pair answered outcome "unknown" with a reason."""
    rows = json_values(stdout_of(res))
    rows = [r for r in rows if isinstance(r, dict) and "outcome" in r]
    if rows and all(r.get("outcome") == "unknown" and r.get("reason") for r in rows):
        return f"outcome unknown: {rows[0]['reason']}"
    return None


def accept_check_rejects(res: Any) -> Optional[str]:
    """verify check: the broken states are reported (not kept) or skipped."""
    for obj in json_values(stdout_of(res)):
        if isinstance(obj, dict) and "counts" in obj:
            kept, states = obj["counts"].get("kept", 0), obj.get("states", 0)
            if obj.get("skipped") or (states and kept < states) or states == 0:
                return f"reported: {obj['counts']} skipped {obj.get('skipped')}"
    return None


def accept_empty(key: str) -> Callable[[Any], Optional[str]]:
    """Exit 0 with an empty answer list under ``key`` (every image), i.e. "nothing found"."""

    def check(res: Any) -> Optional[str]:
        objs = json_values(stdout_of(res))
        if not objs:
            return None
        lists = [v for k, v in walk(objs) if k == key and isinstance(v, list)]
        if lists and all(len(v) == 0 for v in lists):
            return f"no result ({key} empty){'; ' + reason_in(objs) if reason_in(objs) else ''}"
        return None

    return check


def accept_reason(res: Any) -> Optional[str]:
    objs = json_values(stdout_of(res))
    return reason_in(objs) if objs else None


def accept_unknown_material(res: Any) -> Optional[str]:
    for obj in json_values(stdout_of(res)):
        rows = obj.get("results", []) if isinstance(obj, dict) else []
        if rows and all(r.get("material") in (None, "unknown") for r in rows):
            return f"material unknown: {reason_in(rows) or ''}"
    return None


def accept_skip_reported(name: str) -> Callable[[Any], Optional[str]]:
    """An evaluation/training that skipped the broken item and said so (counted, naming it)."""

    def check(res: Any) -> Optional[str]:
        text = res.output
        if name and name in text:
            return f"skip reported naming {name}"
        for k, v in walk(json_values(stdout_of(res))):
            if isinstance(k, str) and ("skip" in k or "rejected" in k) and v not in (0, None, [], {}, False):
                return f"skip counted ({k}: {str(v)[:80]})"
        return None

    return check


def any_of(*checks: Callable[[Any], Optional[str]]) -> Callable[[Any], Optional[str]]:
    def check(res: Any) -> Optional[str]:
        for c in checks:
            r = c(res)
            if r:
                return r
        return None

    return check


# ---------------------------------------------------------------------------------------------------
# base data (cached)


def invoke(runner: Any, app: Any, args: list[str]) -> Any:
    return runner.invoke(app, [str(a) for a in args], catch_exceptions=True)


def build_base(base: Path, runner: Any, app: Any) -> None:
    stamp = base / "done.json"
    if stamp.is_file():
        return
    if base.exists():
        shutil.rmtree(base)
    base.mkdir(parents=True)
    steps = [
        ["verify", "simulate", "--n", "4", "--picks-min", "3", "--picks-max", "4", "--out", base / "v"],
        ["grasp", "simulate", "--n", "3", "--size", "224", "--out", base / "g"],
        ["points", "simulate", "--kind", "conveyor", "--n", "3", "--out", base / "pc"],
        ["points", "simulate", "--kind", "supports", "--n", "2", "--out", base / "ps"],
        ["scene", "simulate", "--n", "2", "--out", base / "s"],
        ["material", "simulate", "--n", "10", "--out", base / "m"],
    ]
    for args in steps:
        res = invoke(runner, app, args)
        if res.exit_code != 0:
            raise SystemExit(f"base data: graspkit {' '.join(map(str, args))} failed:\n{res.output}\n{res.exception}")
    # a small state table (3 states = 2 pairs) and its scan files
    seq = sorted((base / "v" / "sequences").glob("*.tsv"))[0]
    lines = seq.read_text(encoding="utf-8").splitlines(keepends=True)
    write(base / "vt.tsv", "".join(lines[:4]))
    res = invoke(runner, app, ["verify", "convert", base / "vt.tsv", base / "vscans"])
    if res.exit_code != 0:
        raise SystemExit(f"base data: verify convert failed: {res.output}")
    # one grasp sample as plain files, plus a Cornell folder made from it
    g = sorted((base / "g").glob("*/*_RGB.png"))[0]
    stem = g.name[: -len("_RGB.png")]
    rgb = read_img(g)
    depth = read_img(g.with_name(stem + "_perfect_depth.tiff")).astype(np.float32)
    shutil.copy(g, base / "rgb.png")
    tiff(base / "depth.tiff", depth)
    np.save(base / "depth.npy", depth)
    png(base / "depth16.png", np.clip(depth * 1000.0, 0, 65535).astype(np.uint16))
    cam = jload(g.with_name(stem + "_camera.json"))
    jdump(base / "intrinsics.json", {k: cam[k] for k in ("fx", "fy", "cx", "cy", "width", "height")})
    jdump(base / "pose.json", {"T_robot_camera": np.eye(4).tolist()})
    corn = base / "cornell" / "01"
    for i, f in enumerate(sorted((base / "g").glob("*/*_RGB.png"))):
        st = f.name[: -len("_RGB.png")]
        png(corn / f"pcd01{i:02d}r.png", read_img(f))
        tiff(corn / f"pcd01{i:02d}d.tiff", read_img(f.with_name(st + "_perfect_depth.tiff")).astype(np.float32))
        rects = []
        for ln in f.with_name(st + "_grasps.txt").read_text().splitlines()[:20]:
            x, y, a, w, h = map(float, ln.split(";"))
            t = math.radians(-a)
            c, s = math.cos(t), math.sin(t)
            dx, dy = (w / 2 * c, w / 2 * s)
            hx, hy = (-h / 2 * s, h / 2 * c)
            for px, py in ((x - dx - hx, y - dy - hy), (x + dx - hx, y + dy - hy),
                           (x + dx + hx, y + dy + hy), (x - dx + hx, y - dy + hy)):
                rects.append(f"{px:.3f} {py:.3f}")
        write(corn / f"pcd01{i:02d}cpos.txt", "\n".join(rects) + "\n")
    # scene: a smaller cloud in every form the reader takes
    from graspkit.io.pointcloud import read_cloud_file

    cloud = read_cloud_file(base / "s" / "scene_0000" / "cloud.pcd")
    pts = np.asarray(cloud.points, dtype=np.float32).reshape(-1, 3)
    pts = pts[np.isfinite(pts).all(axis=1)][::3]
    np.save(base / "scene_pts.npy", pts)
    write_pcd_ascii(base / "scene_ascii.pcd", pts)
    write_pcd_binary(base / "scene_binary.pcd", pts)
    write_ply(base / "scene_ascii.ply", pts, binary=False)
    write_ply(base / "scene_binary.ply", pts, binary=True)
    jdump(base / "scene_pose.json", {"T_world_camera": jload(base / "s" / "scene_0000" / "scene.json")["T_world_camera"]})
    # the issue's scenario: retrain into a folder that holds model.onnx (same architecture, 1 epoch)
    copy_bundle("grasp-default", base / "g-retrained")
    res = invoke(runner, app, ["grasp", "train", base / "g", "--out", base / "g-retrained", "--epochs", "1", "--max-train", "2",
                               "--batch-size", "1", "--input-size", "64", "--train-size", "64"])
    if res.exit_code != 0:  # refused to overwrite a bundle: the scenario cannot arise (case skipped)
        write(base / "g-retrained.refused", res.output)
    jdump(stamp, {"built": time.time()})


def pcd_header(n: int, data: str, fields: str = "x y z", size: str = "4 4 4", typ: str = "F F F",
               count: str = "1 1 1", width: Optional[int] = None, points: Optional[int] = None) -> str:
    return (f"# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS {fields}\nSIZE {size}\nTYPE {typ}\n"
            f"COUNT {count}\nWIDTH {n if width is None else width}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n"
            f"POINTS {n if points is None else points}\nDATA {data}\n")


def write_pcd_ascii(path: Path, pts: np.ndarray, **kw: Any) -> Path:
    body = "\n".join(f"{x!r} {y!r} {z!r}" for x, y, z in pts.astype(float).tolist())
    return write(path, pcd_header(len(pts), "ascii", **kw) + body + "\n")


def write_pcd_binary(path: Path, pts: np.ndarray, **kw: Any) -> Path:
    return write(path, pcd_header(len(pts), "binary", **kw).encode("ascii") + pts.astype("<f4").tobytes())


def write_ply(path: Path, pts: np.ndarray, binary: bool, count: Optional[int] = None) -> Path:
    n = len(pts) if count is None else count
    fmt = "binary_little_endian" if binary else "ascii"
    head = f"ply\nformat {fmt} 1.0\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
    if binary:
        return write(path, head.encode("ascii") + pts.astype("<f4").tobytes())
    return write(path, head + "\n".join(f"{x!r} {y!r} {z!r}" for x, y, z in pts.astype(float).tolist()) + "\n")


# ---------------------------------------------------------------------------------------------------
# model bundles


def copy_bundle(name: str, dst: Path) -> Path:
    if dst.exists():
        shutil.rmtree(dst)
    shutil.copytree(SHIPPED / name, dst)
    return dst


def model_cases(job: str, bundle: str, cmd: Callable[[Path, list[str]], list[str]], d: Path,
                field_edits: list[tuple[str, Any, str]], no_result: Optional[Callable] = None) -> list[Case]:
    """Tampered copies of a shipped bundle, used by ``cmd(model_folder, extra_args)``."""
    cases: list[Case] = []
    W = "model.safetensors"

    def mk(tag: str, fault: str, edit: Callable[[Path], None], names: tuple[str, ...], extra: list[str] = (),
           group: str = "model") -> None:
        folder = copy_bundle(bundle, d / f"model-{tag}")
        edit(folder)
        cases.append(Case(job, group, fault, cmd(folder, list(extra)), names=names, accept=None))

    mk("bitflip", "weights bit-flipped (manifest present)", lambda f: bitflip_copy(f / W, f / W), (W, "manifest"))
    mk("trunc", "weights truncated to half", lambda f: truncate_copy(f / W, f / W), (W,))
    mk("zero", "weights 0 bytes", lambda f: write(f / W, b""), (W,))
    mk("garbw", "weights replaced by random bytes", lambda f: write(f / W, garbage(50000)), (W,))
    mk("noweights", "weights file deleted", lambda f: (f / W).unlink(), (W,))
    mk("noconfig", "config.json deleted", lambda f: (f / "config.json").unlink(), ("config.json",))
    mk("garbconfig", "config.json is binary garbage", lambda f: write(f / "config.json", garbage(800)), ("config.json",))
    mk("truncconfig", "config.json truncated", lambda f: truncate_copy(f / "config.json", f / "config.json", 0.4),
       ("config.json",))
    mk("latin1config", "config.json in Latin-1 with a non-ASCII byte (legacy, no manifest)",
       lambda f: ((f / "manifest.json").unlink(),
                  write(f / "config.json", (f / "config.json").read_text().replace('"job"', '"note": "d\xe9j\xe0 vu", "job"', 1).encode("latin-1"))),
       ("config.json",))
    mk("garbmanifest", "manifest.json is garbage", lambda f: write(f / "manifest.json", garbage(300)), ("manifest.json",))
    mk("emptydir", "model folder is empty", lambda f: [p.unlink() for p in list(f.iterdir())], ("model-emptydir", "config.json"))
    mk("wrongsha", "manifest.json lists a wrong SHA-256 for the weights",
       lambda f: _wrong_sha(f / "manifest.json", W),
       (W, "manifest"))
    mk("legacy-bitflip", "weights bit-flipped, no manifest (legacy bundle)",
       lambda f: ((f / "manifest.json").unlink(), bitflip_copy(f / W, f / W)), (W,))
    mk("onnx-garbage", "model.onnx replaced by garbage, --backend onnx",
       lambda f: write(f / "model.onnx", garbage(20000)), ("model.onnx",), extra=["--backend", "onnx"])
    mk("onnx-stale", "model.onnx exported from other weights next to these weights, --backend onnx",
       lambda f: _stale_onnx(f, job), ("model.onnx", W, "manifest"), extra=["--backend", "onnx"])
    for c in cases[-2:]:  # success is right only when ONNX gives the torch answer (rebuilt or ignored)
        c.accept = same_as_torch(c.args)
    mk("otherjob", "--model is another job's bundle",
       lambda f: (shutil.rmtree(f), shutil.copytree(SHIPPED / ("grasp-default" if job != "grasp" else "verify-default"), f)),
       ("job", "model-otherjob"))
    cases.append(Case(job, "model", "--model names no shipped model", cmd(Path("no-such-model"), []),
                      names=("no-such-model",)))
    cases.append(Case(job, "model", "--model is a regular file", cmd(write(d / "model-file.txt", "hello"), []),
                      names=("model-file.txt",)))
    for key, value, leaf in field_edits:
        for legacy in (False, True):
            tag = re.sub(r"[^a-z0-9]+", "-", f"{key}-{value}".lower())[:40] + ("-legacy" if legacy else "")

            def edit(f: Path, key=key, value=value, legacy=legacy) -> None:
                cfg = jload(f / "config.json")
                if value == "<delete>":
                    del_field(cfg, key)
                else:
                    set_field(cfg, key, value)
                jdump(f / "config.json", cfg)
                if legacy:
                    (f / "manifest.json").unlink()

            folder = copy_bundle(bundle, d / f"model-{tag}")
            edit(folder)
            names = (leaf,) if legacy else (leaf, "config.json")
            if key.startswith("architecture."):
                names += ("model.safetensors", "weights")
            if isinstance(value, str) and value != "<delete>":
                names += (value,)  # the offending value quoted is as good as the field name
            fault = f"config {key} = {json.dumps(value) if value != '<delete>' else '(deleted)'}" + (
                ", no manifest (legacy)" if legacy else ", manifest present")
            cases.append(Case(job, "model-config", fault, cmd(folder, []), names=names, accept=no_result))
    return cases


def _wrong_sha(manifest: Path, name: str) -> None:
    m = jload(manifest)
    m["files"][name]["sha256"] = "0" * 64
    jdump(manifest, m)


def _stale_onnx(folder: Path, job: str) -> None:
    """An ONNX file exported from other weights next to these weights. grasp: the shipped model.onnx
    with the weights and config of a 1-epoch retrain (same architecture) and that bundle's manifest;
    other jobs: grasp's model.onnx dropped into the bundle."""
    if job == "grasp":
        re_ = BASE / "g-retrained"
        for name in ("model.safetensors", "config.json", "manifest.json"):
            shutil.copy(re_ / name, folder / name)
    else:
        shutil.copy(SHIPPED / "grasp-default" / "model.onnx", folder / "model.onnx")


def numbers(obj: Any) -> list[float]:
    if isinstance(obj, bool):
        return []
    if isinstance(obj, (int, float)):
        return [float(obj)]
    if isinstance(obj, dict):
        return [x for k, v in obj.items() if k not in ("ms", "ms_per_image", "timings_ms", "seconds") for x in numbers(v)]
    if isinstance(obj, list):
        return [x for v in obj for x in numbers(v)]
    return []


def same_as_torch(args: list[str]) -> Callable[[Any], Optional[str]]:
    """Exit 0 with ``--backend onnx`` is right only if the answer equals the torch backend's."""

    def check(res: Any) -> Optional[str]:
        a = list(map(str, args))
        i = a.index("--backend")
        ref = invoke(RUNNER, APP, a[:i] + a[i + 2:])
        if ref.exit_code != 0:
            return None
        x, y = numbers(json_values(stdout_of(res))), numbers(json_values(stdout_of(ref)))
        if x and len(x) == len(y) and np.allclose(x, y, rtol=1e-3, atol=1e-3):
            return "TOLERATED: same answer as the torch backend (ONNX rebuilt or ignored)"
        return None

    return check


def option_cases(job: str, base_args: list[str], opts: list[tuple[list[str], str, tuple[str, ...]]],
                 group: str = "options", watch: tuple[Path, ...] = ()) -> list[Case]:
    return [Case(job, group, fault, base_args + extra, names=names, watch=watch) for extra, fault, names in opts]


def device_cases(job: str, base_args: list[str], has_local_device: bool = True) -> list[Case]:
    cases = [Case(job, "options", "global --device tpu (unknown device)", ["--device", "tpu"] + base_args,
                  names=("device", "tpu")),
             Case(job, "options", "global --device cuda:99", ["--device", "cuda:99"] + base_args, names=("cuda", "device"),
                  skip=None)]
    no_cuda = None if not HAS_CUDA else "this machine has CUDA"
    cases.append(Case(job, "options", "global --device cuda without CUDA", ["--device", "cuda"] + base_args,
                      names=("cuda", "device"), skip=no_cuda))
    if has_local_device:
        cases.append(Case(job, "options", "--device cuda (command option) without CUDA",
                          base_args + ["--device", "cuda"], names=("cuda", "device"), skip=no_cuda))
    return cases


# ---------------------------------------------------------------------------------------------------
# verify


def verify_cases(base: Path, d: Path) -> list[Case]:
    J = "verify"
    cases: list[Case] = []
    T = base / "vt.tsv"
    lines = T.read_text(encoding="utf-8").splitlines()
    header, rows = lines[0], lines[1:]
    scans = sorted((base / "vscans").glob("*.scan"))
    s0, s1 = scans[0], scans[1]

    def table(name: str, content: str | bytes) -> Path:
        return write(d / "tables" / name, content)

    def edit_rows(fn: Callable[[list[str]], list[str]]) -> str:
        out = [header]
        for r in rows:
            out.append("\t".join(fn(r.split("\t"))))
        return "\n".join(out) + "\n"

    def dist_map(fn: Callable[[float, int], Any]) -> Callable[[list[str]], list[str]]:
        def f(cols: list[str]) -> list[str]:
            vals = json.loads(cols[2])
            cols = list(cols)
            cols[2] = "[" + ", ".join(str(fn(v, i)) for i, v in enumerate(vals)) + "]"
            return cols
        return f

    # cases shared by `check` and `predict`: (file name, content, fault, group, value fault?)
    tables: list[tuple[str, Any, str, str, bool]] = [
        ("empty.tsv", b"", "0-byte state table", "file", False),
        ("header_only.tsv", header + "\n", "state table with a header and no states", "file", False),
        ("garbage.tsv", garbage(3000), "binary garbage as state table", "file", False),
        ("latin1.tsv", T.read_text(encoding="utf-8").encode("latin-1"), "state table in Latin-1 (the ° of the header)", "encoding", False),
        ("utf16.tsv", T.read_text(encoding="utf-8").encode("utf-16"), "state table in UTF-16", "encoding", False),
        ("truncated.tsv", T.read_bytes()[: int(T.stat().st_size * 0.6)], "state table truncated mid-line", "file", False),
        ("nopitch.tsv", "\n".join("\t".join(l.split("\t")[:4]) for l in lines) + "\n", "pitches column missing", "file", False),
        ("onefewer.tsv", edit_rows(lambda c: c[:2] + ["[" + c[2][1:].split(",", 1)[1]] + c[3:]), "one distance missing per state", "file", False),
        ("abc.tsv", edit_rows(dist_map(lambda v, i: "abc" if i == 5 else v)), "a distance is 'abc'", "file", False),
        ("unclosed.tsv", edit_rows(lambda c: c[:2] + [c[2].rstrip("]")] + c[3:]), "unclosed [ in distances", "file", False),
        ("nrows0.tsv", edit_rows(lambda c: [c[0], "0"] + c[2:]), "n_rows 0", "values", False),
        ("nrowsneg.tsv", edit_rows(lambda c: [c[0], "-1"] + c[2:]), "n_rows -1", "values", False),
        ("nrowsbig.tsv", edit_rows(lambda c: [c[0], "999999"] + c[2:]), "n_rows 999999", "values", False),
        ("seqabc.tsv", edit_rows(lambda c: ["x1"] + c[1:]), "seq_num 'x1'", "file", False),
        ("dupseq.tsv", edit_rows(lambda c: ["7"] + c[1:]), "every state has seq_num 7 (duplicates)", "values", False),
        ("nan.tsv", edit_rows(dist_map(lambda v, i: "NaN")), "all distances NaN", "values", True),
        ("inf.tsv", edit_rows(dist_map(lambda v, i: "Infinity")), "all distances inf", "values", True),
        ("neg.tsv", edit_rows(dist_map(lambda v, i: -v)), "all distances negative", "values", True),
        ("huge.tsv", edit_rows(dist_map(lambda v, i: 1e300)), "all distances 1e300", "values", True),
        ("zero.tsv", edit_rows(dist_map(lambda v, i: 0.0)), "all distances 0 (no returns)", "values", True),
        ("sat.tsv", edit_rows(dist_map(lambda v, i: 8191.0)), "all distances 8191 (saturated)", "values", True),
        ("halfnan.tsv", edit_rows(dist_map(lambda v, i: "NaN" if i % 2 else v)), "every second distance NaN", "values", True),
        ("const.tsv", edit_rows(dist_map(lambda v, i: 1000.0)), "constant distance 1000 mm everywhere", "values", True),
        ("yawnan.tsv", edit_rows(lambda c: c[:3] + ["[" + ", ".join("NaN" for _ in json.loads(c[3])) + "]"] + c[4:]), "yaws all NaN", "values", False),
        ("yawconst.tsv", edit_rows(lambda c: c[:3] + ["[" + ", ".join("50.0" for _ in json.loads(c[3])) + "]"] + c[4:]), "all yaws equal", "values", False),
        ("pitchnan.tsv", edit_rows(lambda c: c[:4] + ["[" + ", ".join("NaN" for _ in json.loads(c[4])) + "]"]), "pitches all NaN", "values", False),
        ("pitchhuge.tsv", edit_rows(lambda c: c[:4] + ["[" + ", ".join("1e6" for _ in json.loads(c[4])) + "]"]), "pitches 1e6 degrees", "values", False),
    ]
    for name, content, fault, group, value_fault in tables:
        p = table(name, content)
        cases.append(Case(J, group, fault, ["verify", "check", p, "--json"], names=(name,),
                          accept=accept_check_rejects))  # a check that reports the states as unusable is right too
        cases.append(Case(J, group, fault, ["verify", "predict", p, "--json"], names=(name,),
                          accept=accept_verify_unknown))
    # convert: a broken table must not leave a half-written destination
    for name in ("garbage.tsv", "truncated.tsv", "abc.tsv", "nan.tsv"):
        dst = d / "convert" / f"out-{name}"
        cases.append(Case(J, "output", f"convert of a broken table ({name}) into a folder",
                          ["verify", "convert", d / "tables" / name, dst], names=(name,), watch=(dst,),
                          accept=None))
    dst = write(d / "convert" / "exists.tsv", "keep me\n")
    cases.append(Case(J, "output", "convert into an existing regular file (a scan folder given as dst .scan)",
                      ["verify", "convert", T, d / "convert" / "exists.tsv" / "sub"], names=("exists.tsv",), watch=(dst,)))
    cases.append(Case(J, "file", "convert of a missing file", ["verify", "convert", d / "nope.tsv", d / "convert" / "o2"],
                      names=("nope.tsv",), watch=(d / "convert" / "o2",)))

    # scan files (predict BEFORE AFTER)
    sa = s0.read_text(encoding="utf-8")
    shead = [l for l in sa.splitlines() if l.startswith("#")]
    sbody = [l for l in sa.splitlines() if not l.startswith("#")]

    def scan(name: str, content: str | bytes) -> Path:
        return write(d / "scans" / name, content)

    def scan_edit(fn: Callable[[list[str]], list[str]]) -> str:
        return "\n".join(shead + [" ".join(fn(l.split())) for l in sbody]) + "\n"

    scan_faults: list[tuple[str, Any, str, bool]] = [
        ("empty.scan", b"", "0-byte scan file", False),
        ("garbage.scan", garbage(5000, 2), "binary garbage scan file", False),
        ("trunc.scan", s0.read_bytes()[: int(s0.stat().st_size * 0.5)], "scan file truncated in the middle", False),
        ("nohdr.scan", "\n".join(sbody) + "\n", "scan file without its header", False),
        ("nomax.scan", "\n".join([l for l in shead if "max_range" not in l] + sbody) + "\n", "scan header lacks max_range_mm", False),
        ("yawstep0.scan", "\n".join([re.sub(r"yaw_step: .*", "yaw_step: 0", l) for l in shead] + sbody) + "\n", "yaw_step 0", False),
        ("maxnan.scan", "\n".join([re.sub(r"max_range_mm: .*", "max_range_mm: nan", l) for l in shead] + sbody) + "\n", "max_range_mm NaN", False),
        ("nrows.scan", "\n".join([re.sub(r"n_rows: .*", "n_rows: 7", l) for l in shead] + sbody) + "\n", "n_rows 7 disagrees with the points", False),
        ("xyz.scan", scan_edit(lambda c: c[:3] + [str(float(c[3]) + 50.0)] + c[4:]), "x column off by 50 mm (inconsistent with r, theta, phi)", False),
        ("fewcols.scan", scan_edit(lambda c: c[:4]), "points with 4 columns instead of 6", False),
        ("rabc.scan", scan_edit(lambda c: ["abc"] + c[1:]), "r column 'abc'", False),
        ("latin1.scan", ("# note: caf\xe9\n" + sa).encode("latin-1"), "scan file with a Latin-1 comment", False),
        ("rnan.scan", scan_edit(lambda c: ["nan", c[1], c[2], "nan", "nan", "nan"]), "all ranges NaN", True),
        ("rzero.scan", scan_edit(lambda c: ["0.0", c[1], c[2], "0.0", "0.0", "0.0"]), "all ranges 0 (no returns)", True),
    ]
    for name, content, fault, value_fault in scan_faults:
        p = scan(name, content)
        cases.append(Case(J, "file" if not value_fault else "values", fault, ["verify", "predict", p, s1, "--json"],
                          names=(name,), accept=accept_verify_unknown))
    cases.append(Case(J, "file", "predict with a single scan file", ["verify", "predict", s0, "--json"], names=(s0.name, "AFTER", "pair", "scan")))
    cases.append(Case(J, "file", "predict with three scan files", ["verify", "predict", s0, s1, scans[2], "--json"], names=("three", "3", "pair", "BEFORE")))
    cases.append(Case(J, "file", "predict with a folder as input", ["verify", "predict", base / "vscans", "--json"], names=("vscans",)))
    cases.append(Case(J, "file", "predict with a missing file", ["verify", "predict", d / "missing.tsv", "--json"], names=("missing.tsv",)))
    cases.append(Case(J, "file", "check of a folder with a garbage .scan among good ones",
                      ["verify", "check", _scan_folder(d / "scanfolder", scans, garbage(900, 3)), "--json"],
                      names=("bad.scan",), accept=accept_skip_reported("bad.scan")))

    # labels.csv and data folders (eval, train)
    V = base / "v"

    def data_variant(tag: str, fn: Callable[[Path], None]) -> Path:
        dst = d / "data" / tag
        if dst.exists():
            shutil.rmtree(dst)
        shutil.copytree(V, dst)
        fn(dst)
        return dst

    lab = (V / "labels.csv").read_text()
    label_faults: list[tuple[str, Callable[[Path], None], str, tuple[str, ...]]] = [
        ("nolabels", lambda p: (p / "labels.csv").unlink(), "labels.csv missing", ("labels.csv",)),
        ("emptylabels", lambda p: write(p / "labels.csv", b""), "labels.csv 0 bytes", ("labels.csv",)),
        ("garblabels", lambda p: write(p / "labels.csv", garbage(700, 4)), "labels.csv binary garbage", ("labels.csv",)),
        ("latin1labels", lambda p: write(p / "labels.csv", (lab.replace("success", "succ\xe8s", 1)).encode("latin-1")), "labels.csv Latin-1 (a mode 'succès')", ("labels.csv",)),
        ("label2", lambda p: write(p / "labels.csv", lab.replace(",0,", ",2,", 1)), "a label 2", ("labels.csv",)),
        ("labelx", lambda p: write(p / "labels.csv", lab.replace(",0,", ",x,", 1)), "a label 'x'", ("labels.csv",)),
        ("labelnan", lambda p: write(p / "labels.csv", lab.replace(",0,", ",nan,", 1)), "a label 'nan'", ("labels.csv",)),
        ("badheader", lambda p: write(p / "labels.csv", "a,b,c,d\n" + "\n".join(lab.splitlines()[1:]) + "\n"), "labels.csv with a wrong header", ("labels.csv",)),
        ("fewcols", lambda p: write(p / "labels.csv", "\n".join(",".join(l.split(",")[:2]) for l in lab.splitlines()) + "\n"), "labels.csv with 2 columns", ("labels.csv",)),
        ("ghostseq", lambda p: write(p / "labels.csv", lab + "90000,90001,0,success\n"), "a label for sequences that do not exist", ("labels.csv", "90000")),
        ("noseqs", lambda p: shutil.rmtree(p / "sequences"), "sequences/ folder missing", ("sequences", "noseqs")),
        ("emptyseqs", lambda p: [q.unlink() for q in (p / "sequences").glob("*.tsv")], "sequences/ folder empty", ("sequences", "emptyseqs")),
        ("garbseq", lambda p: write(sorted((p / "sequences").glob("*.tsv"))[0], garbage(4000, 5)), "one sequence table is garbage", ("seq_0",)),
        ("nanseq", lambda p: _nan_table(sorted((p / "sequences").glob("*.tsv"))[0]), "one sequence table has NaN distances", ("seq_0",)),
    ]
    for tag, fn, fault, names in label_faults:
        p = data_variant(tag, fn)
        out = d / "eval" / f"out-{tag}"
        cases.append(Case(J, "labels", fault, ["verify", "eval", p, "--out", out, "--json"], names=names, watch=(out,),
                          accept=accept_skip_reported(names[0]) if tag in ("ghostseq", "nanseq") else None))
    for tag in ("nolabels", "garblabels", "label2", "garbseq", "nanseq"):
        out = d / "train" / f"out-{tag}"
        cases.append(Case(J, "labels", f"train on data with: {dict((t, f) for t, _, f, _ in label_faults)[tag]}",
                          ["verify", "train", d / "data" / tag, "--out", out, "--epochs", "1", "--batch-size", "4"],
                          names=dict((t, n) for t, _, _, n in label_faults)[tag], watch=(out,),
                          accept=accept_skip_reported(dict((t, n) for t, _, _, n in label_faults)[tag][0]) if tag == "nanseq" else None))

    # train / eval / export options
    hp0 = jload(SHIPPED / "verify-default" / "config.json")["architecture"]["hparams"]
    hp0 = {k: hp0[k] for k in ("filters", "pooling", "dense_units", "dropout")}
    tr_out = d / "train" / "out-opt"
    tr = ["verify", "train", V, "--out", tr_out, "--epochs", "1", "--batch-size", "4"]
    exists_file = write(d / "train" / "exists.txt", "not a folder\n")
    ro = d / "train" / "readonly"
    ro.mkdir(parents=True, exist_ok=True)
    os.chmod(ro, 0o555)
    cases += option_cases(J, tr, [
        (["--epochs", "0"], "--epochs 0", ("epochs",)),
        (["--batch-size", "0"], "--batch-size 0", ("batch-size", "batch_size")),
        (["--batch-size", "1"], "--batch-size 1 (batch norm needs 2)", ("batch-size", "batch_size")),
        (["--lr", "nan"], "--lr nan", ("lr", "learning rate")),
        (["--lr", "-1"], "--lr -1", ("lr", "learning rate")),
        (["--lr", "0"], "--lr 0", ("lr", "learning rate")),
        (["--width", "0"], "--width 0", ("width",)),
        (["--height", "-4"], "--height -4", ("height",)),
        (["--hparams", "{not json"], "--hparams is broken JSON", ("hparams",)),
        (["--hparams", str(d / "nohp.json")], "--hparams names a missing file", ("nohp.json", "hparams")),
        (["--hparams", json.dumps({**hp0, "filters": [0] * len(hp0["filters"])})], "--hparams filters all 0", ("filters",)),
        (["--hparams", json.dumps({**hp0, "dropout": 1.5})], "--hparams dropout 1.5", ("dropout",)),
        (["--hparams", json.dumps({**hp0, "bogus_key": 3})], "--hparams with an unknown key", ("bogus_key",)),
        (["--hparams", json.dumps({**hp0, "pooling": ["avg"]})], "--hparams pooling shorter than filters", ("pooling",)),
        (["--init", str(d / "noinit")], "--init names a missing bundle", ("noinit",)),
        (["--resume"], "--resume without --checkpoint-dir", ("resume", "checkpoint")),
        (["--resume", "--checkpoint-dir", str(d / "train" / "emptyck")], "--resume with an empty/missing checkpoint folder", ("emptyck", "checkpoint")),
    ], watch=(tr_out,))
    cases.append(Case(J, "output", "train --out is an existing file", ["verify", "train", V, "--out", exists_file, "--epochs", "1",
                                                                        "--batch-size", "4"], names=("exists.txt",), watch=(exists_file,)))
    cases.append(Case(J, "output", "train --out inside a read-only folder", ["verify", "train", V, "--out", ro / "m", "--epochs", "1",
                                                                              "--batch-size", "4"], names=("readonly",), watch=(ro / "m",),
                      skip="running as root: permissions do not bite" if IS_ROOT else None))
    cases.append(Case(J, "data", "train with no DATA", ["verify", "train", "--out", d / "train" / "nodata", "--epochs", "1"],
                      names=("DATA", "data"), watch=(d / "train" / "nodata",)))
    cases.append(Case(J, "data", "train on a missing folder", ["verify", "train", d / "nodir", "--out", d / "train" / "nd2", "--epochs", "1"],
                      names=("nodir",), watch=(d / "train" / "nd2",)))
    ev_exists = write(d / "eval" / "exists.txt", "x")
    cases.append(Case(J, "output", "eval --out is an existing file", ["verify", "eval", V, "--out", ev_exists, "--json"],
                      names=("exists.txt",), watch=(ev_exists,)))
    cases += option_cases(J, ["verify", "predict", T, "--json"], [
        (["--backend", "tensorflow"], "--backend tensorflow", ("backend", "tensorflow")),
    ])
    cases += device_cases(J, ["verify", "predict", T, "--json"])
    ex_exists = write(d / "export" / "exists.onnx", "old")
    (d / "export" / "adir.onnx").mkdir(parents=True, exist_ok=True)
    cases.append(Case(J, "output", "export --out is a folder", ["verify", "export", "--out", d / "export" / "adir.onnx"],
                      names=("adir.onnx",), watch=(d / "export" / "adir.onnx",)))
    cases.append(Case(J, "output", "export with a bit-flipped bundle must not touch --out",
                      ["verify", "export", "--model", d / "model-bitflip", "--out", ex_exists], names=("model.safetensors", "manifest"),
                      watch=(ex_exists,)))
    cases.append(Case(J, "search", "search --storage with an unknown scheme",
                      ["verify", "search", "--data", V, "--storage", "mongodb://x/y", "--n-trials", "1", "--max-epochs", "1"],
                      names=("storage", "mongodb")))
    cases.append(Case(J, "search", "search --sampler bogus",
                      ["verify", "search", "--data", V, "--storage", f"sqlite:///{d / 's.db'}", "--n-trials", "1", "--sampler", "bogus"],
                      names=("sampler", "bogus")))

    # tampered bundles
    def vcmd(model: Path, extra: list[str]) -> list[str]:
        return ["verify", "predict", T, "--json", "--model", model] + extra

    cases += model_cases(J, "verify-default", vcmd, d, [
        ("thresholds.p_failure", float("nan"), "p_failure"),
        ("thresholds.p_failure", 1.7, "p_failure"),
        ("thresholds.p_failure", "<delete>", "p_failure"),
        ("preprocessing.g_std_mm", 0.0, "g_std_mm"),
        ("preprocessing.g_std_mm", float("nan"), "g_std_mm"),
        ("preprocessing.r_std_mm", -1.0, "r_std_mm"),
        ("preprocessing.channels", ["difference_std", "valid_before", "valid_after", "bogus_channel"], "channels"),
        ("preprocessing.grid.width", 0, "width"),
        ("preprocessing.grid.yaw_min", 200.0, "yaw_min"),
        ("classes", ["success", "failure", "maybe"], "classes"),
        ("architecture.hparams.dense_units", 64, "dense_units"),
        ("architecture.hparams.in_channels", 2, "in_channels"),
        ("job", "grasp", "job"),
    ])
    # controls
    ctl_out = d / "ctl"
    cases += [
        Case(J, "control", "valid state table: check", ["verify", "check", T, "--json"], control=True),
        Case(J, "control", "valid state table: predict", ["verify", "predict", T, "--json"], control=True),
        Case(J, "control", "valid scan pair: predict", ["verify", "predict", s0, s1, "--json"], control=True),
        Case(J, "control", "valid data: eval", ["verify", "eval", V, "--out", ctl_out / "eval", "--json"], control=True),
        Case(J, "control", "valid data: train 1 epoch", ["verify", "train", V, "--out", ctl_out / "train", "--epochs", "1",
                                                         "--batch-size", "4"], control=True),
        Case(J, "control", "valid: convert table to folder", ["verify", "convert", T, ctl_out / "conv"], control=True),
        Case(J, "control", "valid: export into a missing parent folder", ["verify", "export", "--out", ctl_out / "new" / "sub" / "v.onnx"],
             control=True),
        Case(J, "control", "copied shipped bundle (unchanged) as --model folder",
             vcmd(copy_bundle("verify-default", d / "model-control"), []), control=True),
    ]
    return cases


def _scan_folder(folder: Path, scans: list[Path], bad: bytes) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for s in scans[:3]:
        shutil.copy(s, folder / s.name)
    write(folder / "bad.scan", bad)
    return folder


def _nan_table(path: Path) -> None:
    lines = path.read_text(encoding="utf-8").splitlines()
    out = [lines[0]]
    for l in lines[1:]:
        c = l.split("\t")
        c[2] = "[" + ", ".join("NaN" for _ in json.loads(c[2])) + "]"
        out.append("\t".join(c))
    write(path, "\n".join(out) + "\n")


# ---------------------------------------------------------------------------------------------------
# grasp


def grasp_cases(base: Path, d: Path) -> list[Case]:
    J = "grasp"
    cases: list[Case] = []
    rgb, depth = base / "rgb.png", base / "depth.tiff"
    R = read_img(rgb)
    D = read_img(depth).astype(np.float32)
    h, w = D.shape
    no_grasp = accept_empty("image")

    def pred(r: Path, dp: Path, *extra: Any) -> list[str]:
        return ["grasp", "predict", r, dp, "--json", *extra]

    # RGB faults
    rgb_faults = [
        ("rgb-empty.png", lambda p: write(p, b""), "0-byte RGB"),
        ("rgb-garbage.png", lambda p: write(p, garbage(3000, 6)), "RGB is binary garbage"),
        ("rgb-trunc.png", lambda p: truncate_copy(rgb, p, 0.3), "RGB PNG truncated"),
        ("rgb-text.png", lambda p: write(p, "caf\xe9 not an image\n".encode("latin-1")), "RGB is Latin-1 text"),
        ("rgb-1x1.png", lambda p: png(p, R[:1, :1]), "RGB 1x1 (depth full size)"),
        ("rgb-half.png", lambda p: png(p, R[::2, ::2]), "RGB half the size of the depth"),
        ("rgb-wide.png", lambda p: png(p, np.concatenate([R, R], axis=1)), "RGB twice as wide as the depth"),
    ]
    for name, make, fault in rgb_faults:
        p = make(d / "rgb" / name)
        cases.append(Case(J, "image", fault, pred(p, depth), names=(name,) + (("depth.tiff",) if "size" in fault or "wide" in fault
                                                                               or "1x1" in fault or "half" in fault else ())))
    for name, val, fault in (("rgb-black.png", 0, "constant black RGB"), ("rgb-white.png", 255, "constant white RGB")):
        p = png(d / "rgb" / name, np.full_like(R, val))
        cases.append(Case(J, "image", fault, pred(p, depth), names=(name,), accept=any_of(no_grasp, accept_reason)))
    cases.append(Case(J, "image", "RGB path is a folder", pred(d / "rgb", depth), names=("rgb",)))
    cases.append(Case(J, "image", "RGB missing", pred(d / "nope.png", depth), names=("nope.png",)))

    # depth faults
    def dep(name: str, arr: np.ndarray) -> Path:
        p = d / "depth" / name
        if name.endswith(".npy"):
            p.parent.mkdir(parents=True, exist_ok=True)
            np.save(p, arr)
            return p
        if name.endswith(".png"):
            return png(p, arr)
        return tiff(p, arr)

    rng = np.random.default_rng(0)
    half_nan = D.copy()
    half_nan[rng.random(D.shape) < 0.5] = np.nan
    most_nan = D.copy()
    most_nan[rng.random(D.shape) < 0.97] = np.nan
    value_faults = [
        ("d-nan.tiff", np.full_like(D, np.nan), "depth all NaN"),
        ("d-zero.tiff", np.zeros_like(D), "depth all 0 (no data)"),
        ("d-const.tiff", np.full_like(D, 0.5), "depth constant 0.5 m"),
        ("d-inf.tiff", np.full_like(D, np.inf), "depth all +inf"),
        ("d-neg.tiff", -D, "depth all negative"),
        ("d-huge.tiff", np.full_like(D, 1e30), "depth all 1e30 m"),
        ("d-mostnan.tiff", most_nan, "depth 97 % NaN"),
        ("d-nan.npy", np.full_like(D, np.nan), "depth .npy all NaN"),
        ("d-zero.png", np.zeros(D.shape, np.uint16), "depth 16-bit PNG all 0"),
        ("d-zero.npy", np.zeros_like(D), "depth .npy all 0"),
    ]
    for name, arr, fault in value_faults:
        cases.append(Case(J, "values", fault, pred(rgb, dep(name, arr)), names=(name, "depth"),
                          accept=any_of(no_grasp, accept_reason)))
    cases.append(Case(J, "values", "depth 50 % NaN (sparse but usable?)", pred(rgb, dep("d-halfnan.tiff", half_nan)),
                      names=("d-halfnan.tiff", "depth"), accept=any_of(no_grasp, accept_reason)))
    cases.append(Case(J, "values", "depth in millimetres in a float tiff (values ~600)", pred(rgb, dep("d-mm.tiff", D * 1000.0)),
                      names=("d-mm.tiff", "depth"), accept=any_of(no_grasp, accept_reason)))
    file_faults = [
        ("d-1x1.tiff", lambda p: tiff(p, D[:1, :1].copy()), "depth 1x1 (RGB full size)"),
        ("d-small.tiff", lambda p: tiff(p, D[:8, :8].copy()), "depth 8x8 (RGB full size)"),
        ("d-empty.tiff", lambda p: write(p, b""), "0-byte depth tiff"),
        ("d-garbage.tiff", lambda p: write(p, garbage(5000, 7)), "depth tiff is garbage"),
        ("d-trunc.tiff", lambda p: truncate_copy(depth, p, 0.4), "depth tiff truncated"),
        ("d-3ch.tiff", lambda p: tiff(p, np.dstack([D, D, D])), "depth tiff with 3 channels"),
        ("d-8bit.png", lambda p: png(p, np.clip(D * 100, 0, 255).astype(np.uint8)), "depth 8-bit PNG (not 16-bit mm)"),
        ("d-3d.npy", lambda p: (p.parent.mkdir(parents=True, exist_ok=True), np.save(p, np.dstack([D, D]))), "depth .npy of shape (H, W, 2)"),
        ("d-obj.npy", lambda p: (p.parent.mkdir(parents=True, exist_ok=True), np.save(p, np.array([{"a": 1}], dtype=object), allow_pickle=True)), "depth .npy of Python objects (pickle)"),
        ("d-text.npy", lambda p: write(p, "0.5 0.5\n0.5 0.5\n"), "depth .npy that is text"),
        ("d-int.npy", lambda p: (p.parent.mkdir(parents=True, exist_ok=True), np.save(p, (D * 1000).astype(np.int32))), "depth .npy of integers (unit unknown)"),
        ("d-latin1.tiff", lambda p: write(p, "profondeur \xe9\n".encode("latin-1")), "depth tiff that is Latin-1 text"),
        ("d-bool.npy", lambda p: (p.parent.mkdir(parents=True, exist_ok=True), np.save(p, D > 0.5)), "depth .npy of booleans"),
    ]
    for name, make, fault in file_faults:
        p = d / "depth" / name
        make(p)
        cases.append(Case(J, "image", fault, pred(rgb, p), names=(name,), accept=None))
    cases.append(Case(J, "image", "depth missing", pred(rgb, d / "nope.tiff"), names=("nope.tiff",)))
    cases.append(Case(J, "image", "depth has an unknown suffix (.jpg of a depth map)",
                      pred(rgb, png(d / "depth" / "d.jpg", np.clip(D * 100, 0, 255).astype(np.uint8))), names=("d.jpg",)))

    # intrinsics and pose
    intr = jload(base / "intrinsics.json")
    intr_faults = [
        ("i-garbage.json", garbage(400, 8), "intrinsics binary garbage", ("i-garbage.json",)),
        ("i-trunc.json", json.dumps(intr)[:30], "intrinsics truncated JSON", ("i-trunc.json",)),
        ("i-latin1.json", (json.dumps(intr)[:-1] + ', "note": "cam\xe9ra"}').encode("latin-1"), "intrinsics Latin-1", ("i-latin1.json",)),
        ("i-nofx.json", json.dumps({k: v for k, v in intr.items() if k != "fx"}), "intrinsics without fx", ("fx",)),
        ("i-fx0.json", json.dumps({**intr, "fx": 0}), "intrinsics fx 0", ("fx",)),
        ("i-fxnan.json", json.dumps({**intr, "fx": float("nan")}), "intrinsics fx NaN", ("fx",)),
        ("i-fxneg.json", json.dumps({**intr, "fy": -500}), "intrinsics fy negative", ("fy",)),
        ("i-fxstr.json", json.dumps({**intr, "fx": "abc"}), "intrinsics fx 'abc'", ("fx",)),
        ("i-size.json", json.dumps({**intr, "width": 640, "height": 480}), "intrinsics size 640x480, image 224x224", ("width", "height", "i-size.json")),
        ("i-list.json", json.dumps([1, 2, 3]), "intrinsics is a JSON list", ("i-list.json",)),
        ("i-cxhuge.json", json.dumps({**intr, "cx": 1e12}), "intrinsics cx 1e12", ("cx",)),
    ]
    pose_path = base / "pose.json"
    for name, content, fault, names in intr_faults:
        p = write(d / "cam" / name, content)
        cases.append(Case(J, "camera", fault, pred(rgb, depth, "--intrinsics", p, "--camera-pose", pose_path), names=names))
    eye = np.eye(4)
    pose_faults = [
        ("p-garbage.json", garbage(300, 9), "pose binary garbage", ("p-garbage.json",)),
        ("p-3x3.json", json.dumps(np.eye(3).tolist()), "pose 3x3", ("T_robot_camera", "p-3x3.json")),
        ("p-nan.json", json.dumps({"T_robot_camera": [[float("nan")] * 4] * 4}), "pose all NaN", ("T_robot_camera",)),
        ("p-scale.json", json.dumps((eye * 2).tolist()), "pose with scale 2 (not rigid)", ("T_robot_camera",)),
        ("p-zero.json", json.dumps(np.zeros((4, 4)).tolist()), "pose all zero", ("T_robot_camera",)),
        ("p-ragged.json", json.dumps([[1, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]), "pose ragged rows", ("T_robot_camera", "p-ragged.json")),
        ("p-strings.json", json.dumps([["a"] * 4] * 4), "pose of strings", ("T_robot_camera", "p-strings.json")),
        ("p-wrongkey.json", json.dumps({"T_world_camera": eye.tolist()}), "pose object with another key", ("T_robot_camera",)),
        ("p-bottom.json", json.dumps([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [1, 1, 1, 1]]), "pose bottom row 1 1 1 1", ("T_robot_camera",)),
    ]
    intr_path = base / "intrinsics.json"
    for name, content, fault, names in pose_faults:
        p = write(d / "pose" / name, content)
        cases.append(Case(J, "camera", fault, pred(rgb, depth, "--intrinsics", intr_path, "--camera-pose", p), names=names))
    cases.append(Case(J, "camera", "--camera-pose without --intrinsics", pred(rgb, depth, "--camera-pose", pose_path),
                      names=("intrinsics",), accept=None))

    cases += option_cases(J, pred(rgb, depth), [
        (["--top-k", "0"], "--top-k 0", ("top-k",)),
        (["--views", "3"], "--views 3", ("views",)),
        (["--views", "0"], "--views 0", ("views",)),
        (["--backend", "tflite"], "--backend tflite", ("backend", "tflite")),
    ])
    cases += device_cases(J, pred(rgb, depth))

    # eval on Jacquard and Cornell folders
    G = base / "g"

    def gvariant(tag: str, fn: Callable[[Path], None]) -> Path:
        dst = d / "data" / tag
        if dst.exists():
            shutil.rmtree(dst)
        shutil.copytree(G, dst)
        fn(dst)
        return dst

    def first(p: Path, suffix: str) -> Path:
        return sorted(p.glob(f"*/*{suffix}"))[0]

    eval_faults: list[tuple[str, Callable[[Path], None], str, str]] = [
        ("gr-garbage", lambda p: write(first(p, "_grasps.txt"), garbage(600, 10)), "one grasps.txt is garbage", "_grasps.txt"),
        ("gr-empty", lambda p: write(first(p, "_grasps.txt"), b""), "one grasps.txt is empty", "_grasps.txt"),
        ("gr-fields", lambda p: write(first(p, "_grasps.txt"), "1;2;3\n"), "one grasps.txt line with 3 fields", "_grasps.txt"),
        ("gr-nan", lambda p: write(first(p, "_grasps.txt"), "nan;nan;nan;nan;nan\n"), "one grasps.txt line all NaN", "_grasps.txt"),
        ("gr-negw", lambda p: write(first(p, "_grasps.txt"), "100;100;0;-30;10\n"), "grasp with negative opening", "_grasps.txt"),
        ("gr-outside", lambda p: write(first(p, "_grasps.txt"), "5000;5000;0;30;10\n"), "grasp centre far outside the image", "_grasps.txt"),
        ("gr-latin1", lambda p: write(first(p, "_grasps.txt"), ("# pr\xe9hension\n" + first(p, "_grasps.txt").read_text()).encode("latin-1")), "grasps.txt with a Latin-1 comment", "_grasps.txt"),
        ("gr-comma", lambda p: write(first(p, "_grasps.txt"), first(p, "_grasps.txt").read_text().replace(";", ",")), "grasps.txt with commas instead of ;", "_grasps.txt"),
        ("gr-missing", lambda p: first(p, "_grasps.txt").unlink(), "one grasps.txt missing", "_RGB.png"),
        ("rgb-missing", lambda p: first(p, "_RGB.png").unlink(), "one RGB image missing", "_RGB.png"),
        ("rgb-garb", lambda p: write(first(p, "_RGB.png"), garbage(900, 11)), "one RGB image garbage", "_RGB.png"),
        ("dep-missing", lambda p: first(p, "_perfect_depth.tiff").unlink(), "one perfect depth missing", "_perfect_depth.tiff"),
        ("dep-garb", lambda p: write(first(p, "_perfect_depth.tiff"), garbage(900, 12)), "one depth tiff garbage", "_perfect_depth.tiff"),
        ("dep-nan", lambda p: tiff(first(p, "_perfect_depth.tiff"), np.full_like(D, np.nan)), "one depth all NaN", "_perfect_depth.tiff"),
        ("dep-small", lambda p: tiff(first(p, "_perfect_depth.tiff"), D[:20, :20].copy()), "one depth 20x20 (RGB 224)", "_perfect_depth.tiff"),
        ("dep-zero", lambda p: tiff(first(p, "_perfect_depth.tiff"), np.zeros_like(D)), "one depth all 0", "_perfect_depth.tiff"),
    ]
    for tag, fn, fault, suffix in eval_faults:
        p = gvariant(tag, fn)
        hits = sorted(G.glob(f"*/*{suffix}"))
        name = hits[0].name if hits else suffix
        out = d / "eval" / f"{tag}.json"
        cases.append(Case(J, "dataset", fault, ["grasp", "eval", p, "--format", "jacquard", "--json", "--out", out],
                          names=(name, suffix.strip("_")), watch=(out,), accept=accept_skip_reported(name)))
    empty = d / "data" / "empty"
    empty.mkdir(parents=True, exist_ok=True)
    cases.append(Case(J, "dataset", "eval on an empty folder", ["grasp", "eval", empty, "--format", "jacquard", "--json"], names=("empty",)))
    cases.append(Case(J, "dataset", "eval on a missing folder", ["grasp", "eval", d / "nofolder", "--format", "jacquard"], names=("nofolder",)))
    cases.append(Case(J, "dataset", "eval --format cornell on a Jacquard folder", ["grasp", "eval", G, "--format", "cornell", "--json"], names=("cornell", "pcd")))
    C = base / "cornell"

    def cvariant(tag: str, fn: Callable[[Path], None]) -> Path:
        dst = d / "cornell" / tag
        if dst.exists():
            shutil.rmtree(dst)
        shutil.copytree(C, dst)
        fn(dst)
        return dst

    cpos = sorted((C / "01").glob("*cpos.txt"))[0].name
    cfaults: list[tuple[str, Callable[[Path], None], str, str]] = [
        ("c-odd", lambda p: write(p / "01" / cpos, "1 2\n3 4\n5 6\n"), "cpos.txt with 3 lines (not a multiple of 4)", cpos),
        ("c-abc", lambda p: write(p / "01" / cpos, "abc def\n" * 4), "cpos.txt with 'abc def'", cpos),
        ("c-garb", lambda p: write(p / "01" / cpos, garbage(500, 13)), "cpos.txt binary garbage", cpos),
        ("c-allnan", lambda p: write(p / "01" / cpos, "NaN NaN\n" * 8), "cpos.txt all NaN rectangles (none valid)", cpos),
        ("c-norgb", lambda p: (p / "01" / cpos.replace("cpos.txt", "r.png")).unlink(), "Cornell RGB missing", cpos.replace("cpos.txt", "r.png")),
        ("c-depgarb", lambda p: write(p / "01" / cpos.replace("cpos.txt", "d.tiff"), garbage(700, 14)), "Cornell depth tiff garbage", cpos.replace("cpos.txt", "d.tiff")),
        ("c-depnan", lambda p: tiff(p / "01" / cpos.replace("cpos.txt", "d.tiff"), np.full_like(D, np.nan)), "Cornell depth all NaN", cpos.replace("cpos.txt", "d.tiff")),
        ("c-nodep", lambda p: (p / "01" / cpos.replace("cpos.txt", "d.tiff")).unlink(), "Cornell depth tiff and point cloud missing", cpos.replace("cpos.txt", "")),
        ("c-pcdgarb", lambda p: ((p / "01" / cpos.replace("cpos.txt", "d.tiff")).unlink(), write(p / "01" / cpos.replace("cpos.txt", ".txt"), garbage(900, 15))), "Cornell point cloud .txt garbage (no tiff)", cpos.replace("cpos.txt", ".txt")),
    ]
    for tag, fn, fault, name in cfaults:
        p = cvariant(tag, fn)
        cases.append(Case(J, "dataset", fault, ["grasp", "eval", p, "--format", "cornell", "--json"], names=(name,),
                          accept=accept_skip_reported(name)))
    ev = ["grasp", "eval", G, "--format", "jacquard", "--json"]
    cases += option_cases(J, ev, [
        (["--crop", "0"], "eval --crop 0", ("crop",)),
        (["--crop", "nan"], "eval --crop nan", ("crop",)),
        (["--crop", "3"], "eval --crop 3 (more than the image)", ("crop",)),
        (["--views", "5"], "eval --views 5", ("views",)),
        (["--split", "bogus"], "eval --split bogus", ("split",)),
        (["--protocol", "bogus"], "eval --protocol bogus", ("protocol",)),
        (["--depth", "bogus"], "eval --depth bogus", ("depth",)),
        (["--format", "bogus"], "eval --format bogus", ("format",)),
    ])
    ev_dir = d / "eval" / "adir.json"
    ev_dir.mkdir(parents=True, exist_ok=True)
    cases.append(Case(J, "output", "eval --out is a folder", ev + ["--out", ev_dir], names=("adir.json",), watch=(ev_dir,)))

    # train
    tr_out = d / "train" / "out"
    tr = ["grasp", "train", G, "--out", tr_out, "--epochs", "1", "--max-train", "2", "--batch-size", "1",
          "--input-size", "64", "--train-size", "64"]
    exists_file = write(d / "train" / "exists.txt", "x")
    cases += option_cases(J, tr, [
        (["--epochs", "0"], "train --epochs 0", ("epochs",)),
        (["--batch-size", "0"], "train --batch-size 0", ("batch-size",)),
        (["--lr", "nan"], "train --lr nan", ("lr", "learning rate")),
        (["--lr", "-0.1"], "train --lr -0.1", ("lr", "learning rate")),
        (["--variant", "bogus"], "train --variant bogus", ("variant",)),
        (["--format", "bogus"], "train --format bogus", ("format",)),
        (["--depth", "bogus"], "train --depth bogus", ("depth",)),
        (["--split-by", "bogus"], "train --split-by bogus", ("split-by", "split_by", "split")),
        (["--schedule", "bogus"], "train --schedule bogus", ("schedule",)),
        (["--quality-profile", "bogus"], "train --quality-profile bogus", ("quality-profile", "quality_profile")),
        (["--quality-jaw", "0"], "train --quality-jaw 0", ("quality-jaw", "quality_jaw")),
        (["--input-size", "0"], "train --input-size 0", ("input-size", "input_size")),
        (["--train-size", "-64"], "train --train-size -64", ("train-size", "train_size")),
        (["--channels", "0"], "train --channels 0", ("channels",)),
        (["--max-train", "0"], "train --max-train 0", ("max-train", "max_train")),
        (["--threads", "-2"], "train --threads -2", ("threads",)),
        (["--resume"], "train --resume with no checkpoint", ("resume", "checkpoint")),
        (["--resume", "--checkpoints", str(d / "train" / "nock")], "train --resume --checkpoints missing folder", ("nock", "checkpoint")),
    ], watch=(tr_out,))
    cases.append(Case(J, "output", "train --out is an existing file",
                      ["grasp", "train", G, "--out", exists_file, "--epochs", "1", "--max-train", "2", "--input-size", "64",
                       "--train-size", "64"], names=("exists.txt",), watch=(exists_file,)))
    cases.append(Case(J, "dataset", "train on an empty folder",
                      ["grasp", "train", empty, "--out", d / "train" / "o-empty", "--epochs", "1"], names=("empty",),
                      watch=(d / "train" / "o-empty",)))
    cases.append(Case(J, "dataset", "train on a dataset with a garbage grasps.txt",
                      ["grasp", "train", d / "data" / "gr-garbage", "--out", d / "train" / "o-garb", "--epochs", "1", "--max-train", "2",
                       "--input-size", "64", "--train-size", "64"], names=("_grasps.txt", "grasps"), watch=(d / "train" / "o-garb",),
                      accept=accept_skip_reported("_grasps.txt")))
    # configure and export
    cfg_model = copy_bundle("grasp-default", d / "configure-model")
    cfg_before = (cfg_model / "config.json").read_bytes()
    for extra, fault, names in [
        (["--centre-fraction", "2"], "configure --centre-fraction 2", ("centre-fraction", "centre_fraction")),
        (["--centre-fraction", "abc"], "configure --centre-fraction abc", ("centre-fraction", "centre_fraction")),
        (["--opening-gain", "0"], "configure --opening-gain 0", ("opening-gain", "opening_gain")),
        (["--opening-gain", "nan"], "configure --opening-gain nan", ("opening-gain", "opening_gain")),
        (["--threshold", "nan"], "configure --threshold nan", ("threshold",)),
        (["--threshold", "-5"], "configure --threshold -5", ("threshold",)),
        (["--sigma", "nan"], "configure --sigma nan", ("sigma",)),
        (["--top-k", "0"], "configure --top-k 0", ("top-k",)),
    ]:
        cases.append(Case(J, "options", fault, ["grasp", "configure", cfg_model, *extra, "--json"], names=names,
                          watch=(cfg_model / "config.json",)))
    del cfg_before
    cases.append(Case(J, "model", "configure a missing folder", ["grasp", "configure", d / "no-model"], names=("no-model",)))
    gbad = copy_bundle("grasp-default", d / "configure-garb")
    write(gbad / "config.json", garbage(500, 16))
    cases.append(Case(J, "model", "configure a bundle whose config.json is garbage", ["grasp", "configure", gbad, "--sigma", "1"],
                      names=("config.json",), watch=(gbad,)))
    (d / "export" / "adir.onnx").mkdir(parents=True, exist_ok=True)
    cases.append(Case(J, "output", "export --out is a folder", ["grasp", "export", "--out", d / "export" / "adir.onnx"],
                      names=("adir.onnx",), watch=(d / "export" / "adir.onnx",)))

    def gcmd(model: Path, extra: list[str]) -> list[str]:
        return pred(rgb, depth, "--model", model, *extra)

    cases += model_cases(J, "grasp-default", gcmd, d, [
        ("preprocessing.crop_fraction", 0.0, "crop_fraction"),
        ("preprocessing.crop_fraction", float("nan"), "crop_fraction"),
        ("preprocessing.input_size", 0, "input_size"),
        ("preprocessing.depth_scale", 0.0, "depth_scale"),
        ("preprocessing.width_scale", -1.0, "width_scale"),
        ("preprocessing.channels", ["depth", "r", "g", "ultraviolet"], "channels"),
        ("thresholds.quality", float("nan"), "quality"),
        ("extraction.top_k", 0, "top_k"),
        ("extraction.min_distance", -3, "min_distance"),
        ("extraction.sigma", float("nan"), "sigma"),
        ("architecture.hparams.channels", 8, "channels"),
        ("architecture.hparams.in_channels", 3, "in_channels"),
        ("outputs", ["quality", "cos"], "outputs"),
    ])
    rt = base / "g-retrained"
    rt_args = pred(rgb, depth, "--model", rt, "--backend", "onnx")
    cases.append(Case(J, "model", "retrained into a folder holding model.onnx, then --backend onnx", rt_args,
                      names=("model.onnx",), accept=same_as_torch(rt_args),
                      skip="train refused to write into the old bundle" if (base / "g-retrained.refused").exists() else None))
    ctl = d / "ctl"
    cases += [
        Case(J, "control", "valid RGB-D: predict", pred(rgb, depth), control=True),
        Case(J, "control", "valid RGB + .npy depth: predict", pred(rgb, base / "depth.npy"), control=True),
        Case(J, "control", "valid RGB + 16-bit PNG depth: predict", pred(rgb, base / "depth16.png"), control=True),
        Case(J, "control", "valid predict with intrinsics and pose",
             pred(rgb, depth, "--intrinsics", intr_path, "--camera-pose", pose_path), control=True),
        Case(J, "control", "valid predict --backend onnx (shipped model.onnx)", pred(rgb, depth, "--backend", "onnx"), control=True),
        Case(J, "control", "valid Jacquard folder: eval", ev + ["--out", ctl / "eval.json"], control=True),
        Case(J, "control", "valid Cornell folder: eval", ["grasp", "eval", C, "--format", "cornell", "--json"], control=True),
        Case(J, "control", "valid: train 1 epoch on 2 samples", ["grasp", "train", G, "--out", ctl / "train", "--epochs", "1",
                                                                  "--max-train", "2", "--batch-size", "1", "--input-size", "64",
                                                                  "--train-size", "64"], control=True),
        Case(J, "control", "valid: configure --sigma 1.5", ["grasp", "configure", copy_bundle("grasp-default", d / "cfg-ok"), "--sigma", "1.5"],
             control=True),
        Case(J, "control", "copied shipped bundle (unchanged) as --model folder",
             gcmd(copy_bundle("grasp-default", d / "model-control"), []), control=True),
    ]
    return cases


# ---------------------------------------------------------------------------------------------------
# points


def points_cases(base: Path, d: Path) -> list[Case]:
    J = "points"
    cases: list[Case] = []
    PC = base / "pc"
    img0 = PC / "images" / "000000.png"
    I0 = read_img(img0)
    labels = jload(PC / "labels.json")
    no_points = accept_empty("points")

    def variant(tag: str, fn: Callable[[Path], None]) -> Path:
        dst = d / "data" / tag
        if dst.exists():
            shutil.rmtree(dst)
        shutil.copytree(PC, dst)
        fn(dst)
        return dst

    def lab_edit(fn: Callable[[dict], None]) -> Callable[[Path], None]:
        def f(p: Path) -> None:
            obj = jload(p / "labels.json")
            fn(obj)
            jdump(p / "labels.json", obj)
        return f

    def pt0(o: dict) -> dict:
        return o["images"][0]["points"][0]

    lab_text = (PC / "labels.json").read_text()
    ds_faults: list[tuple[str, Callable[[Path], None], str, tuple[str, ...]]] = [
        ("nolabels", lambda p: (p / "labels.json").unlink(), "labels.json missing", ("labels.json",)),
        ("emptylabels", lambda p: write(p / "labels.json", b""), "labels.json 0 bytes", ("labels.json",)),
        ("garblabels", lambda p: write(p / "labels.json", garbage(900, 20)), "labels.json binary garbage", ("labels.json",)),
        ("trunclabels", lambda p: write(p / "labels.json", lab_text[: len(lab_text) // 2]), "labels.json truncated", ("labels.json",)),
        ("latin1labels", lambda p: write(p / "labels.json", lab_text.replace('"wood"', '"bois \xe9rable"', 1).encode("latin-1")), "labels.json Latin-1", ("labels.json",)),
        ("format", lab_edit(lambda o: o.update(format="coco")), "labels.json format 'coco'", ("format",)),
        ("version", lab_edit(lambda o: o.update(version=99)), "labels.json version 99", ("version",)),
        ("noclasses", lab_edit(lambda o: o.update(classes=[])), "labels.json classes []", ("classes",)),
        ("otherclasses", lab_edit(lambda o: o.update(classes=["a", "b", "c", "d"])), "labels.json with other class names", ("classes", "flange", "type")),
        ("badtype", lab_edit(lambda o: pt0(o).update(type="gear")), "a point of unknown type 'gear'", ("gear", "type")),
        ("xnan", lab_edit(lambda o: pt0(o).update(x=float("nan"))), "a point with x NaN", ("x",)),
        ("xinf", lab_edit(lambda o: pt0(o).update(x=float("inf"))), "a point with x Infinity", ("x",)),
        ("xout", lab_edit(lambda o: pt0(o).update(x=5000.0)), "a point outside the image (x 5000)", ("x",)),
        ("xneg", lab_edit(lambda o: pt0(o).update(y=-40.0)), "a point with y -40", ("y",)),
        ("xstr", lab_edit(lambda o: pt0(o).update(x="12")), "a point with x as a string", ("x",)),
        ("radius0", lab_edit(lambda o: pt0(o).update(radius=0)), "a point with radius 0", ("radius",)),
        ("radiusnan", lab_edit(lambda o: pt0(o).update(radius=float("nan"))), "a point with radius NaN", ("radius",)),
        ("width", lab_edit(lambda o: o["images"][0].update(width=100)), "image width 100 in labels, 288 on disk", ("width",)),
        ("width0", lab_edit(lambda o: o["images"][0].update(width=0)), "image width 0", ("width",)),
        ("imgmissing", lambda p: (p / "images" / "000000.png").unlink(), "a labelled image missing", ("000000.png",)),
        ("imggarb", lambda p: write(p / "images" / "000000.png", garbage(800, 21)), "a labelled image is garbage", ("000000.png",)),
        ("imgempty", lambda p: write(p / "images" / "000000.png", b""), "a labelled image is 0 bytes", ("000000.png",)),
        ("imgtrunc", lambda p: truncate_copy(img0, p / "images" / "000000.png", 0.3), "a labelled image truncated", ("000000.png",)),
        ("img1x1", lambda p: png(p / "images" / "000000.png", I0[:1, :1]), "a labelled image 1x1", ("000000.png", "width")),
        ("dup", lab_edit(lambda o: o["images"].append(dict(o["images"][0]))), "the same image listed twice", ("000000.png",)),
        ("imagesdict", lab_edit(lambda o: o.update(images={"a": 1})), "images is an object, not a list", ("images",)),
        ("pointsnull", lab_edit(lambda o: o["images"][0].update(points=None)), "points is null", ("points",)),
        ("noimages", lab_edit(lambda o: o.update(images=[])), "no images listed", ("images",)),
        ("absfile", lab_edit(lambda o: o["images"][0].update(file="/etc/passwd")), "an image path outside the folder (/etc/passwd)", ("passwd", "file")),
    ]
    for tag, fn, fault, names in ds_faults:
        p = variant(tag, fn)
        out = d / "eval" / f"{tag}.json"
        cases.append(Case(J, "labels", fault, ["points", "eval", p, "--json", "--out", out], names=names, watch=(out,)))
    tr_base = ["--kind", "conveyor", "--epochs", "1", "--steps", "1", "--batch-size", "1", "--crop", "64"]
    for tag in ("garblabels", "xnan", "badtype", "imggarb", "width", "radius0"):
        out = d / "train" / f"out-{tag}"
        fault, names = next((f, n) for t, _, f, n in ds_faults if t == tag)
        cases.append(Case(J, "labels", f"train on: {fault}", ["points", "train", d / "data" / tag, "--val", PC, "--out", out] + tr_base,
                          names=names, watch=(out,)))
    out = d / "train" / "out-val"
    cases.append(Case(J, "labels", "train with a broken --val (labels.json garbage)",
                      ["points", "train", PC, "--val", d / "data" / "garblabels", "--out", out] + tr_base, names=("labels.json",), watch=(out,)))

    # predict
    def pred(*imgs: Any, extra: tuple = ()) -> list[str]:
        return ["points", "predict", *imgs, "--json", *extra]

    img_faults = [
        ("empty.png", lambda p: write(p, b""), "0-byte image"),
        ("garbage.png", lambda p: write(p, garbage(2000, 22)), "binary garbage image"),
        ("trunc.png", lambda p: truncate_copy(img0, p, 0.4), "truncated PNG"),
        ("text.png", lambda p: write(p, "image caf\xe9\n".encode("latin-1")), "Latin-1 text named .png"),
        ("1x1.png", lambda p: png(p, I0[:1, :1]), "1x1 image"),
        ("3x500.png", lambda p: png(p, np.ascontiguousarray(np.repeat(I0[:3], 2, axis=1)[:, :500])), "3x500 sliver image"),
        ("16bit.png", lambda p: png(p, (I0.astype(np.uint16) * 257)), "16-bit RGB PNG (valid but unusual)"),
    ]
    for name, make, fault in img_faults:
        p = make(d / "img" / name)
        acc = None if name != "16bit.png" else any_of(no_points, accept_reason)
        cases.append(Case(J, "image", fault, pred(p), names=(name,), accept=acc))
    for name, val in (("black.png", 0), ("white.png", 255), ("grey.png", 128)):
        p = png(d / "img" / name, np.full_like(I0, val))
        cases.append(Case(J, "values", f"constant image ({name})", pred(p), names=(name,), accept=any_of(no_points, accept_reason)))
    cases.append(Case(J, "values", "random-noise image (no objects)", pred(png(d / "img" / "noise.png", np.random.default_rng(1).integers(0, 256, I0.shape, dtype=np.uint8))),
                      names=("noise.png",), accept=any_of(no_points, accept_reason)))
    cases.append(Case(J, "image", "predict a missing image", pred(d / "nope.png"), names=("nope.png",)))
    cases.append(Case(J, "image", "predict a folder", pred(d / "img"), names=("img",)))
    cases.append(Case(J, "image", "one good and one garbage image", pred(img0, d / "img" / "garbage.png"), names=("garbage.png",)))
    pout_file = write(d / "pout" / "exists.txt", "x")
    cases.append(Case(J, "output", "predict --out is an existing file", pred(img0, extra=("--out", pout_file)), names=("exists.txt",),
                      watch=(pout_file,)))
    pout2 = d / "pout" / "o2"
    cases.append(Case(J, "output", "predict --out with a garbage image must not leave partial output",
                      pred(img0, d / "img" / "garbage.png", extra=("--out", pout2)), names=("garbage.png",), watch=(pout2,)))
    cases += option_cases(J, pred(img0), [
        (["--threshold", "nan"], "predict --threshold nan", ("threshold",)),
        (["--threshold", "2"], "predict --threshold 2", ("threshold",)),
        (["--threshold", "-1"], "predict --threshold -1", ("threshold",)),
        (["--views", "3"], "predict --views 3", ("views",)),
        (["--kind", "bogus"], "predict --kind bogus", ("kind",)),
        (["--backend", "bogus"], "predict --backend bogus", ("backend",)),
    ])
    cases += device_cases(J, pred(img0))
    ev = ["points", "eval", PC, "--json"]
    eout = d / "eval" / "adir"
    eout.mkdir(parents=True, exist_ok=True)
    cases += option_cases(J, ev, [
        (["--tolerance", "-1"], "eval --tolerance -1", ("tolerance",)),
        (["--tolerance", "nan"], "eval --tolerance nan", ("tolerance",)),
        (["--limit", "0"], "eval --limit 0", ("limit",)),
        (["--limit", "-2"], "eval --limit -2", ("limit",)),
        (["--threshold", "nan"], "eval --threshold nan", ("threshold",)),
        (["--views", "7"], "eval --views 7", ("views",)),
        (["--kind", "supports"], "eval a conveyor set with the supports model (classes differ)", ("classes", "supports", "flange", "small")),
    ])
    cases.append(Case(J, "output", "eval --out is a folder", ev + ["--out", eout], names=("adir",), watch=(eout,)))
    cases.append(Case(J, "output", "eval --png is a folder", ev + ["--png", eout], names=("adir",), watch=(eout,)))
    cases.append(Case(J, "labels", "eval on a missing folder", ["points", "eval", d / "nofolder", "--json"], names=("nofolder",)))

    tr_out = d / "train" / "out-opt"
    tr = ["points", "train", PC, "--val", PC, "--out", tr_out] + tr_base
    exists_file = write(d / "train" / "exists.txt", "x")
    cases += option_cases(J, tr, [
        (["--epochs", "0"], "train --epochs 0", ("epochs",)),
        (["--steps", "0"], "train --steps 0", ("steps",)),
        (["--batch-size", "0"], "train --batch-size 0", ("batch-size", "batch")),
        (["--crop", "0"], "train --crop 0", ("crop",)),
        (["--crop", "7"], "train --crop 7 (below the U-Net's receptive field)", ("crop",)),
        (["--depth", "0"], "train --depth 0", ("depth",)),
        (["--depth", "12"], "train --depth 12 (2^12 > crop)", ("depth",)),
        (["--filters", "0"], "train --filters 0", ("filters",)),
        (["--lr", "nan"], "train --lr nan", ("lr", "learning rate")),
        (["--output-stride", "3"], "train --output-stride 3", ("output-stride", "output_stride")),
        (["--views", "3"], "train --views 3", ("views",)),
        (["--pipeline", "bogus"], "train --pipeline bogus", ("pipeline",)),
        (["--pipeline", "two-stage"], "train --pipeline two-stage on a set without centres", ("two-stage", "centre")),
        (["--peak-threshold", "2"], "train --peak-threshold 2", ("peak-threshold", "peak_threshold")),
        (["--threads", "0"], "train --threads 0", ("threads",)),
        (["--resume"], "train --resume without --checkpoint-dir", ("resume", "checkpoint")),
        (["--resume", "--checkpoint-dir", str(d / "train" / "nock")], "train --resume with an empty checkpoint folder", ("nock", "checkpoint")),
        (["--stage1-epochs", "-1"], "train --stage1-epochs -1", ("stage1-epochs", "stage1_epochs")),
    ], watch=(tr_out,))
    cases.append(Case(J, "options", "train --kind bogus", ["points", "train", PC, "--val", PC, "--out", d / "train" / "kb",
                                                          "--kind", "bogus", "--epochs", "1", "--steps", "1"], names=("kind",),
                      watch=(d / "train" / "kb",)))
    cases.append(Case(J, "output", "train --out is an existing file",
                      ["points", "train", PC, "--val", PC, "--out", exists_file] + tr_base, names=("exists.txt",), watch=(exists_file,)))

    def pcmd(model: Path, extra: list[str]) -> list[str]:
        return pred(img0, extra=("--model", model, *extra))

    cases += model_cases(J, "points-conveyor", pcmd, d, [
        ("classes", ["flange", "bracket", "plate", "clip", "gear"], "classes"),
        ("preprocessing.classes", ["flange", "bracket", "plate"], "classes"),
        ("thresholds.peak", float("nan"), "peak"),
        ("thresholds.peak", 0.0, "peak"),
        ("preprocessing.std", [0.0, 0.0, 0.0], "std"),
        ("preprocessing.mean", [0.5], "mean"),
        ("preprocessing.input_size", 0, "input_size"),
        ("preprocessing.channels", "infrared", "channels"),
        ("preprocessing.stride", 0, "stride"),
        ("architecture.hparams.out_channels", 7, "out_channels"),
        ("architecture.hparams.depth", 2, "depth"),
    ])
    ctl = d / "ctl"
    PS = base / "ps"
    cases += [
        Case(J, "control", "valid image: predict", pred(img0), control=True),
        Case(J, "control", "valid image: predict --out (overlay)", pred(img0, extra=("--out", ctl / "pred")), control=True),
        Case(J, "control", "valid supports image: predict", pred(PS / "images" / "000000.png", extra=("--kind", "supports")), control=True),
        Case(J, "control", "valid set: eval", ev + ["--out", ctl / "eval.json"], control=True),
        Case(J, "control", "valid set: train 1 step", ["points", "train", PC, "--val", PC, "--out", ctl / "train"] + tr_base, control=True),
        Case(J, "control", "valid: export into a missing parent folder", ["points", "export", "--out", ctl / "x" / "y" / "p.onnx"], control=True),
        Case(J, "control", "copied shipped bundle (unchanged) as --model folder",
             pcmd(copy_bundle("points-conveyor", d / "model-control"), []), control=True),
    ]
    return cases


# ---------------------------------------------------------------------------------------------------
# scene


def scene_cases(base: Path, d: Path) -> list[Case]:
    J = "scene"
    cases: list[Case] = []
    pts = np.load(base / "scene_pts.npy")
    pose = base / "scene_pose.json"
    S = base / "s"
    sc0 = S / "scene_0000"
    cfg = jload(sc0 / "config.json")

    def seg(cloud: Path, *extra: Any) -> list[str]:
        return ["scene", "segment", cloud, "--json", "--pose", pose, *extra]

    def plan(cloud: Path, *extra: Any) -> list[str]:
        return ["scene", "plan", cloud, "--json", "--pose", pose, *extra]

    no_objects = accept_reason  # an empty plan from a broken cloud needs an explicit reason

    # cloud files
    a_pcd, b_pcd = base / "scene_ascii.pcd", base / "scene_binary.pcd"
    a_ply, b_ply = base / "scene_ascii.ply", base / "scene_binary.ply"
    atext = a_pcd.read_text()
    ahead, abody = atext.split("DATA ascii\n", 1)
    cloud_faults: list[tuple[str, Callable[[Path], Any], str, bool]] = [
        ("empty.pcd", lambda p: write(p, b""), "0-byte PCD", False),
        ("garbage.pcd", lambda p: write(p, garbage(6000, 30)), "binary garbage PCD", False),
        ("trunc_bin.pcd", lambda p: truncate_copy(b_pcd, p, 0.5), "binary PCD truncated to half its data", False),
        ("trunc_ascii.pcd", lambda p: truncate_copy(a_pcd, p, 0.5), "ASCII PCD truncated (fewer lines than POINTS)", False),
        ("abc.pcd", lambda p: write(p, ahead + "DATA ascii\nabc def ghi\n" + abody.split("\n", 1)[1]), "ASCII PCD line 'abc def ghi'", False),
        ("twocols.pcd", lambda p: write(p, ahead + "DATA ascii\n1.0 2.0\n" + abody.split("\n", 1)[1]), "ASCII PCD line with 2 numbers", False),
        ("points_more.pcd", lambda p: write_pcd_binary(p, pts, width=len(pts) + 100, points=len(pts) + 100), "binary PCD declares 100 more POINTS than it holds", False),
        ("noz.pcd", lambda p: write(p, pcd_header(len(pts), "binary", fields="x y w").encode() + pts.astype("<f4").tobytes()), "PCD FIELDS x y w (no z)", False),
        ("compressed.pcd", lambda p: write(p, pcd_header(len(pts), "binary_compressed").encode() + garbage(1000, 31)), "binary_compressed PCD with garbage payload", False),
        ("lzfbad.pcd", lambda p: write(p, pcd_header(len(pts), "binary_compressed").encode() + b"\x10\x00\x00\x00\xff\xff\xff\x7f" + garbage(200, 32)), "binary_compressed PCD with an absurd uncompressed size", False),
        ("sizeT.pcd", lambda p: write(p, pcd_header(len(pts), "binary", size="8 8 8").encode() + pts.astype("<f4").tobytes()), "PCD SIZE 8 8 8 with float32 data", False),
        ("latin1.pcd", lambda p: write(p, ("# capteur \xe9t\xe9\n" + atext).encode("latin-1")), "ASCII PCD with a Latin-1 comment (valid otherwise)", False),
        ("header_typo.pcd", lambda p: write(p, atext.replace("WIDTH", "WIDHT", 1)), "PCD header typo WIDHT", False),
        ("nan.pcd", lambda p: write_pcd_binary(p, np.full_like(pts, np.nan)), "PCD all points NaN", True),
        ("zero.pcd", lambda p: write_pcd_binary(p, np.zeros_like(pts)), "PCD all points (0, 0, 0)", True),
        ("inf.pcd", lambda p: write_pcd_binary(p, np.full_like(pts, np.inf)), "PCD all points inf", True),
        ("huge.pcd", lambda p: write_pcd_binary(p, pts * 1e30), "PCD coordinates scaled by 1e30", True),
        ("mm.pcd", lambda p: write_pcd_binary(p, pts * 1000.0), "PCD in millimetres (x1000)", True),
        ("one.pcd", lambda p: write_pcd_binary(p, pts[:1]), "PCD with a single point", True),
        ("same.pcd", lambda p: write_pcd_binary(p, np.repeat(pts[:1], 5000, axis=0)), "PCD 5000 identical points", True),
        ("behind.pcd", lambda p: write_pcd_binary(p, pts * np.array([1, 1, -1], np.float32)), "PCD with every z negative (behind the camera)", True),
        ("empty_pts.pcd", lambda p: write_pcd_binary(p, pts[:0]), "PCD with POINTS 0", True),
        ("empty.ply", lambda p: write(p, b""), "0-byte PLY", False),
        ("garbage.ply", lambda p: write(p, garbage(6000, 33)), "binary garbage PLY", False),
        ("trunc_bin.ply", lambda p: truncate_copy(b_ply, p, 0.5), "binary PLY truncated", False),
        ("trunc_ascii.ply", lambda p: truncate_copy(a_ply, p, 0.5), "ASCII PLY truncated", False),
        ("count_more.ply", lambda p: write_ply(p, pts, binary=True, count=len(pts) + 50), "binary PLY declares 50 more vertices", False),
        ("abc.ply", lambda p: write(p, a_ply.read_text().replace("end_header\n", "end_header\nabc def ghi\n", 1)), "ASCII PLY line 'abc def ghi'", False),
        ("noverts.ply", lambda p: write(p, "ply\nformat ascii 1.0\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n"), "PLY with no vertex element", False),
        ("latin1.ply", lambda p: write(p, a_ply.read_text().replace("ply\n", "ply\ncomment capteur \xe9t\xe9\n", 1).encode("latin-1")), "ASCII PLY with a Latin-1 comment", False),
        ("nan.ply", lambda p: write_ply(p, np.full_like(pts, np.nan), binary=True), "PLY all points NaN", True),
        ("zero.ply", lambda p: write_ply(p, np.zeros_like(pts), binary=True), "PLY all points zero", True),
        ("cloud.xyz", lambda p: write(p, abody), "cloud with suffix .xyz", False),
        ("cloud.txt", lambda p: write(p, abody), "cloud with suffix .txt", False),
    ]
    for name, make, fault, value_fault in cloud_faults:
        p = d / "cloud" / name
        make(p)
        grp = "values" if value_fault else "file"
        acc = no_objects if value_fault else None
        lab = d / "labels" / f"{name}.npy"
        cases.append(Case(J, grp, fault, seg(p, "--labels", lab), names=(name,), accept=acc, watch=(lab,)))
        if name.endswith(".pcd") and value_fault or name in ("abc.pcd", "garbage.ply", "trunc_bin.pcd"):
            png_out = d / "png" / f"{name}.png"
            cases.append(Case(J, grp, fault, plan(p, "--png", png_out), names=(name,), accept=acc, watch=(png_out,)))
    cases.append(Case(J, "file", "cloud missing", seg(d / "nope.pcd"), names=("nope.pcd",)))
    cases.append(Case(J, "file", "cloud is a folder named x.pcd", seg(_mkdir(d / "cloud" / "dir.pcd")), names=("dir.pcd",)))

    # depth image input
    depth_png = sc0 / "depth.png"
    cam = sc0 / "camera.json"
    camj = jload(cam)
    Dm = read_img(depth_png)
    dfaults: list[tuple[str, Any, tuple[str, ...], str, bool]] = []
    cases.append(Case(J, "camera", "depth PNG without --intrinsics", seg(depth_png), names=("intrinsics",)))
    for name, content, fault, names in [
        ("i-garbage.json", garbage(300, 34), "intrinsics garbage", ("i-garbage.json",)),
        ("i-fx0.json", json.dumps({**camj, "fx": 0.0}), "intrinsics fx 0", ("fx",)),
        ("i-fxnan.json", json.dumps({**camj, "fx": float("nan")}), "intrinsics fx NaN", ("fx",)),
        ("i-size.json", json.dumps({**camj, "width": 320, "height": 240}), "intrinsics 320x240, depth 640x480", ("width", "height", "i-size.json", "intrinsics")),
        ("i-nocy.json", json.dumps({k: v for k, v in camj.items() if k != "cy"}), "intrinsics without cy", ("cy",)),
        ("i-latin1.json", (json.dumps(camj)[:-1] + ', "note": "cam\xe9ra"}').encode("latin-1"), "intrinsics Latin-1", ("i-latin1.json",)),
    ]:
        p = write(d / "cam" / name, content)
        cases.append(Case(J, "camera", fault, seg(depth_png, "--intrinsics", p), names=names))
    for name, arr, fault in [
        ("d-zero.png", np.zeros_like(Dm), "depth PNG all 0"),
        ("d-const.png", np.full_like(Dm, 1000), "depth PNG constant 1 m"),
        ("d-nan.tiff", np.full(Dm.shape, np.nan, np.float32), "depth tiff all NaN"),
        ("d-8bit.png", (Dm // 256).astype(np.uint8), "depth 8-bit PNG"),
    ]:
        p = png(d / "depth" / name, arr) if name.endswith(".png") else tiff(d / "depth" / name, arr)
        cases.append(Case(J, "values", fault, seg(p, "--intrinsics", cam), names=(name, "depth"), accept=no_objects))
    for val, fault in (("0", "--depth-scale 0"), ("-0.001", "--depth-scale -0.001"), ("nan", "--depth-scale nan"), ("1e9", "--depth-scale 1e9")):
        cases.append(Case(J, "options", fault, seg(depth_png, "--intrinsics", cam, "--depth-scale", val), names=("depth-scale", "depth_scale"),
                          accept=no_objects if val == "1e9" else None))

    # pose
    T = np.asarray(jload(pose)["T_world_camera"])
    for name, content, fault, names in [
        ("p-garbage.json", garbage(300, 35), "pose garbage", ("p-garbage.json",)),
        ("p-nokey.json", json.dumps({"pose": T.tolist()}), "pose JSON without T_world_camera", ("T_world_camera",)),
        ("p-nan.json", json.dumps({"T_world_camera": [[float("nan")] * 4] * 4}), "pose all NaN", ("T_world_camera",)),
        ("p-3x3.json", json.dumps({"T_world_camera": np.eye(3).tolist()}), "pose 3x3", ("T_world_camera",)),
        ("p-scale.json", json.dumps({"T_world_camera": (T * 3).tolist()}), "pose scaled by 3 (not rigid)", ("T_world_camera",)),
        ("p-trunc.json", json.dumps({"T_world_camera": T.tolist()})[:40], "pose truncated JSON", ("p-trunc.json",)),
        ("p-latin1.json", ('{"note": "pos\xe9", "T_world_camera": ' + json.dumps(T.tolist()) + "}").encode("latin-1"), "pose Latin-1", ("p-latin1.json",)),
    ]:
        p = write(d / "pose" / name, content)
        cases.append(Case(J, "camera", fault, ["scene", "segment", b_pcd, "--json", "--pose", p], names=names))

    # config
    def cfgfile(name: str, obj: Any) -> Path:
        return jdump(d / "cfg" / name, obj) if not isinstance(obj, (bytes, str)) else write(d / "cfg" / name, obj)

    def cfg_with(key: str, value: Any) -> dict:
        c = json.loads(json.dumps(cfg))
        return set_field(c, key, value)

    cfg_faults = [
        ("garbage.json", garbage(500, 36), "config binary garbage", ("garbage.json",)),
        ("trunc.json", json.dumps(cfg)[:50], "config truncated", ("trunc.json",)),
        ("latin1.json", ('{"note": "entrep\xf4t", ' + json.dumps(cfg)[1:]).encode("latin-1"), "config Latin-1", ("latin1.json",)),
        ("list.json", [1, 2], "config is a list", ("list.json",)),
        ("typo.json", {"clustr": {"voxel": 0.01}}, "unknown section 'clustr' (typo)", ("clustr",)),
        ("typokey.json", {"cluster": {"voxle": 0.01}}, "unknown key cluster.voxle (typo)", ("voxle",)),
        ("voxel0.json", cfg_with("cluster.voxel", 0.0), "cluster.voxel 0", ("voxel",)),
        ("voxelnan.json", cfg_with("cluster.voxel", float("nan")), "cluster.voxel NaN", ("voxel",)),
        ("voxelneg.json", cfg_with("cluster.voxel", -0.01), "cluster.voxel -0.01", ("voxel",)),
        ("voxelstr.json", cfg_with("cluster.voxel", "abc"), "cluster.voxel 'abc'", ("voxel",)),
        ("tol0.json", cfg_with("cluster.tolerance", 0.0), "cluster.tolerance 0", ("tolerance",)),
        ("minpts0.json", cfg_with("cluster.min_points", 0), "cluster.min_points 0", ("min_points",)),
        ("minmax.json", cfg_with("cluster.min_points", 500000), "cluster.min_points > max_points", ("min_points", "max_points")),
        ("method.json", cfg_with("cluster.method", "kmeans"), "cluster.method kmeans", ("method",)),
        ("wsrev.json", cfg_with("workspace.x", [0.38, -0.38]), "workspace.x reversed", ("workspace", "x")),
        ("wsnan.json", cfg_with("workspace.z", [float("nan"), 0.6]), "workspace.z NaN", ("workspace", "z")),
        ("wslen.json", cfg_with("workspace.y", [0.1]), "workspace.y with one value", ("workspace", "y")),
        ("maxrange0.json", cfg_with("workspace.max_range", 0.0), "workspace.max_range 0", ("max_range",)),
        ("supdist0.json", cfg_with("support.distance", 0.0), "support.distance 0", ("distance",)),
        ("supit0.json", cfg_with("support.iterations", 0), "support.iterations 0", ("iterations",)),
        ("supeng.json", cfg_with("support.engine", "cuda-magic"), "support.engine unknown", ("engine",)),
        ("tilt.json", cfg_with("support.max_tilt_deg", -5.0), "support.max_tilt_deg -5", ("max_tilt_deg",)),
        ("grip0.json", cfg_with("tool.gripper_opening", 0.0), "tool.gripper_opening 0", ("gripper_opening",)),
        ("gripnan.json", cfg_with("tool.gripper_opening", float("nan")), "tool.gripper_opening NaN", ("gripper_opening",)),
        ("prefer.json", cfg_with("tool.prefer", "magnet"), "tool.prefer magnet", ("prefer",)),
        ("cov2.json", cfg_with("tool.cup_coverage", 2.0), "tool.cup_coverage 2", ("cup_coverage",)),
        ("cup0.json", cfg_with("tool.cup_diameter", 0.0), "tool.cup_diameter 0", ("cup_diameter",)),
        ("section.json", {"cluster": 5}, "section cluster is a number", ("cluster",)),
    ]
    for name, obj, fault, names in cfg_faults:
        p = cfgfile(name, obj)
        cases.append(Case(J, "config", fault, plan(b_pcd, "--config", p), names=names))
    for name in ("garbage.json", "voxel0.json", "minpts0.json", "prefer.json", "typo.json"):
        out = d / "sim" / f"out-{name}"
        fault, names = next((f, n) for nm, _, f, n in cfg_faults if nm == name)
        cases.append(Case(J, "config", f"simulate with {fault}", ["scene", "simulate", "--n", "1", "--out", out, "--config", d / "cfg" / name],
                          names=names, watch=(out,)))

    # outputs
    lab_dir = _mkdir(d / "out" / "adir.npy")
    cases.append(Case(J, "output", "segment --labels is a folder", seg(b_pcd, "--labels", lab_dir), names=("adir.npy",), watch=(lab_dir,)))
    lab_txt = d / "out" / "labels.txt"
    cases.append(Case(J, "output", "segment --labels with a non-.npy suffix (issue: hidden .npy temp file)",
                      seg(b_pcd, "--labels", lab_txt), names=("labels.txt", ".npy"), watch=(lab_txt,),
                      accept=lambda res, p=lab_txt: _labels_written_ok(p)))
    lab_bad = d / "out" / "bad-labels.npy"
    cases.append(Case(J, "output", "segment of a garbage cloud with --labels: no labels file left",
                      seg(d / "cloud" / "garbage.pcd", "--labels", lab_bad), names=("garbage.pcd",), watch=(lab_bad,)))
    png_dir = _mkdir(d / "out" / "adir.png")
    cases.append(Case(J, "output", "plan --png is a folder", plan(b_pcd, "--png", png_dir), names=("adir.png",), watch=(png_dir,)))

    # eval on scene folders
    def svariant(tag: str, fn: Callable[[Path], None]) -> Path:
        dst = d / "data" / tag
        if dst.exists():
            shutil.rmtree(dst)
        shutil.copytree(S, dst)
        fn(dst)
        return dst

    ev_faults: list[tuple[str, Callable[[Path], None], str, tuple[str, ...]]] = [
        ("nocloud", lambda p: (p / "scene_0000" / "cloud.pcd").unlink(), "one scene's cloud.pcd missing", ("cloud.pcd", "scene_0000")),
        ("garbcloud", lambda p: write(p / "scene_0000" / "cloud.pcd", garbage(3000, 37)), "one scene's cloud.pcd garbage", ("cloud.pcd",)),
        ("nojson", lambda p: (p / "scene_0000" / "scene.json").unlink(), "one scene.json missing", ("scene.json",)),
        ("garbjson", lambda p: write(p / "scene_0000" / "scene.json", garbage(400, 38)), "one scene.json garbage", ("scene.json",)),
        ("nanpose", lambda p: jdump(p / "scene_0000" / "scene.json", set_field(jload(p / "scene_0000" / "scene.json"), "T_world_camera", [[float("nan")] * 4] * 4)), "scene.json T_world_camera NaN", ("T_world_camera",)),
        ("noobjs", lambda p: jdump(p / "scene_0000" / "scene.json", del_field(jload(p / "scene_0000" / "scene.json"), "objects")), "scene.json without objects", ("objects",)),
        ("badcfg", lambda p: write(p / "scene_0000" / "config.json", garbage(300, 39)), "one scene's config.json garbage", ("config.json",)),
        ("empty", lambda p: [shutil.rmtree(q) for q in list(p.iterdir())], "no scenes in the folder", ("empty", "scene")),
    ]
    for tag, fn, fault, names in ev_faults:
        p = svariant(tag, fn)
        out = d / "eval" / f"{tag}.json"
        cases.append(Case(J, "dataset", fault, ["scene", "eval", p, "--json", "--out", out], names=names, watch=(out,),
                          accept=accept_skip_reported(names[0])))
    eout = _mkdir(d / "eval" / "adir.json")
    cases.append(Case(J, "output", "eval --out is a folder", ["scene", "eval", S, "--json", "--out", eout], names=("adir.json",), watch=(eout,)))
    cases.append(Case(J, "config", "eval --config garbage", ["scene", "eval", S, "--json", "--config", d / "cfg" / "garbage.json"],
                      names=("garbage.json",)))
    cases.append(Case(J, "dataset", "eval on a missing folder", ["scene", "eval", d / "nofolder", "--json"], names=("nofolder",)))
    sim_exists = write(d / "sim" / "exists.txt", "x")
    cases.append(Case(J, "output", "simulate --out is an existing file", ["scene", "simulate", "--n", "1", "--out", sim_exists],
                      names=("exists.txt",), watch=(sim_exists,)))
    cases.append(Case(J, "options", "simulate --container bogus", ["scene", "simulate", "--n", "1", "--out", d / "sim" / "cb", "--container", "bogus"],
                      names=("container",), watch=(d / "sim" / "cb",)))
    ctl = d / "ctl"
    cases += [
        Case(J, "control", "valid binary PCD: segment", seg(b_pcd, "--labels", ctl / "l.npy"), control=True),
        Case(J, "control", "valid ASCII PCD: segment", seg(a_pcd), control=True),
        Case(J, "control", "valid binary PLY: segment", seg(b_ply), control=True),
        Case(J, "control", "valid ASCII PLY: segment", seg(a_ply), control=True),
        Case(J, "control", "valid organised simulator PCD without --pose: plan", ["scene", "plan", sc0 / "cloud.pcd", "--json"], control=True),
        Case(J, "control", "valid depth PNG + intrinsics: segment", seg(depth_png, "--intrinsics", cam), control=True),
        Case(J, "control", "valid scene config: plan --png into a missing folder", plan(b_pcd, "--config", sc0 / "config.json", "--png",
                                                                                         ctl / "new" / "plan.png"), control=True),
        Case(J, "control", "valid scenes: eval", ["scene", "eval", S, "--json", "--out", ctl / "eval.json"], control=True),
    ]
    return cases


def _labels_written_ok(p: Path) -> Optional[str]:
    """Exit 0 for --labels out.txt is fine only if out.txt holds the labels and no hidden file was left."""
    hidden = [q.name for q in p.parent.iterdir() if q.name.startswith(".")]
    if p.is_file() and p.stat().st_size > 0 and not hidden:
        return "labels written where asked"
    return None


def _mkdir(p: Path) -> Path:
    p.mkdir(parents=True, exist_ok=True)
    return p


# ---------------------------------------------------------------------------------------------------
# material


def material_cases(base: Path, d: Path) -> list[Case]:
    J = "material"
    cases: list[Case] = []
    M = base / "m"
    img0 = sorted((M / "carton").glob("*.png"))[0]
    I0 = read_img(img0)

    def pred(*imgs: Any, extra: tuple = ()) -> list[str]:
        return ["material", "predict", *imgs, "--json", *extra]

    img_faults = [
        ("empty.png", lambda p: write(p, b""), "0-byte image"),
        ("garbage.png", lambda p: write(p, garbage(2000, 40)), "binary garbage image"),
        ("trunc.png", lambda p: truncate_copy(img0, p, 0.4), "truncated PNG"),
        ("text.png", lambda p: write(p, "carton \xe9\n".encode("latin-1")), "Latin-1 text named .png"),
        ("svg.png", lambda p: write(p, "<svg xmlns='http://www.w3.org/2000/svg'/>"), "an SVG named .png"),
    ]
    for name, make, fault in img_faults:
        p = make(d / "img" / name)
        cases.append(Case(J, "image", fault, pred(p), names=(name,)))
    for name, arr, fault in [
        ("1x1.png", I0[:1, :1], "1x1 image"),
        ("2x600.png", np.ascontiguousarray(np.repeat(I0[:2], 4, axis=1)[:, :600]), "2x600 sliver image"),
        ("black.png", np.zeros_like(I0), "constant black image (lens cap)"),
        ("white.png", np.full_like(I0, 255), "constant white image (overexposed)"),
        ("grey.png", np.full_like(I0, 128), "constant grey image"),
        ("noise.png", np.random.default_rng(2).integers(0, 256, I0.shape, dtype=np.uint8), "random noise image"),
    ]:
        p = png(d / "img" / name, arr)
        cases.append(Case(J, "values", fault, pred(p), names=(name,), accept=any_of(accept_unknown_material, accept_reason)))
    cases.append(Case(J, "image", "predict a missing image", pred(d / "nope.png"), names=("nope.png",)))
    cases.append(Case(J, "image", "predict a folder", pred(d / "img"), names=("img",)))
    cases.append(Case(J, "image", "a good and a garbage image", pred(img0, d / "img" / "garbage.png"), names=("garbage.png",)))
    cases += option_cases(J, pred(img0), [
        (["--backend", "bogus"], "predict --backend bogus", ("backend",)),
    ])
    cases += device_cases(J, pred(img0))

    def variant(tag: str, fn: Callable[[Path], None]) -> Path:
        dst = d / "data" / tag
        if dst.exists():
            shutil.rmtree(dst)
        shutil.copytree(M, dst)
        fn(dst)
        return dst

    first = sorted((M / "carton").glob("*.png"))[0].name
    ds_faults: list[tuple[str, Callable[[Path], None], str, tuple[str, ...], bool]] = [
        ("garb", lambda p: write(p / "carton" / first, garbage(900, 41)), "one image is garbage", (first,), True),
        ("empty", lambda p: write(p / "carton" / first, b""), "one image is 0 bytes", (first,), True),
        ("trunc", lambda p: truncate_copy(img0, p / "carton" / first, 0.3), "one image truncated", (first,), True),
        ("text", lambda p: write(p / "carton" / first, "caf\xe9".encode("latin-1")), "one image is Latin-1 text", (first,), True),
        ("tiny", lambda p: png(p / "carton" / first, I0[:1, :1]), "one image 1x1", (first,), True),
        ("black", lambda p: png(p / "carton" / first, np.zeros_like(I0)), "one image constant black", (first,), True),
        ("emptyclass", lambda p: [q.unlink() for q in (p / "plastic").glob("*.png")], "class folder plastic empty", ("plastic",), False),
        ("oneclass", lambda p: shutil.rmtree(p / "plastic"), "only one class folder", ("class",), False),
        ("noclasses", lambda p: [shutil.rmtree(q) for q in p.iterdir() if q.is_dir()], "no class folders", ("class", "noclasses"), False),
        ("extraclass", lambda p: shutil.copytree(p / "carton", p / "metal"), "an extra class 'metal' the model does not know", ("metal",), False),
        ("renamed", lambda p: (p / "plastic").rename(p / "glass"), "class folder plastic renamed to glass", ("glass",), False),
        ("nested", lambda p: (_mkdir(p / "carton" / "sub"), shutil.copy(img0, p / "carton" / "sub" / "x.png")), "an image in a nested folder", ("sub",), True),
    ]
    for tag, fn, fault, names, skip_ok in ds_faults:
        p = variant(tag, fn)
        out = d / "eval" / f"{tag}.json"
        cases.append(Case(J, "dataset", fault, ["material", "eval", p, "--json", "--out", out], names=names, watch=(out,),
                          accept=accept_skip_reported(names[0]) if skip_ok else None))
    for tag in ("garb", "tiny", "oneclass", "noclasses", "emptyclass"):
        out = d / "train" / f"out-{tag}"
        fault, names, skip_ok = next((f, n, s) for t, _, f, n, s in ds_faults if t == tag)
        cases.append(Case(J, "dataset", f"train on: {fault}", ["material", "train", d / "data" / tag, "--out", out, "--epochs", "1",
                                                               "--batch-size", "4"], names=names, watch=(out,),
                          accept=accept_skip_reported(names[0]) if skip_ok else None))
    cases.append(Case(J, "dataset", "eval on a missing folder", ["material", "eval", d / "nofolder", "--json"], names=("nofolder",)))
    ev = ["material", "eval", M, "--json"]
    eout = _mkdir(d / "eval" / "adir.json")
    cases += option_cases(J, ev, [
        (["--split", "bogus"], "eval --split bogus", ("split",)),
        (["--backend", "bogus"], "eval --backend bogus", ("backend",)),
    ])
    cases.append(Case(J, "output", "eval --out is a folder", ev + ["--out", eout], names=("adir.json",), watch=(eout,)))
    cases.append(Case(J, "output", "eval --png is a folder", ev + ["--png", eout], names=("adir.json",), watch=(eout,)))
    tr_out = d / "train" / "out-opt"
    tr = ["material", "train", M, "--out", tr_out, "--epochs", "1", "--batch-size", "4"]
    exists_file = write(d / "train" / "exists.txt", "x")
    ro = _mkdir(d / "train" / "readonly")
    os.chmod(ro, 0o555)
    cases += option_cases(J, tr, [
        (["--epochs", "0"], "train --epochs 0", ("epochs",)),
        (["--batch-size", "0"], "train --batch-size 0", ("batch-size",)),
        (["--lr", "nan"], "train --lr nan", ("lr", "learning rate")),
        (["--lr", "-1"], "train --lr -1", ("lr", "learning rate")),
        (["--momentum", "-0.5"], "train --momentum -0.5", ("momentum",)),
        (["--momentum", "nan"], "train --momentum nan", ("momentum",)),
        (["--classes", "carton,metal"], "train --classes carton,metal (no metal folder)", ("metal",)),
        (["--classes", "carton"], "train --classes carton (one class)", ("classes", "class")),
        (["--classes", ""], "train --classes '' (empty)", ("classes",)),
        (["--threads", "-1"], "train --threads -1", ("threads",)),
        (["--resume"], "train --resume without --checkpoint-dir", ("resume", "checkpoint")),
        (["--resume", "--checkpoint-dir", str(d / "train" / "nock")], "train --resume with an empty checkpoint folder", ("nock", "checkpoint")),
    ], watch=(tr_out,))
    cases += device_cases(J, tr, has_local_device=True)[2:]
    cases.append(Case(J, "output", "train --out is an existing file", ["material", "train", M, "--out", exists_file, "--epochs", "1"],
                      names=("exists.txt",), watch=(exists_file,)))
    cases.append(Case(J, "output", "train --out inside a read-only folder", ["material", "train", M, "--out", ro / "m", "--epochs", "1"],
                      names=("readonly",), watch=(ro / "m",), skip="running as root: permissions do not bite" if IS_ROOT else None))
    exdir = _mkdir(d / "export" / "adir.onnx")
    cases.append(Case(J, "output", "export --out is a folder", ["material", "export", "--out", exdir], names=("adir.onnx",), watch=(exdir,)))

    def mcmd(model: Path, extra: list[str]) -> list[str]:
        return pred(img0, extra=("--model", model, *extra))

    cases += model_cases(J, "material-default", mcmd, d, [
        ("classes", ["carton", "plastic", "metal"], "classes"),
        ("classes", ["carton"], "classes"),
        ("architecture.hparams.num_classes", 3, "num_classes"),
        ("architecture.hparams.input_size", 0, "input_size"),
        ("architecture.hparams.channels", [16, 16, 16], "channels"),
        ("preprocessing.size", 0, "size"),
        ("preprocessing.size", 151, "size"),
        ("preprocessing.std", [0.0, 0.0, 0.0], "std"),
        ("preprocessing.scale", float("nan"), "scale"),
        ("preprocessing.channel_order", "XYZ", "channel_order"),
        ("preprocessing.mean", [0.5, 0.5], "mean"),
    ])
    ctl = d / "ctl"
    cases += [
        Case(J, "control", "valid image: predict", pred(img0), control=True),
        Case(J, "control", "valid image: predict --backend onnx", pred(img0, extra=("--backend", "onnx")), control=True),
        Case(J, "control", "valid set: eval", ev + ["--out", ctl / "eval.json", "--png", ctl / "c.png"], control=True),
        Case(J, "control", "valid set: train 1 epoch", ["material", "train", M, "--out", ctl / "train", "--epochs", "1", "--batch-size", "4"],
             control=True),
        Case(J, "control", "valid: export into a missing parent folder", ["material", "export", "--out", ctl / "a" / "b" / "m.onnx"],
             control=True),
        Case(J, "control", "copied shipped bundle (unchanged) as --model folder",
             mcmd(copy_bundle("material-default", d / "model-control"), []), control=True),
    ]
    return cases


# ---------------------------------------------------------------------------------------------------
# Ctrl-C (subprocess)


def sigint_cases(base: Path, d: Path) -> list[Case]:
    out = []
    g_out, m_out, p_out = d / "sigint" / "grasp", d / "sigint" / "material", d / "sigint" / "points"
    out.append(Case("grasp", "signal", "Ctrl-C (SIGINT) during grasp train",
                    ["grasp", "train", base / "g", "--out", g_out, "--epochs", "50", "--input-size", "96", "--train-size", "96"],
                    names=("interrupt", "Interrupt", "Aborted", "cancel"), watch=(g_out,), sigint_after=6.0))
    out.append(Case("material", "signal", "Ctrl-C (SIGINT) during material train",
                    ["material", "train", base / "m", "--out", m_out, "--epochs", "500", "--batch-size", "2"],
                    names=("interrupt", "Interrupt", "Aborted", "cancel"), watch=(m_out,), sigint_after=6.0))
    out.append(Case("points", "signal", "Ctrl-C (SIGINT) during points train",
                    ["points", "train", base / "pc", "--val", base / "pc", "--out", p_out, "--kind", "conveyor", "--epochs", "50",
                     "--steps", "50", "--batch-size", "2", "--crop", "64"],
                    names=("interrupt", "Interrupt", "Aborted", "cancel"), watch=(p_out,), sigint_after=6.0))
    return out


# ---------------------------------------------------------------------------------------------------
# running and classifying


def first_line(text: str) -> str:
    for line in text.splitlines():
        if line.strip():
            return line.strip()[:240]
    return ""


def error_line(text: str) -> Optional[str]:
    for line in text.splitlines():
        s = line.strip()
        if s.startswith("error:") or s.startswith("Error:") or "Invalid value" in s or "No such option" in s \
                or s.startswith("Usage:") and False:
            return s[:240]
    # click's usage errors: a boxed "Error" panel
    m = re.search(r"(Invalid value[^\n│]*|Missing (argument|option)[^\n│]*|No such (option|command)[^\n│]*|Got unexpected[^\n│]*)", text)
    return m.group(0).strip()[:240] if m else None


def squash(s: str) -> str:
    return re.sub(r"\s+", "", s).lower()


def error_text(output: str) -> str:
    """The message part of the output: ``error:`` lines and click's boxed usage-error panel (not logs)."""
    keep = [l for l in output.splitlines() if l.strip().startswith(("error:", "Error:", "│", "|"))
            or re.search(r"Invalid value|Missing (argument|option)|No such (option|command)|Got unexpected", l)]
    return "\n".join(keep)


def names_present(text: str, names: tuple[str, ...]) -> bool:
    """One of ``names`` occurs in ``text``; short names (fx, x, lr) only as whole words."""
    t = squash(text)
    for n in names:
        if not n:
            continue
        if len(n) <= 4 and re.fullmatch(r"[A-Za-z0-9_]+", n):
            if re.search(rf"(?<![A-Za-z0-9]){re.escape(n)}(?![A-Za-z0-9])", text, re.IGNORECASE):
                return True
        elif squash(n) in t:
            return True
    return False


def run_case(case: Case, runner: Any, app: Any, work: Path) -> Outcome:
    cmd = "graspkit " + " ".join(shlex.quote(str(a)) for a in case.args)
    cmd = cmd.replace(str(work), "$W")
    if case.skip:
        return Outcome(case.job, case.group, case.fault, cmd, "skipped", None, case.skip, 0.0, False, case.skip)
    before = snapshot(case.watch)
    exc_line = ""
    t0 = time.perf_counter()
    if case.sigint_after is not None or case.isolate:
        rc, output, exc = _run_subprocess(case)
    else:
        res = invoke(runner, app, case.args)
        rc, output, exc = res.exit_code, res.output, res.exception
        if exc is not None and not isinstance(exc, SystemExit):
            frames = tb.extract_tb(exc.__traceback__)
            where = next((f"{Path(f.filename).name}:{f.lineno}" for f in reversed(frames) if "graspkit" in f.filename), "")
            exc_line = f"{type(exc).__name__}: {str(exc)[:200]}" + (f" (at {where})" if where else "")
    secs = time.perf_counter() - t0
    after = snapshot(case.watch)
    note = ""
    err = error_line(output)
    if exc_line or "Traceback (most recent call last)" in output:
        cls = "traceback"
        line = exc_line or next((l for l in reversed(output.splitlines()) if l.strip() and not l.startswith(" ")), "")[:240]
    elif case.sigint_after is not None:  # Ctrl-C: stop with a non-zero code, no traceback, nothing half-written
        cls = "clear" if rc not in (0, None) else "silent"
        line = next((l.strip() for l in reversed(output.splitlines()) if l.strip()), "")[:240]
        note = "interrupted cleanly" if cls == "clear" else "exit 0 after SIGINT"
    elif case.control:
        cls = "ok" if rc == 0 else "control-failed"
        line = err or first_line(output)
    elif case.tolerated and rc == 0:
        cls, note = "ok", "tolerated: valid input with an oddity, accepted"
        line = first_line(output)
    elif rc != 0:
        line = err or first_line(output)
        if err is None:
            cls, note = "vague", "no 'error:' line"
        elif names_present(error_text(output), case.names):
            cls = "clear"
        else:
            cls, note = "vague", f"names none of {', '.join(case.names)}"
    else:
        reason = None
        if case.accept is not None:
            try:
                reason = case.accept(res)
            except Exception as e:  # noqa: BLE001 - an unexpected output shape is not a "no result"
                reason = None
                note = f"accept check failed: {e}"
        subp = case.sigint_after is not None or case.isolate
        line = first_line(output) if subp else first_line(stdout_of(res))
        if reason and reason.startswith("TOLERATED: "):
            cls, note = "ok", reason[len("TOLERATED: "):]
        elif reason:
            cls, note = "clear", reason
        else:
            cls = "silent"
            note = note or "exit 0 on broken input"
            if re.search(r"\bNaN\b", output if subp else stdout_of(res)):
                note += "; bare NaN in the output"
            hidden = [x for x in _diff(before, after).split("; ") if x.startswith("new next to it") and ": ." in x]
            if hidden:
                note += "; " + "; ".join(hidden)
    partial = rc not in (0, None) and before != after and not case.control
    if partial:
        note = (note + "; " if note else "") + "partial output left: " + _diff(before, after)
    if case.group not in ("control",) and "train" in case.args and rc != 0 and secs > 20:
        note = (note + "; " if note else "") + f"refused only after {secs:.0f} s (trained first?)"
    return Outcome(case.job, case.group, case.fault, cmd, cls, rc, line, round(secs, 3), partial, note)


def _diff(before: Any, after: Any) -> str:
    out = []
    for (p, b, pb), (_, a, pa) in zip(before, after):
        if b != a:
            out.append(f"{Path(p).name} {'created' if b is None else 'changed'}")
        if pb != pa and pb is not None and pa is not None:
            new = sorted(set(pa) - set(pb))
            if new:
                out.append("new next to it: " + ", ".join(new))
    return "; ".join(out)


def _limit_memory() -> None:
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (6 << 30, 6 << 30))


def _run_subprocess(case: Case) -> tuple[int, str, Any]:
    env = dict(os.environ)
    cmd = [sys.executable, "-m", "graspkit.cli.main", *map(str, case.args)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env, start_new_session=True,
                            preexec_fn=_limit_memory if case.isolate else None)
    if case.sigint_after is not None:
        time.sleep(case.sigint_after)
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        return 137, out.decode("utf-8", "replace") + "\n[did not stop within 60 s of SIGINT]", None
    return proc.returncode, out.decode("utf-8", "replace"), None


# ---------------------------------------------------------------------------------------------------
# main


#: valid inputs with an oddity: success or a clear refusal are both right answers
TOLERATED = {
    "ASCII PCD with a Latin-1 comment (valid otherwise)", "ASCII PLY with a Latin-1 comment",
    "16-bit RGB PNG (valid but unusual)", "random-noise image (no objects)", "random noise image",
    "an image in a nested folder", "every state has seq_num 7 (duplicates)", "constant distance 1000 mm everywhere",
    "depth 50 % NaN (sparse but usable?)", "predict with three scan files", "train --threads 0", "--lr 0",
    "weights bit-flipped, no manifest (legacy bundle)",
}

#: cases that may allocate without bound: run in a subprocess with a 6 GiB address-space limit
ISOLATED = {"train --depth 12 (2^12 > crop)"}

BUILDERS = {"verify": verify_cases, "grasp": grasp_cases, "points": points_cases, "scene": scene_cases,
            "material": material_cases}


def main() -> None:
    global HAS_CUDA
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--work", type=Path, default=Path("runs/faults"), help="work folder (cached base data, cases)")
    ap.add_argument("--only", choices=JOBS, action="append", help="only this job (repeatable)")
    ap.add_argument("--json", type=Path, help="write every case as JSON here")
    ap.add_argument("--no-sigint", action="store_true", help="skip the Ctrl-C subprocess cases")
    ap.add_argument("--grep", help="only cases whose fault or command contains this text")
    args = ap.parse_args()

    from rich.console import Console
    from rich.table import Table
    from typer.testing import CliRunner

    import torch

    HAS_CUDA = torch.cuda.is_available()
    from graspkit.cli.main import app

    global RUNNER, APP, BASE
    work = args.work.resolve()
    runner = CliRunner()
    RUNNER, APP, BASE = runner, app, work / "base"
    con = Console(width=200)
    t_all = time.perf_counter()
    build_base(work / "base", runner, app)
    cases_dir = work / "cases"
    if cases_dir.exists():
        for p in cases_dir.rglob("*"):  # chmod 555 folders of the last run
            if p.is_dir():
                os.chmod(p, 0o755)
        shutil.rmtree(cases_dir)
    jobs = args.only or list(JOBS)
    cases: list[Case] = []
    for job in jobs:
        cases += BUILDERS[job](work / "base", cases_dir / job)
    if not args.no_sigint:
        cases += [c for c in sigint_cases(work / "base", cases_dir / "sigint") if c.job in jobs]
    for c in cases:
        c.tolerated = c.tolerated or c.fault in TOLERATED
        c.isolate = c.isolate or c.fault in ISOLATED
    if args.grep:
        cases = [c for c in cases if args.grep in c.fault or args.grep == c.group or args.grep in " ".join(map(str, c.args))]
    con.print(f"{len(cases)} cases ({', '.join(jobs)}); work folder {work}")
    outcomes: list[Outcome] = []
    for i, case in enumerate(cases, 1):
        o = run_case(case, runner, app, work)
        outcomes.append(o)
        if i % 25 == 0 or o.cls in ("traceback", "control-failed"):
            con.print(f"[{i}/{len(cases)}] {o.job:8s} {o.cls:14s} {o.seconds:6.2f}s {o.fault[:90]}", highlight=False)
    for p in cases_dir.rglob("*"):
        if p.is_dir():
            os.chmod(p, 0o755)
    wall = time.perf_counter() - t_all

    # tables
    total = Table(title=f"graspkit fault table: {len(outcomes)} cases in {wall:.0f} s")
    total.add_column("job")
    for c in CLASSES:
        total.add_column(c, justify="right")
    total.add_column("partial output", justify="right")
    total.add_column("cases", justify="right")
    for job in [*jobs, "all"]:
        sel = [o for o in outcomes if job == "all" or o.job == job]
        total.add_row(job, *[str(sum(o.cls == c for o in sel)) for c in CLASSES], str(sum(o.partial_output for o in sel)),
                      str(len(sel)))
    for job in jobs:
        t = Table(title=f"{job}: by fault class")
        t.add_column("fault class")
        for c in CLASSES:
            t.add_column(c, justify="right")
        t.add_column("partial", justify="right")
        t.add_column("max s", justify="right")
        sel = [o for o in outcomes if o.job == job]
        for g in sorted({o.group for o in sel}):
            gs = [o for o in sel if o.group == g]
            t.add_row(g, *[str(sum(o.cls == c for o in gs)) for c in CLASSES], str(sum(o.partial_output for o in gs)),
                      f"{max(o.seconds for o in gs):.1f}")
        con.print(t)
    con.print(total)
    bad = [o for o in outcomes if o.cls in ("traceback", "silent", "vague", "control-failed") or o.partial_output]
    order = {"control-failed": 0, "traceback": 1, "silent": 2, "vague": 3, "clear": 4, "ok": 5}
    bad.sort(key=lambda o: (order.get(o.cls, 9), o.job, o.group))
    if bad:
        con.print(f"\n[bold]{len(bad)} cases to fix[/] (traceback / silent / vague / control-failed / partial output):")
        for o in bad:
            con.print(f"- [{o.cls}{', partial' if o.partial_output else ''}] {o.job} | {o.fault}\n    $ {o.command}\n"
                      f"    -> rc={o.exit_code} {o.line}" + (f"\n    note: {o.note}" if o.note else ""), highlight=False, markup=False)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        summary = {j: {c: sum(o.cls == c for o in outcomes if o.job == j) for c in CLASSES} for j in jobs}
        summary["all"] = {c: sum(o.cls == c for o in outcomes) for c in CLASSES}
        args.json.write_text(json.dumps({
            "cases": len(outcomes), "seconds": round(wall, 1), "root": IS_ROOT, "cuda": HAS_CUDA,
            "summary": summary, "partial_output_violations": sum(o.partial_output for o in outcomes),
            "results": [o.__dict__ for o in outcomes]}, indent=1))
        con.print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
