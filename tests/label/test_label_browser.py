"""graspkit label in a real browser: Playwright (Python) driving Debian's Chromium, headless, against a
real ``graspkit label serve`` process. Pairs are labelled with the keyboard, a rectangle drawn with
the mouse, points clicked; the server is killed with -9 and started again, and every label must be
in the database, the page must resume at the next open item, and the export must read back.

Screenshots of each task are kept: in ``$GRASPKIT_LABEL_SCREENSHOTS`` when set, else in a pytest
temporary folder (its path is printed). Without Chromium or Playwright the tests skip, saying which
is missing; in CI (``CI=true``, as ``.ci/run`` installs Chromium) they fail instead.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest

from conftest import Server
from graspkit.label.export import export_labels
from graspkit.label.store import Store

#: Debian's Chromium; GRASPKIT_CHROMIUM names another executable
CHROMIUM = os.environ.get("GRASPKIT_CHROMIUM", "/usr/bin/chromium")
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
        "--disable-component-update", "--disable-sync"]

pytestmark = pytest.mark.slow


def _missing() -> str | None:
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "playwright is not installed (pip install the dev extra)"
    if not (Path(CHROMIUM).is_file() and os.access(CHROMIUM, os.X_OK)):
        return f"no Chromium at {CHROMIUM} (apt-get install chromium; .ci/run does it)"
    return None


@pytest.fixture(scope="module")
def browser():
    why = _missing()
    if why:
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(f"in CI the browser tests must run: {why}")
        pytest.skip(why)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=ARGS)
        yield b
        b.close()


@pytest.fixture(scope="module")
def shots(tmp_path_factory) -> Path:
    folder = Path(os.environ.get("GRASPKIT_LABEL_SCREENSHOTS") or tmp_path_factory.mktemp("label-screenshots"))
    folder.mkdir(parents=True, exist_ok=True)
    print(f"\nlabel screenshots: {folder}")
    return folder


def _page(browser, server: Server):
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.goto(server.url + "/")
    _wait_shown(page, 1)
    return page, errors


def _shown(page) -> int:
    return int(page.evaluate("document.body.dataset.shown || '0'"))


def _wait_shown(page, n: int) -> None:
    page.wait_for_function("(n) => Number(document.body.dataset.shown || 0) >= n", arg=n, timeout=20_000)


def _press(page, key: str) -> None:
    """A key that saves or undoes: wait until the next item is on screen."""
    n = _shown(page)
    page.keyboard.press(key)
    _wait_shown(page, n + 1)


def _item(page) -> int:
    return int(page.evaluate("document.body.dataset.item"))


def _restart(server: Server, browser, shots: Path, name: str):
    """kill -9, start again, open the page: it must show the first open item again."""
    server.kill9()
    server.start()
    page, errors = _page(browser, server)
    page.screenshot(path=str(shots / f"{name}-after-restart.png"))
    return page, errors


def _labels(db: Path) -> dict[int, object]:
    s = Store(db)
    try:
        return {it.id: it.value for it in s.items() if it.state == "labelled"}
    finally:
        s.close()


def test_pairs_with_the_keyboard_survive_kill_9(browser, shots, tmp_path, pairs_data):
    from graspkit.io.container_scans import read_pick_labels

    server = Server(pairs_data, tmp_path / "pairs.db", "--annotator", "kb", "--model", "verify-default").start()
    try:
        page, errors = _page(browser, server)
        assert "p(failure)" in page.inner_text("#guess")  # the model's guess is shown
        want: dict[int, dict] = {}
        for key, label in (("s", "success"), ("f", "failure"), ("n", "not_evaluable")):
            want[_item(page)] = {"label": label, "mode": ""}
            _press(page, key)
        skipped = _item(page)
        _press(page, "k")
        _press(page, "u")  # undo the skip: the skipped pair is back
        assert _item(page) == skipped
        page.keyboard.press("m")
        page.keyboard.type("dropped")
        page.keyboard.press("Enter")
        want[_item(page)] = {"label": "failure", "mode": "dropped"}
        _press(page, "f")
        assert "4 labelled" in page.inner_text("#progress")
        page.screenshot(path=str(shots / "pairs.png"))
        marks = page.evaluate("performance.getEntriesByName('item-ready').length")
        assert marks == 6  # every save and undo measured in the page (figures: benchmarks/label_bench.py)
        assert not errors, errors
        page.close()

        page, errors = _restart(server, browser, shots, "pairs")
        assert _labels(server.db) == want  # every label committed before the kill is there
        assert "4 labelled" in page.inner_text("#progress")
        assert _item(page) not in want
        assert not errors, errors
        page.close()
    finally:
        server.stop()
    export_labels(server.db, "verify-labels", tmp_path / "out")
    got = read_pick_labels(tmp_path / "out" / "labels.csv")
    assert sorted(((p.label, p.mode) for p in got), key=repr) == sorted(
        (({"success": 0, "failure": 1}.get(v["label"]), v["mode"]) for v in want.values()), key=repr)


def test_a_rectangle_drawn_with_the_mouse_survives_kill_9(browser, shots, tmp_path, jacquard_data):
    from graspkit.io.jacquard import find_jacquard, read_jacquard

    server = Server(jacquard_data, tmp_path / "rect.db", "--annotator", "mouse").start()
    try:
        page, errors = _page(browser, server)
        item = _item(page)
        n_start = page.evaluate("graspkitLabel.item.start.rects.length")
        width = page.evaluate("document.querySelector('#canvas').width")
        box = page.locator("#canvas").bounding_box()
        scale = box["width"] / width

        def to_screen(x, y):
            return box["x"] + (x + 0.0) * scale, box["y"] + (y + 0.0) * scale

        page.keyboard.press("Escape")  # select none, so that the drag draws rather than moves
        page.mouse.move(*to_screen(60, 100))
        page.mouse.down()
        page.mouse.move(*to_screen(100, 100), steps=4)
        page.mouse.move(*to_screen(140, 100), steps=4)
        page.mouse.up()
        page.keyboard.press("q")  # turn by 5 degrees
        page.keyboard.press("w")  # a wider jaw (+2 px)
        page.keyboard.press("p")  # negative
        page.screenshot(path=str(shots / "rectangles.png"))
        _press(page, "Enter")
        assert _item(page) != item
        other = _item(page)
        proposals = page.evaluate("graspkitLabel.item.guess.rects")
        assert 0 < len(proposals) <= 5
        page.keyboard.press("g")  # the model's proposals instead of the file's rectangles
        page.screenshot(path=str(shots / "rectangles-proposals.png"))
        _press(page, "Enter")
        assert not errors, errors
        page.close()

        page, errors = _restart(server, browser, shots, "rectangles")
        labels = _labels(server.db)
        assert [(r["x"], r["y"], r["positive"]) for r in labels[other]["rects"]] == \
            [pytest.approx((p["x"], p["y"], True), abs=1e-3) for p in proposals]
        rects = labels[item]["rects"]
        assert len(rects) == n_start + 1
        drawn = rects[-1]
        assert drawn["positive"] is False
        assert (drawn["x"], drawn["y"]) == pytest.approx((100, 100), abs=1.0)
        assert drawn["opening"] == pytest.approx(80, abs=1.5)
        assert drawn["angle"] == pytest.approx(math.radians(5), abs=0.02)
        assert drawn["jaw"] == pytest.approx(max(6, round(width / 20)) + 2, abs=1e-6)
        page.close()
    finally:
        server.stop()
    export_labels(server.db, "jacquard", tmp_path / "out")
    store = Store(server.db)
    names = {it.id: Path(it.key).name for it in store.items()}
    store.close()
    got = {f.name: len(read_jacquard(f).grasps) for f in find_jacquard(tmp_path / "out")}
    assert got == {names[item]: n_start, names[other]: len(proposals)}  # the drawn negative is not Jacquard's


def test_points_clicked_survive_kill_9(browser, shots, tmp_path, points_data):
    from graspkit.io.point_labels import read_point_labels

    server = Server(points_data, tmp_path / "points.db", "--annotator", "clicker", "--model", "none").start()
    try:
        page, errors = _page(browser, server)
        item = _item(page)
        start = page.evaluate("graspkitLabel.item.start")
        box = page.locator("#canvas").bounding_box()
        scale = box["width"] / page.evaluate("document.querySelector('#canvas').width")
        clicks = [("2", "points", 50, 60), ("3", "points", 100, 120), ("1", "centres", 70, 80)]
        layer = "points"
        for key, want_layer, x, y in clicks:
            if want_layer != layer:
                page.keyboard.press("c")
                layer = want_layer
            page.keyboard.press(key)
            page.mouse.click(box["x"] + x * scale, box["y"] + y * scale)
        page.screenshot(path=str(shots / "points.png"))
        _press(page, "Enter")
        assert not errors, errors
        page.close()

        page, errors = _restart(server, browser, shots, "points")
        value = _labels(server.db)[item]
        classes, centre_classes = ["small", "medium", "large"], ["small", "medium", "large"]
        assert value["points"][:len(start["points"])] == [{k: p[k] for k in ("x", "y", "type", "radius")}
                                                          for p in start["points"]]
        new = value["points"][len(start["points"]):]
        assert [p["type"] for p in new] == [classes[1], classes[2]]
        for p, (_, _, x, y) in zip(new, clicks):  # a click on pixel centre (x, y) stores (x - 0.5, y - 0.5)
            assert (p["x"], p["y"]) == pytest.approx((x - 0.5, y - 0.5), abs=1.0)
        c = value["centres"][-1]
        assert c["type"] == centre_classes[0] and (c["x"], c["y"]) == pytest.approx((69.5, 79.5), abs=1.0)
        page.close()
    finally:
        server.stop()
    export_labels(server.db, "points", tmp_path / "out")
    ds = read_point_labels(tmp_path / "out")
    assert len(ds) == 1 and len(ds.images[0].points) == len(start["points"]) + 2
