"""Simulated scene folders for evaluation: a bin/floor scene plus the scene config that fits it."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from graspkit.io.atomic import write_json
from graspkit.scene.config import SceneConfig, Workspace
from graspkit.sim.bin_scene import BinScene, BinSceneConfig, simulate_bin_scene, write_bin_scene


def sim_config_for(cfg: SceneConfig, container: str) -> BinSceneConfig:
    """The simulator's settings whose ground-truth tools follow ``cfg``'s tool configuration."""
    return BinSceneConfig(container=container,
                          max_gripper_width=cfg.tool.gripper_opening - cfg.tool.gripper_clearance,
                          cup_diameter=cfg.tool.cup_diameter)


def scene_config_for(scene: BinScene, base: SceneConfig) -> SceneConfig:
    """``base`` with its workspace set to the scene's (inside the bin walls)."""
    ws = scene.workspace
    return replace(base, workspace=Workspace(x=tuple(ws["x"]), y=tuple(ws["y"]), z=tuple(ws["z"]),
                                             max_range=base.workspace.max_range))


def write_scene_set(out: str | Path, n: int, seed: int, container: str = "mixed",
                    base: SceneConfig | None = None, progress=None) -> list[Path]:
    """``n`` scene folders ``out/scene_<i>`` (cloud.pcd, depth.png, rgb.png, labels.png, camera.json,
    scene.json, config.json); ``container`` = bin, floor or mixed (alternating)."""
    base = base or SceneConfig()
    if container not in ("bin", "floor", "mixed"):
        raise ValueError(f"container must be bin, floor or mixed, got {container!r}")
    paths = []
    items = range(n)
    for i in progress(items) if progress else items:
        kind = container if container != "mixed" else ("bin", "floor")[i % 2]
        scene = simulate_bin_scene(seed * 100_003 + i, sim_config_for(base, kind))
        d = write_bin_scene(Path(out) / f"scene_{i:04d}", scene)
        write_json(d / "config.json", scene_config_for(scene, base).to_dict())
        paths.append(d)
    return paths
