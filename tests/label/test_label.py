"""graspkit label: the store's event log (undo, history, append-only), the queue orders, the exports
read back by graspkit's own readers, and the HTTP guard (4xx JSON naming the field)."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient
from typer.testing import CliRunner

from graspkit.cli.main import app as cli
from graspkit.label.app import LabelSettings, Labeller, create_app
from graspkit.label.export import export_labels
from graspkit.label.store import Store, StoreError
from graspkit.label.tasks import LabelError

runner = CliRunner()


def labeller(data: Path, db: Path, model: str | None = None, **kw) -> Labeller:
    return Labeller(LabelSettings(data, db, annotator=kw.pop("annotator", "ann"), model=model, **kw))


def client(lab: Labeller) -> TestClient:
    return TestClient(create_app(lab), base_url="http://127.0.0.1")


# ---- the store ------------------------------------------------------------------------------------

def test_undo_walks_back_label_by_label_and_history_keeps_everything(tmp_path):
    s = Store(tmp_path / "l.db")
    s.bind(tmp_path, "pairs")
    ids = s.sync_items(["a", "b"])
    me = s.start_session("alice")
    s.record(ids["a"], me, "label", {"label": "success"})
    s.record(ids["a"], me, "label", {"label": "failure"})  # an edit
    s.record(ids["b"], me, "skip")
    state = {it.key: (it.state, it.value) for it in s.items()}
    assert state == {"a": ("labelled", {"label": "failure"}), "b": ("skipped", None)}
    assert s.undo(me) == ids["b"]  # the skip
    assert s.item(ids["b"]).state == "open"
    assert s.undo(me) == ids["a"]  # the edit: back to the first label
    assert (s.item(ids["a"]).state, s.item(ids["a"]).value) == ("labelled", {"label": "success"})
    assert s.undo(me) == ids["a"]  # the first label: open again
    assert s.item(ids["a"]).state == "open"
    assert s.undo(me) is None
    hist = s.history()
    assert [e["action"] for e in hist] == ["label", "label", "skip", "undo", "undo", "undo"]
    assert {e["annotator"] for e in hist} == {"alice"}
    assert [e["undoes"] for e in hist[3:]] == [hist[2]["event"], hist[1]["event"], hist[0]["event"]]


def test_one_annotator_cannot_undo_what_another_changed_since(tmp_path):
    s = Store(tmp_path / "l.db")
    s.bind(tmp_path, "pairs")
    ids = s.sync_items(["a"])
    alice, bob = s.start_session("alice"), s.start_session("bob")
    s.record(ids["a"], alice, "label", {"label": "success"})
    s.record(ids["a"], bob, "label", {"label": "failure"})
    assert s.undo(alice) is None  # bob's label stands
    assert s.item(ids["a"]).value == {"label": "failure"}
    assert s.history(ids["a"])[-1]["annotator"] == "bob"


def test_the_event_log_is_append_only_and_durable_settings_hold(tmp_path):
    s = Store(tmp_path / "l.db")
    s.bind(tmp_path, "pairs")
    ids = s.sync_items(["a"])
    s.record(ids["a"], s.start_session("x"), "label", {"label": "success"})
    s.close()
    db = sqlite3.connect(tmp_path / "l.db")
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    with pytest.raises(sqlite3.DatabaseError, match="append-only"):
        db.execute("UPDATE events SET value = NULL")
    with pytest.raises(sqlite3.DatabaseError, match="append-only"):
        db.execute("DELETE FROM events")


def test_a_database_serves_one_data_folder(tmp_path, pairs_data, points_data):
    labeller(pairs_data, tmp_path / "l.db").close()
    with pytest.raises(StoreError, match="labels .*, not"):
        labeller(points_data, tmp_path / "l.db")
    (tmp_path / "junk.db").write_bytes(b"not sqlite at all" * 100)
    with pytest.raises(StoreError, match="not a label database"):
        Store(tmp_path / "junk.db")


# ---- the queue ------------------------------------------------------------------------------------

def test_uncertainty_order_is_p_failure_nearest_the_threshold(tmp_path, pairs_data):
    import graspkit
    from graspkit.io.container_scans import iter_table_pairs, read_state_table

    lab = labeller(pairs_data, tmp_path / "l.db", model="verify-default")
    try:
        v = graspkit.load("verify-default", device="cpu")
        pairs = list(iter_table_pairs(read_state_table(next((pairs_data / "sequences").glob("*.tsv")))))
        results = v.predict_pairs(pairs)
        want = sorted(((abs(r.p_failure - r.threshold), i) for i, r in enumerate(results) if r.p_failure is not None))
        got = [lab.task.info(it.key)["before_seq"] for it in lab.queue()]
        assert got[:len(want)] == [results[i].before_seq for _, i in want]
        first = lab.next()["item"]
        assert first["guess"]["p_failure"] == pytest.approx(results[want[0][1]].p_failure, abs=1e-6)
    finally:
        lab.close()


def test_disagreement_order_puts_the_models_strongest_contradiction_first(tmp_path, pairs_data):
    from graspkit.io.container_scans import read_pick_labels

    lab = labeller(pairs_data, tmp_path / "l.db", model="verify-default", order="disagreement")
    try:
        truth = {(p.before_seq, p.after_seq): p.label for p in read_pick_labels(pairs_data / "labels.csv")}
        scored = []
        for it in lab.queue():
            info = lab.task.info(it.key)
            lab_ = truth.get((info["before_seq"], info["after_seq"]))
            if lab_ is not None and it.guess["p_failure"] is not None:
                scored.append(1 - abs(it.guess["p_failure"] - lab_))
        assert scored and scored == sorted(scored)  # nearest contradiction (|p - label| large) first
    finally:
        lab.close()


def test_restart_resumes_at_the_first_unlabelled_item(tmp_path, points_data):
    db = tmp_path / "l.db"
    lab = labeller(points_data, db)
    order = [it.id for it in lab.queue()]
    lab.save(order[0], {"action": "label", "value": {"points": [], "centres": []}})
    lab.save(order[1], {"action": "skip"})
    lab.close()
    lab = labeller(points_data, db, annotator="second")
    try:
        assert lab.next()["item"]["id"] == order[2]
        p = lab.progress()
        assert (p["labelled"], p["skipped"], p["open"], p["session_labels"]) == (1, 1, 1, 0)
    finally:
        lab.close()


# ---- exports, read back with graspkit's readers -------------------------------------------------

def test_verify_labels_round_trip_through_the_verify_readers(tmp_path, pairs_data):
    from graspkit.io.container_scans import PickLabel, read_pick_labels
    from graspkit.verify.data import load_pairs
    from graspkit.verify.range_image import RangeGrid

    lab = labeller(pairs_data, tmp_path / "l.db")
    items = [lab.task.info(it.key) for it in lab.queue()]
    ids = [it.id for it in lab.queue()]
    given = [("success", ""), ("failure", "dropped"), ("not_evaluable", "arm in view")]
    for i, (label, mode) in zip(ids, given):
        lab.save(i, {"action": "label", "value": {"label": label, "mode": mode}})
    lab.save(ids[3], {"action": "skip"})
    lab.close()
    summary = export_labels(tmp_path / "l.db", "verify-labels", tmp_path / "out")
    assert summary["items"] == 3
    want = [PickLabel(items[k]["before_seq"], items[k]["after_seq"], code, mode)
            for k, code, mode in ((0, 0, ""), (1, 1, "dropped"), (2, None, "arm in view"))]
    assert read_pick_labels(tmp_path / "out" / "labels.csv") == want
    pairs, info = load_pairs(tmp_path / "out", RangeGrid(), filter_cfg=None)  # a verify data folder as it is
    assert list(pairs.labels) == [0, 1] and info.pairs_dropped == {"not_evaluable": 1}
    assert [int(b) for b in pairs.before_seq] == [want[0].before_seq, want[1].before_seq]


def test_jacquard_round_trip_keeps_the_files_and_the_rectangles(tmp_path, jacquard_data):
    from graspkit.io.jacquard import find_jacquard, read_jacquard

    lab = labeller(jacquard_data, tmp_path / "l.db")
    first = lab.queue()[0]
    rects = [{"x": 100.25, "y": 80.5, "angle": 0.4, "opening": 40.0, "jaw": 12.5, "positive": True},
             {"x": 50.0, "y": 60.0, "angle": -1.2, "opening": 30.0, "jaw": 10.0, "positive": False},
             {"x": 200.0, "y": 150.0, "angle": 2.0, "opening": 25.123456, "jaw": 9.0, "positive": True}]
    answer = lab.save(first.id, {"action": "label", "value": {"rects": rects}})
    stored = lab.store.item(first.id).value["rects"]
    assert answer["saved"] > 0 and stored[2]["angle"] == pytest.approx(2.0 - np.pi, abs=1e-4)  # wrapped
    lab.close()
    summary = export_labels(tmp_path / "l.db", "jacquard", tmp_path / "out")
    assert (summary["items"], summary["positives"], summary["negatives_left_out"]) == (1, 2, 1)
    files = find_jacquard(tmp_path / "out")
    assert [f.name for f in files] == [Path(first.key).name]
    sample = read_jacquard(files[0])
    src = read_jacquard(next(f for f in find_jacquard(jacquard_data) if f.name == files[0].name))
    assert np.array_equal(sample.rgb, src.rgb) and np.array_equal(sample.depth, src.depth)
    g = sample.grasps
    pos = [r for r in stored if r["positive"]]
    for k in ("x", "y", "angle", "opening", "jaw"):  # exactly what the database holds
        assert getattr(g, k).tolist() == pytest.approx([r[k] for r in pos], abs=1e-9), k
    assert g.opening[1] == pytest.approx(25.1235, abs=1e-9)  # Jacquard's 4 decimals, stored as written


def test_cornell_round_trip_writes_positives_and_negatives(tmp_path, cornell_data):
    from graspkit.io.cornell import find_cornell, read_cornell, read_rectangles

    lab = labeller(cornell_data, tmp_path / "l.db")
    first = lab.next()["item"]
    assert first["start_from"] == "file" and len(first["start"]["rects"]) == 2  # cpos + cneg as they are
    assert [r["positive"] for r in first["start"]["rects"]] == [True, False]
    rects = first["start"]["rects"] + [{"x": 20.0, "y": 30.0, "angle": 0.0, "opening": 16.0, "jaw": 8.0,
                                        "positive": True}]
    lab.save(first["id"], {"action": "label", "value": {"rects": rects}})
    lab.close()
    export_labels(tmp_path / "l.db", "cornell", tmp_path / "out")
    files = find_cornell(tmp_path / "out")
    assert [f.name for f in files] == ["pcd0100"] and files[0].rgb.parent.name == "01"
    sample = read_cornell(files[0])
    # hand-computed: the new rectangle's corners are (12, 26) (28, 26) (28, 34) (12, 34)
    assert sorted(zip(sample.grasps.x.round(3), sample.grasps.y.round(3))) == [(20.0, 15.0), (20.0, 30.0)]
    assert (tmp_path / "out/01/pcd0100cpos.txt").read_text().splitlines()[4:] == \
        ["12.000 26.000", "28.000 26.000", "28.000 34.000", "12.000 34.000"]
    neg = read_rectangles(files[0].negatives)
    assert (neg.x[0], neg.y[0], neg.opening[0], neg.jaw[0]) == pytest.approx((37.5, 35.0, 10.0, 5.0))


def test_points_round_trip_with_centres(tmp_path, points_data):
    from graspkit.io.point_labels import read_point_labels

    lab = labeller(points_data, tmp_path / "l.db")
    ids = [it.id for it in lab.queue()]
    value = {"points": [{"x": 10.1234, "y": 20.0, "type": "small"}, {"x": 100.0, "y": 50.5, "type": "large",
                                                                     "radius": 9.0}],
             "centres": [{"x": 15.0, "y": 25.0, "type": "small"}]}
    lab.save(ids[1], {"action": "label", "value": value})
    lab.close()
    export_labels(tmp_path / "l.db", "points", tmp_path / "out")
    ds = read_point_labels(tmp_path / "out")
    src = read_point_labels(points_data)
    assert ds.classes == src.classes and ds.centre_classes == src.centre_classes and len(ds) == 1
    im = ds.images[0]
    want_src = next(i for i in src.images if i.file == im.file)
    assert im.meta == want_src.meta and (im.width, im.height) == (want_src.width, want_src.height)
    assert [(p.x, p.y, p.type, p.radius) for p in im.points] == [(10.123, 20.0, "small", None), (100.0, 50.5, "large", 9.0)]
    assert [(p.x, p.y, p.type) for p in im.centres] == [(15.0, 25.0, "small")]
    assert (tmp_path / "out" / im.file).read_bytes() == (points_data / im.file).read_bytes()


def test_export_refuses_a_format_the_data_is_not(tmp_path, points_data):
    labeller(points_data, tmp_path / "l.db").close()
    res = runner.invoke(cli, ["label", "export", "--db", str(tmp_path / "l.db"), "--format", "cornell",
                              "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "exports as points" in res.output and "Traceback" not in res.output
    res = runner.invoke(cli, ["label", "export", "--db", str(tmp_path / "nope.db"), "--format", "points",
                              "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "no such label database" in res.output
    res = runner.invoke(cli, ["label", "export", "--db", str(tmp_path / "l.db"), "--format", "coco",
                              "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "--format" in res.output and not (tmp_path / "o").exists()
    res = runner.invoke(cli, ["label", "export", "--db", str(tmp_path / "l.db"), "--format", "points",
                              "--out", str(tmp_path / "o"), "--json"])
    assert res.exit_code == 0 and json.loads(res.output)["items"] == 0


def test_serve_refuses_bad_arguments_in_one_line(tmp_path, points_data):
    for args, words in ((["serve", str(tmp_path / "missing"), "--db", str(tmp_path / "a.db")], "no such folder"),
                        (["serve", str(tmp_path), "--db", str(tmp_path / "a.db"), "--model", "none"], "nothing to label"),
                        (["serve", str(points_data), "--db", str(tmp_path), "--model", "none"], "is a folder"),
                        (["serve", str(points_data), "--db", str(tmp_path / "b.db"), "--order", "random"], "--order"),
                        (["serve", str(points_data), "--db", str(tmp_path / "c.db"), "--model", "verify-default"],
                         "cannot guess points")):
        res = runner.invoke(cli, ["label", *args])
        assert res.exit_code == 2 and words in res.output and "Traceback" not in res.output, (args, res.output)


# ---- HTTP ---------------------------------------------------------------------------------------

@pytest.fixture()
def http(tmp_path, jacquard_data):
    lab = labeller(jacquard_data, tmp_path / "l.db")
    with client(lab) as c:
        yield c, lab
    lab.close()


@pytest.mark.parametrize("body, status, field", [
    (b"{not json", 400, "body"),
    (b'{"action": "label"}', 422, "value"),
    (b'{"action": "erase"}', 422, "action"),
    (b'{"action": "label", "value": {"rects": [{"x": 1}]}}', 422, "value.rects[0].y"),
    (b'{"action": "label", "value": {"rects": [{"x": 9999, "y": 1, "angle": 0, "opening": 5, "jaw": 5, '
     b'"positive": true}]}}', 422, "value.rects[0].x"),
    (b'{"action": "label", "value": {"rects": [{"x": 9, "y": 1, "angle": 0, "opening": 5, "jaw": 5, '
     b'"positive": "yes"}]}}', 422, "value.rects[0].positive"),
    (b'{"action": "label", "value": {"rects": [], "path": "/etc/passwd"}}', 422, "value.path"),
    (b'{"action": "skip", "extra": 1}', 422, "extra"),
    (b'[1, 2]', 422, "body"),
])
def test_bad_labels_are_4xx_json_naming_the_field(http, body, status, field):
    c, lab = http
    item = lab.queue()[0].id
    r = c.post(f"/api/items/{item}", content=body, headers={"content-type": "application/json"})
    assert r.status_code == status, r.text
    assert r.json()["field"] == field and r.json()["error"] and "Traceback" not in r.text
    assert lab.store.history() == []  # nothing stored


def test_guard_refuses_size_type_host_and_paths(http, tmp_path):
    c, lab = http
    item = lab.queue()[0].id
    big = b'{"action": "skip", "pad": "' + b"x" * 1_100_000 + b'"}'
    r = c.post(f"/api/items/{item}", content=big, headers={"content-type": "application/json"})
    assert r.status_code == 413 and r.json()["field"] == "content-length"
    r = c.post(f"/api/items/{item}", content=b"action=skip", headers={"content-type": "application/x-www-form-urlencoded"})
    assert r.status_code == 415 and r.json()["field"] == "content-type"
    r = c.get("/api/task", headers={"host": "evil.example:8765"})
    assert r.status_code == 400 and r.json()["field"] == "host"
    assert c.get("/api/items/99999").status_code == 404
    r = c.get("/api/items/abc")
    assert r.status_code == 422 and r.json()["field"] == "item_id"
    r = c.get(f"/api/items/{item}/pictures/..%2F..%2F..%2Fetc%2Fpasswd")
    assert r.status_code in (404, 422) and "root:" not in r.text
    r = c.get(f"/api/items/{item}/pictures/mask")
    assert r.status_code == 422 and r.json()["field"] == "picture"
    for path in ("/static/../store.py", "/static/store.py", "/static/%2e%2e%2fstore.py"):
        r = c.get(path)
        assert r.status_code == 404 and "import" not in r.text, path
    assert c.get("/nowhere").json()["field"] == "path"
    assert lab.store.history() == []


def test_the_page_and_its_files_come_from_the_package(http):
    c, _ = http
    page = c.get("/")
    assert page.status_code == 200 and "/static/app.js" in page.text
    assert "http" not in page.text.replace("http-equiv", "")  # nothing from elsewhere
    js = c.get("/static/app.js")
    assert js.status_code == 200 and js.headers["content-type"].startswith("text/javascript")
    assert "default-src 'self'" in page.headers["content-security-policy"]


def test_a_label_round_trips_over_http_with_next_and_undo(tmp_path, jacquard_data):
    lab = labeller(jacquard_data, tmp_path / "m.db", model="grasp-default")
    with client(lab) as c:
        _round_trip(c, lab)
    lab.close()


def _round_trip(c, lab):
    first = c.get("/api/next").json()["item"]
    assert first["start_from"] == "file"  # simulated views have grasps.txt: they are the start
    proposals = first["guess"]["rects"]
    assert 0 < len(proposals) <= 5 and all(np.isfinite(p["quality"]) for p in proposals)  # the net's quality: not capped at 1
    assert lab.queue()[0].priority == pytest.approx(abs(max(p["quality"] for p in proposals) - 0.5), abs=1e-3)
    assert set(first["pictures"]) == {"rgb", "depth"}
    assert c.get(first["pictures"]["rgb"]).content[:8] == b"\x89PNG\r\n\x1a\n"
    r = c.post(f"/api/items/{first['id']}", json={"action": "label", "value": {"rects": first["start"]["rects"][:1]}})
    assert r.status_code == 200 and r.json()["item"]["id"] != first["id"]
    assert r.json()["progress"]["labelled"] == 1
    u = c.post("/api/undo", json={})
    assert u.json()["undone"] == first["id"] and u.json()["item"]["state"] == "open"
    h = c.get(f"/api/items/{first['id']}/history").json()["events"]
    assert [e["action"] for e in h] == ["label", "undo"] and h[0]["annotator"] == "ann"


def test_a_file_that_resolves_outside_data_is_refused(tmp_path, points_data):
    import shutil

    data = tmp_path / "data"
    shutil.copytree(points_data, data)
    secret = tmp_path / "secret.png"
    shutil.copy(data / "images" / "000001.png", secret)
    (data / "images" / "000001.png").unlink()
    (data / "images" / "000001.png").symlink_to(secret)  # inside DATA by name, outside by where it leads
    lab = labeller(data, tmp_path / "l.db")
    with client(lab) as c:
        item = lab.ids["images/000001.png"]
        r = c.get(f"/api/items/{item}/pictures/image")
        assert r.status_code == 422 and r.json()["field"] == "item" and "outside DATA" in r.json()["error"]
        ok = c.get(f"/api/items/{lab.ids['images/000000.png']}/pictures/image")
        assert ok.status_code == 200 and ok.content[:4] == b"\x89PNG"
    lab.close()


def test_a_cells_own_images_with_classes_given_export_as_a_points_folder(tmp_path, points_data):
    import shutil

    from graspkit.io.point_labels import read_point_labels

    raw = tmp_path / "raw"
    shutil.copytree(points_data / "images", raw / "cam")  # images only: no labels.json
    res = runner.invoke(cli, ["label", "serve", str(raw), "--db", str(tmp_path / "x.db"), "--model", "none"])
    assert res.exit_code == 2 and "--classes" in res.output
    lab = labeller(raw, tmp_path / "l.db", classes=["small", "large"], centre_classes=["large"])
    assert lab.next()["item"]["start"] is None
    ids = [it.id for it in lab.queue()]
    with pytest.raises(LabelError, match="value.centres\\[0\\].type"):
        lab.save(ids[0], {"action": "label", "value": {"points": [], "centres": [{"x": 1, "y": 1, "type": "small"}]}})
    lab.save(ids[0], {"action": "label", "value": {"points": [{"x": 3.5, "y": 4.25, "type": "large"}],
                                                   "centres": [{"x": 5, "y": 6, "type": "large"}]}})
    lab.close()
    lab = labeller(raw, tmp_path / "l.db")  # the classes are kept in the database
    assert lab.task.dataset.classes == ["small", "large"] and lab.progress()["labelled"] == 1
    lab.close()
    with pytest.raises(ValueError, match="this database labels"):
        labeller(raw, tmp_path / "l.db", classes=["nut"])
    export_labels(tmp_path / "l.db", "points", tmp_path / "out")
    ds = read_point_labels(tmp_path / "out")
    import cv2

    h, w = cv2.imread(str(raw / "cam" / "000000.png"), cv2.IMREAD_UNCHANGED).shape[:2]
    assert ds.classes == ["small", "large"] and ds.centre_classes == ["large"]
    im = ds.images[0]
    assert (im.file, im.width, im.height) == ("cam/000000.png", w, h)
    assert [(p.x, p.y, p.type) for p in im.points] == [(3.5, 4.25, "large")]
    assert [(p.x, p.y, p.type) for p in im.centres] == [(5.0, 6.0, "large")]
