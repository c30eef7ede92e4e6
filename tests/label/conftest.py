"""Tiny data of each task kind (seconds to make), and a real ``graspkit label serve`` process."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

SRC = str(Path(__file__).resolve().parents[2] / "src")


@pytest.fixture(scope="session")
def pairs_data(tmp_path_factory) -> Path:
    """One simulated unloading sequence of 5 picks (4 consecutive pairs... and their labels.csv)."""
    from graspkit.sim.container import SimConfig, simulate_dataset

    out = tmp_path_factory.mktemp("pairs") / "data"
    simulate_dataset(out, 1, seed=3, cfg=SimConfig(picks=(5, 5)))
    return out


@pytest.fixture(scope="session")
def jacquard_data(tmp_path_factory) -> Path:
    """Two views from the grasp simulator (Jacquard files with grasps.txt and camera.json)."""
    from graspkit.sim.tabletop import write_scenes

    out = tmp_path_factory.mktemp("jacquard") / "data"
    write_scenes(out, 2, seed=0)
    return out


@pytest.fixture(scope="session")
def points_data(tmp_path_factory) -> Path:
    """Three simulated support images (grasp points and centres of gravity)."""
    from graspkit.points.simulate import simulate

    out = tmp_path_factory.mktemp("points") / "data"
    simulate("supports", 3, out, seed=0)
    return out


@pytest.fixture(scope="session")
def cornell_data(tmp_path_factory) -> Path:
    """Two hand-made Cornell images in a numbered sub-folder, one with a negative file."""
    root = tmp_path_factory.mktemp("cornell") / "data"
    folder = root / "01"
    folder.mkdir(parents=True)
    rng = np.random.default_rng(0)
    for name in ("pcd0100", "pcd0101"):
        cv2.imwrite(str(folder / f"{name}r.png"), rng.integers(0, 255, (48, 64, 3), dtype=np.uint8))
        cv2.imwrite(str(folder / f"{name}d.tiff"), rng.uniform(0.6, 0.8, (48, 64)).astype(np.float32))
    (folder / "pcd0100cpos.txt").write_text("10 10\n30 10\n30 20\n10 20\n")
    (folder / "pcd0100cneg.txt").write_text("40 30\n40 40\n35 40\n35 30\n")
    return root


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """``graspkit label serve`` as a real uvicorn process on a loopback port (killed with -9 by tests)."""

    def __init__(self, data: Path, db: Path, *args: str, log: Path | None = None) -> None:
        self.data, self.db, self.args, self.port = data, db, args, free_port()
        self.log = log or db.with_suffix(".log")
        self.proc: subprocess.Popen | None = None

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self, timeout: float = 90.0) -> "Server":
        import httpx

        env = {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}
        with open(self.log, "ab") as log:
            self.proc = subprocess.Popen([sys.executable, "-m", "graspkit.cli.main", "--quiet", "label", "serve",
                                          str(self.data), "--db", str(self.db), "--port", str(self.port), *self.args],
                                         stdout=log, stderr=subprocess.STDOUT, env=env)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"label serve exited with {self.proc.returncode}: {self.log.read_text()[-2000:]}")
            try:
                if httpx.get(self.url + "/api/task", timeout=1).status_code == 200:
                    return self
            except httpx.HTTPError:
                time.sleep(0.1)
        raise RuntimeError(f"label serve did not answer within {timeout} s: {self.log.read_text()[-2000:]}")

    def kill9(self) -> None:
        assert self.proc is not None
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(timeout=30)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.kill9()
