"""The suction tool on analytic cases: a cup on a vertical slide (position servo) comes down on a
flat carton lying on a table, the vacuum goes on, the slide lifts 8 cm. A fully sealed cup carries
a carton whose weight is below the force limit (vacuum x cup area) and drops one above it; a cup
tilted beyond its lip's swivel, half over the carton's edge, or over a gap between two cartons does not
seal and lifts nothing (a tilt within the lip's swivel does seal); the leak rule's numbers."""

from __future__ import annotations

import numpy as np
import pytest

import graspkit.cell  # noqa: F401

mujoco = pytest.importorskip("mujoco")

from graspkit.cell import suction, world  # noqa: E402

G = 9.81
HALF = (0.04, 0.05, 0.03)  # the carton's half extents


def _rig(mass: float, tilt_deg: float = 0.0, gap: float | None = None, offset=(0.0, 0.0), travel: float = 0.0,
         cylinder: float | None = None):
    """A table plane, one carton (or two, ``gap`` apart) of ``mass`` kg each, or a ``cylinder`` of
    that radius lying on its side (axis along y, 12 cm long), and the suction tool (a lip of
    ``travel``: 0 rigid, else a bellows) hanging straight down (turned ``tilt_deg`` about y) from a
    carriage on a vertical slide."""
    spec = mujoco.MjSpec()
    world._apply_contact(spec)
    w = spec.worldbody
    w.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1, 1, 0.1])
    centres = [(0.0, 0.0)] if gap is None else [(-(gap / 2 + HALF[0]), 0.0), (gap / 2 + HALF[0], 0.0)]
    for i, (cx, cy) in enumerate(centres):
        b = w.add_body(name=f"box{i}", pos=[cx, cy, HALF[2] if cylinder is None else cylinder])
        b.add_freejoint()
        if cylinder is None:
            b.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=list(HALF), mass=mass,
                       friction=list(world.OBJECT_FRICTION), condim=4)
        else:
            b.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[cylinder, 0.06, 0], quat=[0.7071068, 0.7071068, 0, 0],
                       mass=mass, friction=list(world.OBJECT_FRICTION), condim=4)
    top = 2 * HALF[2] if cylinder is None else 2 * cylinder
    length = suction.PLATE + suction.TUBE + suction.HOUSING + 2 * suction.LIP_RADIUS
    car = w.add_body(name="carriage", pos=[offset[0], offset[1], top + length + 0.02], gravcomp=1.0)
    car.add_joint(name="z", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
    car.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.02, 0.02, 0.02], pos=[0, 0, 0.02], mass=1.0, contype=0,
                 conaffinity=0)
    q = np.zeros(4)
    mujoco.mju_axisAngle2Quat(q, [0, 1, 0], np.pi + np.deg2rad(tilt_deg))
    tool = suction.suction_tool_spec(travel=travel).worldbody.first_body()
    car.add_site(name="mount", quat=list(q)).attach_body(tool, "s_", "")
    for b in spec.bodies:
        if b.name.startswith("s_"):
            b.gravcomp = 1.0  # the controller carries the tool's own weight, as the cell's changer does
    spec.add_actuator(name="lift", target="z", trntype=mujoco.mjtTrn.mjTRN_JOINT, gainprm=[20000] + [0] * 9,
                      biasprm=[0, -20000, -800] + [0] * 7, biastype=mujoco.mjtBias.mjBIAS_AFFINE)
    m = spec.compile()
    boxes = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"box{i}") for i in range(len(centres))]
    return m, mujoco.MjData(m), suction.SuctionCup(m, "s_", boxes, travel=travel), boxes, top


def _pick(mass: float, probe=None, **kw) -> tuple[suction.Seal, float]:
    """Down onto the carton 6 mm into the cup's spring, vacuum on for 0.3 s, up 8 cm, hold 1 s:
    the seal before lifting and how far the (first) carton rose; ``probe(m, d)`` is called each
    step of the vacuum's 0.3 s."""
    m, d, cup, boxes, top = _rig(mass, **kw)

    def move(n: int, z0: float | None = None, z1: float | None = None) -> None:
        for k in range(n):
            if z0 is not None:
                s = (k + 1) / n
                d.ctrl[0] = z0 + (z1 - z0) * (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5)
            cup.update(d)
            mujoco.mj_step(m, d)

    move(100)
    down = -(d.site_xpos[cup.tcp_site][2] - top) - 0.006
    move(400, 0.0, down)
    cup.vacuum = True
    for _ in range(150):
        move(1)
        if probe is not None:
            probe(m, d)
    seal = cup.last
    rest = float(d.xpos[boxes[0]][2])
    move(500, down, down + 0.08)
    move(500)
    return seal, float(d.xpos[boxes[0]][2]) - rest


def test_the_force_limit_is_vacuum_times_cup_area():
    assert suction.CUP_AREA == pytest.approx(np.pi * 0.015 ** 2)
    assert suction.FORCE_LIMIT == pytest.approx(60e3 * 7.0686e-4, rel=1e-4)  # 42.4 N
    assert suction.holding_force(1.0) == suction.FORCE_LIMIT
    assert suction.holding_force(suction.SEAL_MIN) == 0.0 and suction.holding_force(0.2) == 0.0
    half_way = (1 + suction.SEAL_MIN) / 2
    assert suction.holding_force(half_way) == pytest.approx(suction.FORCE_LIMIT / 2)


