"""Scenario ``container``: paper 000's cell in physics (issue 16).

A parcel wall in a 20 ft or 40 ft container (the verify simulator's wall:
:func:`graspkit.sim.container.build_wall`, three rows of stacks, the rest of the load behind as one
block) stands in MuJoCo, each parcel of rows 0-2 a free box with a mass; an **unloader** takes the
parcels from the front with a suction pad and pulls each onto its nose plate; the **laser scanner**
scans the container before and after every pick; the **verify** job
(``graspkit.load("verify-default")``, its predictor) judges each pick from the two scans, and its
verdicts are scored against what the physics did.

- **Unloader**: a Cartesian gantry (slides along, across and up the container, position servos,
  gravity compensated) carrying the suction tool of :mod:`.suction` turned to face the wall, with a
  :data:`PAD` lip ring (force limit 60 kPa x 78.5 cm² = 471 N) on its spring-loaded slide, and under
  it a nose plate whose top is :data:`PAD_ABOVE_PLATE` below the pad's centre. A UR5e on a fixed
  base reaches 0.85 m and cannot unload a 2.4 m wall; container unloaders are gantries or arms on
  moving platforms, and paper 000's system pulls parcels onto a conveyor.
- **Parcels**: sizes from the verify simulator's ranges (30-70 x 30-55 x 20-55 cm), masses from a
  density of :data:`DENSITY` kg/m³ (a parcel of 0.1 m³ weighs 3-15 kg), cardboard friction.
- **Laser scanner**: the verify simulator's (:func:`graspkit.sim.container.scan_world`: a SICK LMS
  200-like pattern, yaw 109-30 degrees at 1 degree, nodding rows, its range noise, dropouts, grazing
  losses and mixed pixels) ray-casting the container and the **MuJoCo state's** boxes (parcels and
  gantry, at their simulated poses, however they fell), placed as that simulator places it: 1.5-2.4
  m in front of the wall, 0.35-0.5 m up, up to 0.3 m off the axis.
- **A pick** (:func:`pick_once`): the unloader's planner chooses, as the verify simulator's robot
  does, a parcel with nothing on top of it or in front of it that the scanner sees, high ones first
  (from the truth: the unloader's own perception is not graspkit's, and paper 000 judges its picks,
  not its choices), and aims at it with an error of :data:`AIM_SIGMA` across and up (its perception);
  the gantry brings the plate level with the parcel's bottom, drives the pad onto its front face
  until the spring is pushed in :data:`PRESS` (a guarded move; nothing within 15 cm: a miss),
  vacuum, :data:`VACUUM_S`, pulls it back onto the plate, and drives out of the scanner's view (behind
  it); a parcel on the plate is then taken away by the unloader's conveyor (moved out of the world).
- **Truth** (scoring only): the pick **succeeded** when the target has left the scanner's view and
  no other parcel moved more than :data:`MOVED` (paper 000's labels: a neighbour pulled down is a
  failure); otherwise ``shifted`` (the target still in its stack, drawn nearer the scanner),
  ``pushed`` (still in its stack, pushed farther: the pad's approach pushed it back, often tipping
  it; from the twenty-fifth session, earlier runs counted it as ``shifted``), ``dropped`` (it lies on the
  floor or elsewhere in view), ``neighbour`` (it left, another moved), ``untouched`` (nothing moved:
  the pad reached no parcel; such pairs are not evaluated, as paper 000 leaves the pairs where only
  the robot moved unlabelled).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

PAD = 0.10  # m, the lip ring's diameter
PAD_ABOVE_PLATE = 0.10  # m from the plate's top to the pad's centre
PLATE = (0.60, 0.14, 0.005)  # half sizes (m): 1.2 m long, 28 cm wide (below the narrowest parcel, so it never meets the neighbours), 1 cm thick
PLATE_BELOW = 0.003  # m: the plate's top this far below the parcel's bottom (it slides down onto the plate)
DENSITY = (30.0, 150.0)  # kg/m^3
PARCEL_FRICTION = 0.5
AIM_SIGMA = 0.02  # m
PRESS = 0.006
SEARCH = 0.15  # m past the face the guarded approach goes at most
VACUUM_S = 0.3
PULL_SPEED = 0.3  # m/s, max slide speed while pulling a parcel onto the plate
CARRY_SPEED = 0.5  # m/s while carrying it out of view
SPEED = 0.8  # m/s otherwise
ACCEL = 1.5  # m/s^2
MOVED = 0.05  # m: another parcel that moved more than this makes the pick a failure
PARK_BEHIND = 0.8  # m behind the scanner where the unloader waits while it scans
SLIDES = ("gantry_x", "gantry_y", "gantry_z", "reach")  # the carriage's three, and the pad's along the plate
REACH_IN = -0.7  # m: the pad drawn back over the plate (the reach slide)
HIT_FORCE = 150.0  # N: the approach stops when the unloader presses on a parcel this hard anywhere but the pad
UNLOADED = (-60.0, -5.0)  # m: where the unloader's conveyor puts the parcels it took (far behind the scanner)
OUTCOMES = ("success", "shifted", "pushed", "dropped", "neighbour", "untouched")


@dataclass
class ContainerCell:
    model: object
    arm_qpos: np.ndarray  # the gantry's three slides (the executor's "arm")
    arm_dof: np.ndarray
    arm_ctrl: np.ndarray
    grip_ctrl: int
    tcp_site: int
    parcel_bodies: np.ndarray
    parcel_qpos: np.ndarray
    object_geoms: np.ndarray
    robot_geoms: np.ndarray
    pad_geoms: np.ndarray
    table_geom: int
    bin_geoms: np.ndarray
    boxes: list  # graspkit.sim.container.Box of each free parcel, as built
    static: list  # the bulk block(s) behind
    length: float
    width: float
    height: float
    scanner: np.ndarray
    pitch_start: float
    pitch_step: float
    park: np.ndarray  # the unloader's slides while it waits for a scan (behind the scanner)
    scan_geoms: list  # what the scanner can see besides the container: parcels, the load behind, the unloader


def build_container_cell(seed: int, run: int):
    """The container, its wall and the unloader for run ``run`` of seed ``seed``; returns the cell
    and the run's generator (drawn as the verify simulator draws a sequence)."""
    import mujoco

    from graspkit.cell.suction import suction_tool_spec
    from graspkit.cell.world import _apply_contact, _box
    from graspkit.sim.container import CONTAINERS, SimConfig, build_wall

    cfg = SimConfig()
    rng = np.random.default_rng([seed, run, 1000])
    kind = cfg.containers[int(rng.integers(len(cfg.containers)))]
    L, W, H = CONTAINERS[kind]
    x_face = float(rng.uniform(2.6, min(L - 3.0, 4.5)))
    boxes = build_wall(rng, cfg, L, W, H, x_face)
    scanner = np.array([x_face - rng.uniform(*cfg.scanner_gap), rng.uniform(*cfg.scanner_lateral),
                        rng.uniform(*cfg.scanner_height)])
    pitch_start = float(rng.uniform(*cfg.scanner.pitch_start))
    pitch_step = float(rng.uniform(*cfg.scanner.pitch_step))

    spec = mujoco.MjSpec()
    _apply_contact(spec)
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 640, 480
    w = spec.worldbody
    w.add_light(name="inside", pos=[x_face - 1.5, 0, H - 0.1], dir=[1, 0, -0.3], diffuse=[0.7, 0.7, 0.7])
    metal = (0.55, 0.57, 0.6, 1)
    _box(w, "floor", (L / 2 + 2, W / 2 + 0.1, 0.05), (L / 2, 0, -0.05), (0.45, 0.42, 0.4, 1),
         friction=[0.6, 0.005, 0.0001])
    _box(w, "roof", (L / 2 + 2, W / 2 + 0.1, 0.05), (L / 2, 0, H + 0.05), metal, group=3)
    _box(w, "wall_l", (L / 2 + 2, 0.05, H / 2), (L / 2, W / 2 + 0.05, H / 2), metal)
    _box(w, "wall_r", (L / 2 + 2, 0.05, H / 2), (L / 2, -W / 2 - 0.05, H / 2), metal)
    _box(w, "wall_end", (0.05, W / 2, H / 2), (L + 0.05, 0, H / 2), metal)
    _box(w, "unloaded", (8.0, 8.0, 0.05), (UNLOADED[0] + 4.5, UNLOADED[1] + 4.5, -0.05), (0.3, 0.3, 0.3, 1), group=3)
    free, static = [], []
    for b in boxes:
        if b.kind == "bulk":
            static.append(b)
            _box(w, f"bulk{len(static) - 1}", tuple(b.size / 2), tuple(b.center), (0.6, 0.48, 0.33, 1))
            continue
        k = len(free)
        free.append(b)
        body = w.add_body(name=f"parcel{k}", pos=list(b.center), quat=[np.cos(b.yaw / 2), 0, 0, np.sin(b.yaw / 2)])
        body.add_freejoint(name=f"parcel{k}_free")
        mass = float(rng.uniform(*DENSITY)) * float(np.prod(b.size))
        shade = rng.uniform(0.85, 1.1)
        body.add_geom(name=f"parcel{k}_geom", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(b.size / 2 - 0.001),
                      mass=mass, rgba=[0.62 * shade, 0.47 * shade, 0.3 * shade, 1],
                      friction=[PARCEL_FRICTION, 0.01, 0.0001])
    # the unloader: three slides, the pad facing +x, the nose plate under it
    # the carriage: its origin at the nose plate's front edge, PAD_ABOVE_PLATE above the plate's top
    g = w.add_body(name="gantry", pos=[0, 0, 0])
    for name, axis in zip(SLIDES[:3], ([1, 0, 0], [0, 1, 0], [0, 0, 1])):
        g.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis, range=[-30, 30], damping=200.0,
                    armature=5.0)
    g.gravcomp = 1.0
    g.add_geom(name="nose", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(PLATE),
               pos=[-PLATE[0], 0, -PAD_ABOVE_PLATE - PLATE[2]], mass=20.0, rgba=[0.3, 0.3, 0.32, 1],
               friction=[0.3, 0.005, 0.0001])
    g.add_geom(name="mast", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.04, 0.04, 0.3], pos=[-1.1, 0, 0.2], mass=5.0,
               rgba=[0.85, 0.55, 0.1, 1])
    # the pad's arm slides along the plate (the reach); the tool's axis (its z) along +x, turned about y by
    # +90 degrees, its lip about at the arm's origin
    arm = g.add_body(name="pad_arm", pos=[0, 0, 0])
    arm.add_joint(name="reach", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0], range=[REACH_IN - 0.1, 0.4],
                  damping=100.0, armature=2.0)
    arm.gravcomp = 1.0
    arm.add_geom(name="beam", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.3, 0.02, 0.02], pos=[-0.42, 0, 0], mass=2.0,
                 rgba=[0.85, 0.55, 0.1, 1])
    tool_frame = arm.add_frame(pos=[-0.12, 0, 0], quat=[np.cos(np.pi / 4), 0, np.sin(np.pi / 4), 0])
    tool_frame.attach_body(suction_tool_spec(mass=1.0, diameter=PAD).worldbody.first_body(), "pt_", "")
    # the pad holds up to 471 N, ten times the small cups': with the default soft limits its spring's
    # end stop and its swivel's gave way 25 mm under a parcel that resisted, and the lip peeled off
    # (seed 2); stiffer limits, at the time constant of the changer's welds
    for j in spec.joints:
        if j.name in ("pt_compliance", "pt_swivel"):
            j.solref_limit = [0.004, 1.0]
    # position servos (stiffness, damping): the carriage carries ~30 kg and a parcel, the reach ~3 kg; the
    # servos' damping is integrated implicitly (explicit Euler went unstable on the light reach)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    for name, (kp, kv) in zip(SLIDES, [(2e5, 8e3)] * 3 + [(3e4, 6e2)]):
        spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          gainprm=[kp] + [0] * 9, biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                          biasprm=[0, -kp, -kv] + [0] * 7, forcerange=[-5000, 5000], forcelimited=True)
    # behind the scanner, looking at the wall and a little down (the key frames)
    w.add_camera(name="overview", pos=[scanner[0] - 1.4, -0.5, 1.9], xyaxes=[0.25, -0.97, 0, 0.3, 0.08, 0.95], fovy=75)
    spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
    spec.visual.headlight.ambient = [0.3, 0.3, 0.3]
    model = spec.compile()
    for b in range(model.nbody):
        if model.body(b).name.startswith("pt_"):
            model.body_gravcomp[b] = 1.0

    def idn(kind_, name):
        return mujoco.mj_name2id(model, kind_, name)

    jids = [idn(mujoco.mjtObj.mjOBJ_JOINT, n) for n in SLIDES]
    bodies = np.array([idn(mujoco.mjtObj.mjOBJ_BODY, f"parcel{k}") for k in range(len(free))], int)
    parcel_bodies = set(bodies.tolist())
    collide = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
    gantry_bodies = {b for b in range(model.nbody) if model.body(b).name in ("gantry", "pad_arm")
                     or model.body(b).name.startswith("pt_")}
    object_geoms = np.array([g_ for g_ in range(model.ngeom) if model.geom_bodyid[g_] in parcel_bodies])
    robot_geoms = np.array([g_ for g_ in range(model.ngeom) if model.geom_bodyid[g_] in gantry_bodies and collide[g_]])
    cell = ContainerCell(
        model=model, arm_qpos=np.array([model.jnt_qposadr[j] for j in jids]),
        arm_dof=np.array([model.jnt_dofadr[j] for j in jids]),
        arm_ctrl=np.array([idn(mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in SLIDES]), grip_ctrl=-1,
        tcp_site=idn(mujoco.mjtObj.mjOBJ_SITE, "pt_tcp"), parcel_bodies=bodies,
        parcel_qpos=np.array([model.jnt_qposadr[model.body_jntadr[b]] for b in bodies], int),
        object_geoms=object_geoms, robot_geoms=robot_geoms,
        pad_geoms=np.zeros(0, int), table_geom=idn(mujoco.mjtObj.mjOBJ_GEOM, "floor"),
        bin_geoms=np.zeros(0, int), boxes=free, static=static, length=L, width=W, height=H, scanner=scanner,
        pitch_start=pitch_start, pitch_step=pitch_step, park=_park(scanner),
        scan_geoms=[*object_geoms.tolist(), *robot_geoms.tolist(),
                    *(idn(mujoco.mjtObj.mjOBJ_GEOM, f"bulk{i}") for i in range(len(static)))])
    return cell, rng


def _park(scanner: np.ndarray) -> np.ndarray:
    """The unloader's slides where it waits while the scanner scans: behind the scanner, low, the pad
    drawn back over the plate."""
    return np.array([scanner[0] - PARK_BEHIND, 0.0, PAD_ABOVE_PLATE + 0.15, REACH_IN])


def new_data(cell: ContainerCell, settle_s: float = 1.0):
    """A fresh state: the gantry parked, the wall settled under gravity for ``settle_s``."""
    import mujoco

    d = mujoco.MjData(cell.model)
    d.qpos[cell.arm_qpos] = cell.park
    d.ctrl[cell.arm_ctrl] = cell.park
    mujoco.mj_forward(cell.model, d)
    for _ in range(int(settle_s / cell.model.opt.timestep)):
        mujoco.mj_step(cell.model, d)
    return d


# --- the scanner ----------------------------------------------------------------------------------

def _box_meshes(model, data, geoms) -> list[tuple[np.ndarray, np.ndarray]]:
    import mujoco

    from graspkit.sim.container import oriented_box_mesh

    out = []
    for g in geoms:
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
            out.append(oriented_box_mesh(data.geom_xpos[g], 2 * model.geom_size[g], data.geom_xmat[g].reshape(3, 3)))
        elif model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CYLINDER:  # the tool's parts, as boxes around them
            r, h = model.geom_size[g][:2]
            out.append(oriented_box_mesh(data.geom_xpos[g], [2 * r, 2 * r, 2 * h], data.geom_xmat[g].reshape(3, 3)))
    return out


def scan(cell: ContainerCell, data, rng: np.random.Generator, seq_num: int):
    """One laser scan of the current state (a :class:`graspkit.io.container_scans.ContainerScan`)."""
    from graspkit.sim.container import ScannerModel, World, scan_world

    world = World(cell.length, cell.width, cell.height, [], cell.scanner.copy(), None, False, cell.pitch_start,
                  cell.pitch_step, meshes=_box_meshes(cell.model, data, cell.scan_geoms))
    return scan_world(world, rng, ScannerModel(), seq_num)


def scan_picture(before, after) -> np.ndarray:
    """The two scans as range images (the verify job's own projection) and their difference: grey
    ranges, red farther after the pick, blue nearer."""
    from graspkit.verify.range_image import RangeGrid, project_scan

    grid = RangeGrid(width=80, height=96)
    ia, ib = project_scan(before, grid), project_scan(after, grid)
    a = np.where(ia.valid, ia.range_mm / 1e3, np.nan)
    b = np.where(ib.valid, ib.range_mm / 1e3, np.nan)

    def grey(r):
        g = np.clip(255 * (1 - np.nan_to_num(r, nan=8.0) / 6.0), 0, 255).astype(np.uint8)
        return np.repeat(g[..., None], 3, axis=2)

    diff = np.nan_to_num(b - a, nan=0.0)
    d = np.full(a.shape + (3,), 90, np.uint8)
    d[diff > 0.05] = (220, 40, 40)
    d[diff < -0.05] = (40, 90, 230)
    img = np.hstack([grey(a), np.full((a.shape[0], 3, 3), 255, np.uint8), grey(b),
                     np.full((a.shape[0], 3, 3), 255, np.uint8), d])
    return np.repeat(np.repeat(img, 3, axis=0), 3, axis=1)[::-1]


# --- one pick -------------------------------------------------------------------------------------

@dataclass
class ContainerPick:
    run: int
    pick: int
    target: int
    size: list = field(default_factory=list)
    mass: float = 0.0
    aim: list = field(default_factory=list)  # m, where the pad was aimed (truth + the aim error)
    pressed_mm: float | None = None
    hit_n: float | None = None  # the largest force of the unloader (not its pad) on a parcel while reaching
    seal: float | None = None
    outcome: str = "untouched"  # truth, one of OUTCOMES
    success: bool = False  # truth (label 0)
    moved: list = field(default_factory=list)  # other parcels that moved more than MOVED
    target_moved_mm: list = field(default_factory=list)  # the target's displacement (x: away from the scanner)
    target_turned_deg: float = 0.0  # and how far it turned
    p_failure: float | None = None  # the verify job's
    verdict: str = ""  # its outcome: success, failure, unknown
    verify_ms: float = 0.0
    scan_ms: float = 0.0
    execution_s: float = 0.0
    wall_s: float = 0.0

    def to_dict(self) -> dict:
        d = asdict(self)
        for k in ("verify_ms", "scan_ms"):
            d[k] = round(d[k], 1)
        for k in ("execution_s", "wall_s"):
            d[k] = round(d[k], 3)
        return d


def _in_view(cell: ContainerCell, data, k: int) -> bool:
    """Truth: parcel ``k``'s centre lies in front of the scanner (inside the container, ahead of it)."""
    return bool(data.xpos[cell.parcel_bodies[k]][0] > cell.scanner[0] + 0.2)


def choose_target(cell: ContainerCell, data, rng: np.random.Generator, gone: set,
                  skip: set = frozenset()) -> int | None:
    """The verify simulator's robot's choice, on the physics' state: a parcel in view with nothing on
    top or in front (:func:`graspkit.sim.container.reachable`), seen by the scanner, high ones first;
    ``gone``: parcels taken out of the world; ``skip``: parcels still there (they block others) that
    are not to be chosen."""
    from graspkit.sim.container import Box, SimConfig, reachable, visible_counts

    cfg = SimConfig()
    boxes, index = [], []
    for k, b in enumerate(cell.boxes):
        if k in gone:
            continue
        body = cell.parcel_bodies[k]
        R = data.xmat[body].reshape(3, 3)
        if abs(R[2, 2]) < 0.95:  # fell over: not a stack's parcel any more
            continue
        boxes.append(Box(data.xpos[body].copy(), b.size.copy(), float(np.arctan2(R[1, 0], R[0, 0])), row=b.row))
        index.append(k)
    if not boxes:
        return None
    seen = visible_counts(boxes, cell.scanner, cfg.scanner)
    can = [i for i in reachable(boxes) if seen[i] >= cfg.min_visible_rays and index[i] not in skip]
    if not can:
        return None
    tops = np.array([boxes[i].top for i in can])
    p = np.exp((tops - tops.max()) / 0.4)
    return index[can[int(rng.choice(len(can), p=p / p.sum()))]]


def pick_once(cell: ContainerCell, data, ex, cup, k: int, rng: np.random.Generator, run: int, n: int) -> ContainerPick:
    """Take parcel ``k`` (see the module); the unloader ends parked."""
    from graspkit.cell.motion import time_parameterise

    sim0 = data.time
    b = cell.boxes[k]
    body = cell.parcel_bodies[k]
    pick = ContainerPick(run=run, pick=n, target=k, size=np.round(b.size, 3).tolist(),
                         mass=round(float(cell.model.body_mass[body]), 2))
    p = data.xpos[body]
    front = float(p[0] - b.size[0] / 2)
    bottom = float(p[2] - b.size[2] / 2)
    err = rng.normal(0.0, AIM_SIGMA, 2)
    # the plate must stay between the container's walls: beside a wall the pad lands off the parcel's middle
    y_lim = cell.width / 2 - PLATE[1] - 0.02
    y_aim = float(np.clip(p[1] + err[0], -y_lim, y_lim))
    z_pad = bottom - PLATE_BELOW + PAD_ABOVE_PLATE + float(err[1])
    # the plate's edge stops short of the target's face and of the face of what it stands on
    below = [j for j, o in enumerate(cell.boxes) if j != k and abs(_top(cell, data, j) - bottom) < 0.03
             and _overlap_y(cell, data, j, k) > 0.02]
    edge = min([front] + [float(data.xpos[cell.parcel_bodies[j]][0] - cell.boxes[j].size[0] / 2) for j in below]) - 0.01
    pick.aim = [round(front, 3), round(y_aim, 3), round(z_pad, 3)]
    before = data.xpos[cell.parcel_bodies].copy()
    R0 = data.xmat[body].reshape(3, 3).copy()
    at = np.array([edge, y_aim, z_pad, REACH_IN])
    up = np.array([ex.target[0], y_aim, at[2], REACH_IN])
    ex.follow(time_parameterise([ex.target, up, at], max_velocity=SPEED, max_acceleration=ACCEL))
    # the pad reaches out onto the face: a move guarded by the cup's spring and by the contact forces
    ex.monitor.object_hit_force = 0.0
    reach = at.copy()
    reach[3] = front - edge + SEARCH
    out = at.copy()
    out[3] = front - edge - 0.05
    ex.follow(time_parameterise([at, out], max_velocity=SPEED, max_acceleration=ACCEL), settle=0.0)
    touched = ex.follow(time_parameterise([out, reach], max_velocity=0.15, max_acceleration=ACCEL),
                        until=lambda d: cup.compression(d) >= PRESS or ex.monitor.object_hit_force > HIT_FORCE)
    pick.pressed_mm = round(cup.compression(data) * 1e3, 1)
    pick.hit_n = round(float(ex.monitor.object_hit_force), 1)
    if touched and cup.compression(data) >= PRESS:
        cup.vacuum = True
        ex.hold(VACUUM_S)
        pick.seal = round(float(cup.last.fraction), 3)
        ex.frame("pressed")
        # the pad draws the parcel back onto the plate
        back = ex.target.copy()
        back[3] = -(b.size[0] + 0.08)
        ex.follow(time_parameterise([ex.target, back], max_velocity=PULL_SPEED, max_acceleration=0.8))
        ex.frame("pulled")
    # out of the scanner's view, carrying what is on the plate
    via = ex.target.copy()
    via[0] = cell.scanner[0] + 0.3
    park = cell.park.copy()
    park[3] = ex.target[3]
    ex.follow(time_parameterise([ex.target, via, park], max_velocity=CARRY_SPEED, max_acceleration=0.8))
    cup.vacuum = False
    ex.hold(0.5)
    ex.follow(time_parameterise([ex.target, cell.park], max_velocity=SPEED, max_acceleration=ACCEL))
    ex.frame("parked")
    pick.execution_s = data.time - sim0
    # truth
    after = data.xpos[cell.parcel_bodies]
    shift = np.linalg.norm(after - before, axis=1)
    pick.target_moved_mm = np.round((after[k] - before[k]) * 1e3, 1).tolist()
    R1 = data.xmat[body].reshape(3, 3)
    pick.target_turned_deg = round(float(np.degrees(np.arccos(np.clip((np.trace(R0.T @ R1) - 1) / 2, -1, 1)))), 1)
    others = [j for j in range(len(cell.boxes)) if j != k and shift[j] > MOVED and before[j][0] > cell.scanner[0]]
    pick.moved = others
    pick.outcome = outcome_of(not _in_view(cell, data, k), bool(others), after[k] - before[k], pick.target_turned_deg)
    pick.success = pick.outcome == "success"
    return pick


def outcome_of(gone: bool, others_moved: bool, delta: np.ndarray, turned_deg: float) -> str:
    """The truth of one pick (see the module): ``gone``, the target left the scanner's view;
    ``others_moved``, another parcel moved more than :data:`MOVED`; ``delta`` (3,) m, the target's
    displacement (+x from the scanner into the container, +z up); ``turned_deg``, how far it turned.
    ``dropped``: it fell (more than 10 cm down or up), toppled (turned more than 45 degrees) or lies
    more than half a metre nearer the scanner (off its stack: a parcel that fell off the plate)."""
    if gone:
        return "neighbour" if others_moved else "success"
    if np.linalg.norm(delta) <= 0.01 and not others_moved:
        return "untouched"
    if abs(delta[2]) > 0.1 or turned_deg > 45.0 or delta[0] < -0.5:
        return "dropped"
    return "pushed" if delta[0] > 0.01 else "shifted"


def _top(cell: ContainerCell, data, j: int) -> float:
    return float(data.xpos[cell.parcel_bodies[j]][2] + cell.boxes[j].size[2] / 2)


def _overlap_y(cell: ContainerCell, data, i: int, j: int) -> float:
    a, b = data.xpos[cell.parcel_bodies[i]][1], data.xpos[cell.parcel_bodies[j]][1]
    ha, hb = cell.boxes[i].size[1] / 2, cell.boxes[j].size[1] / 2
    return float(min(a + ha, b + hb) - max(a - ha, b - hb))


def take_away(cell: ContainerCell, data, k: int, slot: int) -> None:
    """The unloader's conveyor takes parcel ``k`` (out of view, on the plate or fallen behind the
    scanner) out of the world."""
    import mujoco

    q = cell.parcel_qpos[k]
    data.qpos[q:q + 3] = [UNLOADED[0] + 1.0 * (slot % 10), UNLOADED[1] + 1.0 * (slot // 10), 0.5]
    data.qpos[q + 3:q + 7] = [1, 0, 0, 0]
    dof = cell.model.jnt_dofadr[cell.model.body_jntadr[cell.parcel_bodies[k]]]
    data.qvel[dof:dof + 6] = 0.0
    mujoco.mj_forward(cell.model, data)


@dataclass
class ContainerRun:
    run: int
    picks: list[ContainerPick]
    parcels: int
    sim_s: float
    wall_s: float
    scans: list = field(default_factory=list)  # every state's scan, in order (seq_num run * 1000 + n)

    def pick_labels(self) -> list:
        """The picks as the verify job's labels (:class:`graspkit.io.container_scans.PickLabel`): 0
        success, 1 failure, ``None`` for an untouched pick (not evaluated, as paper 000 leaves them);
        the mode is the physics' outcome."""
        from graspkit.io.container_scans import PickLabel

        base = self.run * 1000
        return [PickLabel(base + p.pick, base + p.pick + 1,
                          None if p.outcome == "untouched" else int(not p.success), p.outcome) for p in self.picks]


def run_container(seed: int, run: int, verifier, picks: int = 8, on_frame: Callable | None = None) -> ContainerRun:
    """One sequence: up to ``picks`` picks from one wall, each judged by ``verifier`` (the verify
    job's predictor) from the scans before and after it."""
    from graspkit.cell.execute import Executor
    from graspkit.cell.suction import SuctionCup

    wall0 = time.perf_counter()
    cell, rng = build_container_cell(seed, run)
    data = new_data(cell)
    cup = SuctionCup(cell.model, "pt_", cell.parcel_bodies, diameter=PAD)
    ex = Executor(cell, data)
    ex.before_step.append(cup.update)
    ex.target = cell.park.copy()
    scan_rng = np.random.default_rng([seed, run, 1001])
    out: list[ContainerPick] = []
    gone: set[int] = set()
    rig = None
    if on_frame is not None:
        from graspkit.cell.camera import CameraRig

        rig = CameraRig(cell.model, "overview", size=320)
        ex.on_frame = lambda d, label: on_frame(len(out), label, rig.view(d, "overview"), None)
    try:
        t0 = time.perf_counter()
        before = scan(cell, data, scan_rng, run * 1000)
        scans = [before]
        scan_ms = (time.perf_counter() - t0) * 1e3
        unreached: set[int] = set()  # parcels the pad did not reach: the unloader does not try them again
        for n in range(picks):
            k = choose_target(cell, data, rng, gone, skip=unreached)
            if k is None:
                break
            w0 = time.perf_counter()
            pick = pick_once(cell, data, ex, cup, k, rng, run, n)
            t0 = time.perf_counter()
            after = scan(cell, data, scan_rng, run * 1000 + n + 1)
            scans.append(after)
            pick.scan_ms = scan_ms + (time.perf_counter() - t0) * 1e3
            t0 = time.perf_counter()
            res = verifier.predict((before, after))
            pick.verify_ms = (time.perf_counter() - t0) * 1e3
            pick.p_failure, pick.verdict = res.p_failure, res.outcome
            pick.wall_s = time.perf_counter() - w0
            if rig is not None:
                on_frame(n, "scans", scan_picture(before, after), pick)
            out.append(pick)
            if pick.seal is None:
                unreached.add(k)
            for j in range(len(cell.boxes)):  # what left the view is carried off (the target, or parcels it pulled)
                if j not in gone and not _in_view(cell, data, j):
                    take_away(cell, data, j, len(gone))
                    gone.add(j)
            before = after
            scan_ms = 0.0
        return ContainerRun(run=run, picks=out, parcels=len(cell.boxes), sim_s=float(data.time),
                            wall_s=time.perf_counter() - wall0, scans=scans)
    finally:
        if rig is not None:
            rig.close()


def summarise(runs: list[ContainerRun]) -> dict:
    """The verify job's verdicts against the physics (a failure is the positive class, paper 000).
    Picks where nothing moved (``untouched``: the pad reached no parcel) are not evaluated, as paper
    000 leaves unlabelled the pairs where only the robot moved; they are counted apart, with how
    many of them the verify job called failures."""
    from graspkit.cell.pickcheck import failure_confusion, median_max

    picks = [p for r in runs for p in r.picks]
    evaluable = [p for p in picks if p.outcome != "untouched"]
    judged = [p for p in evaluable if p.verdict in ("success", "failure")]
    c = failure_confusion([p.verdict == "success" for p in judged], [p.success for p in judged])
    still = [p for p in picks if p.outcome == "untouched"]
    sim = sum(r.sim_s for r in runs)
    ok = sum(p.success for p in picks)

    return {
        "scenario": "container",
        "trials": len(runs),
        "picks": len(picks),
        "successes": int(ok),
        "success_rate": round(ok / len(picks), 4) if picks else 0.0,
        "outcomes": {o: sum(p.outcome == o for p in picks) for o in OUTCOMES},
        "failures": {o: sum(p.outcome == o for p in picks) for o in OUTCOMES if o != "success"},
        "verification": {**c, "unknown": len(evaluable) - len(judged), "not_evaluated": len(still),
                         "not_evaluated_called_failure": sum(p.verdict == "failure" for p in still)},
        "per_object": {o: {"picks": sum(p.outcome == o for p in picks),
                           "judged_failure": sum(p.outcome == o and p.verdict == "failure" for p in picks)}
                       for o in OUTCOMES},
        "picks_per_hour_sim": round(ok / sim * 3600, 1) if sim > 0 else 0.0,
        "sim_time_s": round(sim, 2),
        "verify_ms": median_max(p.verify_ms for p in picks),
        "scan_ms": median_max(p.scan_ms for p in picks),
    }
