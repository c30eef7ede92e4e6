"""The import graph is the stack of docs/architecture.md: import-linter's contracts in pyproject.toml
hold for graspkit's source, and the same contracts break on a copy of it with one wrong-way import
added (function-local imports count: graspkit imports much inside functions)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / "src"
PYPROJECT = ROOT / "pyproject.toml"
LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")  # installed by the `dev` extra


def lint(src: Path, cwd: Path) -> subprocess.CompletedProcess:
    """``lint-imports`` with this repository's contracts on the ``graspkit`` package under ``src``."""
    assert LINT_IMPORTS.is_file(), f"{LINT_IMPORTS} missing: pip install -e '.[dev]' installs import-linter"
    env = {**os.environ, "PYTHONPATH": str(src), "NO_COLOR": "1", "COLUMNS": "200"}
    return subprocess.run([str(LINT_IMPORTS), "--config", str(PYPROJECT), "--no-cache", "--no-logo"],
                          cwd=cwd, env=env, capture_output=True, text=True, timeout=120)


def test_the_import_contracts_hold(tmp_path):
    r = lint(SRC, tmp_path)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out
    m = re.search(r"Contracts: (\d+) kept, 0 broken", out)
    assert m and int(m.group(1)) >= 2, out


WRONG_WAY = {
    # where a wrong-way import goes (appended to that file) -> what the linter must report
    "io imports a job, inside a function": (
        "io/atomic.py", "\n\ndef _wrong_way():\n    from graspkit.grasp.sample import find_samples\n\n"
                        "    return find_samples\n",
        ["graspkit.io is not allowed to import graspkit.grasp", "graspkit.io.atomic -> graspkit.grasp.sample"]),
    "geometry imports io": (
        "geometry/camera.py", "\nfrom graspkit.io.errors import DataFormatError  # noqa: E402\n",
        ["graspkit.geometry is not allowed to import graspkit.io"]),
    "a job imports another job": (
        "scene/pose.py", "\n\ndef _wrong_way():\n    import graspkit.material.predict\n",
        ["the jobs are independent", "graspkit.scene is not allowed to import graspkit.material"]),
    "a shared layer imports the model registry": (
        "nn/bundle.py", "\n\ndef _wrong_way():\n    import graspkit.models\n",
        ["graspkit.nn is not allowed to import graspkit.models"]),
    "a job imports the command line": (
        "points/locator.py", "\n\ndef _wrong_way():\n    from graspkit.cli import demo\n",
        ["graspkit.points is not allowed to import graspkit.cli"]),
}


def _copy_sources(dest: Path) -> Path:
    """The ``.py`` files of ``src/graspkit`` (not the model bundles) under ``dest/src``."""
    def data_files(folder, names):
        return [n for n in names if n == "__pycache__" or (Path(folder, n).is_file() and not n.endswith(".py"))]

    shutil.copytree(SRC / "graspkit", dest / "src" / "graspkit", ignore=data_files)
    return dest / "src"


@pytest.mark.parametrize("case", sorted(WRONG_WAY))
def test_a_wrong_way_import_breaks_the_contracts(tmp_path, case):
    file, code, expected = WRONG_WAY[case]
    src = _copy_sources(tmp_path)
    with open(src / "graspkit" / file, "a") as f:
        f.write(code)
    r = lint(src, tmp_path)
    out = r.stdout + r.stderr
    assert r.returncode == 1 and "BROKEN" in out, out
    for line in expected:
        assert line in out, out


def test_a_new_sub_package_needs_a_layer(tmp_path):
    """``exhaustive``: a new room of graspkit (a package or a top-level module) is refused until
    pyproject.toml gives it a layer, so nothing grows outside the contract."""
    src = _copy_sources(tmp_path)
    (src / "graspkit" / "fleet").mkdir()
    (src / "graspkit" / "fleet" / "__init__.py").write_text("")
    r = lint(src, tmp_path)
    out = r.stdout + r.stderr
    assert r.returncode == 1 and "graspkit.fleet" in out, out