@pytest.mark.parametrize("ratio,lifts", [(1.25, True), (0.8, False)])
def test_a_sealed_cup_lifts_a_carton_below_the_force_limit_and_drops_one_above(ratio, lifts):
    mass = suction.FORCE_LIMIT / (ratio * G)  # force limit / weight = ratio
    seal, rise = _pick(mass)
    assert seal.fraction == 1.0 and seal.force == pytest.approx(suction.FORCE_LIMIT)  # flat face: full ring
    if lifts:
        assert rise > 0.05  # carried (8 cm up, less the spring's give under the load)
    else:
        assert rise < 0.003  # torn off the cup at once: it stays on the table


def test_a_light_carton_is_carried_the_whole_way():
    seal, rise = _pick(0.3)
    assert seal.sealed and rise == pytest.approx(0.08 - 0.006, abs=0.004)


def test_the_swivel_lip_seals_on_a_face_tilted_within_its_range():
    seal, rise = _pick(0.3, tilt_deg=suction.SWIVEL_DEG - 5)
    assert seal.fraction == 1.0 and rise > 0.06


@pytest.mark.parametrize("case", [dict(tilt_deg=suction.SWIVEL_DEG + 10), dict(offset=(HALF[0], 0.0)), dict(gap=0.012)],
                         ids=["tilted", "over-the-edge", "over-a-gap"])
def test_a_cup_that_cannot_seal_lifts_nothing(case):
    seal, rise = _pick(0.3, **case)
    assert not seal.sealed and seal.fraction <= suction.SEAL_MIN
    assert rise < 0.003


def test_the_bellows_lip_follows_a_cylinder_of_its_smallest_radius_and_not_a_narrower_one():
    """The bin cell's bellows lip (4 mm per segment) seals on a bottle-like cylinder whose sag across
    the ring is within its travel, where a rigid ring rests on two points only; on a cylinder
    narrower than its smallest radius (30 mm) it does not seal either."""
    t = suction.BELLOWS_TRAVEL
    r_min = suction.smallest_radius(suction.CUP_DIAMETER, t)
    a = suction.CUP_DIAMETER / 2
    assert r_min == pytest.approx(0.0301, abs=2e-4) and r_min - np.sqrt(r_min ** 2 - a ** 2) == pytest.approx(t)
    assert suction.normal_tolerance_deg(suction.CUP_DIAMETER, t) == pytest.approx(np.degrees(np.arcsin(a / r_min)))
    assert suction.normal_tolerance_deg(suction.CUP_DIAMETER, 0.0) == suction.NORMAL_TOL_DEG
    wide = 1.5 * r_min  # sag 2.1 mm
    seal, rise = _pick(0.1, travel=t, cylinder=wide)
    assert seal.sealed and seal.fraction > suction.SEAL_MIN and rise > 0.06, seal
    seal, rise = _pick(0.1, travel=0.0, cylinder=wide)
    assert not seal.sealed and rise < 0.003, seal
    seal, rise = _pick(0.1, travel=t, cylinder=0.6 * r_min)  # sag 7 mm
    assert not seal.sealed and rise < 0.003, seal


@pytest.mark.parametrize("case", [dict(), dict(offset=(HALF[0], 0.0)), dict(gap=0.012)],
                         ids=["flat", "over-the-edge", "over-a-gap"])
def test_the_bellows_lip_seals_on_a_flat_face_and_still_not_over_an_edge_or_a_gap(case):
    seal, rise = _pick(0.3, travel=suction.BELLOWS_TRAVEL, **case)
    if case:
        assert not seal.sealed and rise < 0.003, seal
    else:
        # carried the carriage's 8 cm (the lip's and the compensator's springs give back what they took)
        assert seal.fraction == 1.0 and 0.07 < rise < 0.085, seal


def test_the_bellows_segments_keep_to_their_travel_under_a_full_vacuum():
    """A fully sealed bellows cup carries 42.4 N on 12 segments, 3.5 N each: their stops must hold
    it (the default limit of a 1 g segment let them 20 mm past the 4 mm stop here). No segment goes
    more than 1.5 mm past it when the vacuum comes on (the 42 N arrive in one step), none more than
    1 mm once it has settled, and the full ring lifts the carton."""
    worst = []

    def probe(m, d):
        give = [d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"s_give{i}")]]
                for i in range(suction.LIP_SEGMENTS)]
        worst.append(min(give))

    seal, rise = _pick(0.3, probe=probe, travel=suction.BELLOWS_TRAVEL)
    assert len(worst) == 150 and seal.fraction == 1.0 and rise > 0.07
    assert min(worst) > -suction.BELLOWS_TRAVEL - 0.0015, min(worst)
    assert min(worst[-50:]) > -suction.BELLOWS_TRAVEL - 0.001, min(worst[-50:])
