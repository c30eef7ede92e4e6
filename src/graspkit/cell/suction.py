"""A vacuum suction tool that holds only while its cup seals (issue 16, paper 001's suction).

The tool (:func:`suction_tool_spec`) is a changer plate, a tube and a cup on a spring-loaded
slide (a level compensator, :data:`COMPLIANCE_STROKE` of travel, so that the cup can be pressed
onto a surface whose height the camera knows to a few millimetres without pushing the object into
the table). The cup's lip swivels on a ball joint about its ring's centre, up to
:data:`SWIVEL_DEG` (as a bellows or swivel cup lies down on a face that is not square to the
tool); it is a ring of :data:`LIP_SEGMENTS` small spheres: MuJoCo's contacts between those
spheres and an object are what the seal is judged from. In the bin cell's bellows cup each
segment also gives along the axis on its own spring, up to :data:`BELLOWS_TRAVEL`, so the ring
follows a curved face (a bottle) as a soft lip does; the conveyor's and the container's rings
are rigid.

**Seal** (:meth:`SuctionCup.seal`): a lip segment seals on an object when MuJoCo reports a contact
between them closer than :data:`CONTACT_TOL` (the lip geoms' margin; such contacts carry no
force until they touch, MuJoCo's ``gap``) whose normal lies within :data:`NORMAL_TOL_DEG` of the
lip's axis (a bellows lip: :func:`normal_tolerance_deg`, the turn of the face of the smallest
cylinder its segments follow). The seal fraction is the share of the ring's segments that seal on
one and the same object (a cup over two objects, or over an edge or a gap, seals on neither).

**Leak rule** (:func:`holding_force`): a fully sealed ring holds the full vacuum; a ring with
gaps leaks, and the vacuum generator holds a pressure that falls linearly with the leaking share
of the ring, to nothing at :data:`SEAL_MIN` (a modelling assumption, not a measured flow curve:
a real generator's vacuum against leak depends on its suction flow).

**Force limit**: vacuum :data:`VACUUM_PA` (60 kPa below ambient, a typical single-stage ejector)
times the area inside the lip, a :data:`CUP_DIAMETER` of 30 mm: 60 kPa x 7.07 cm² = 42.4 N, so a
fully sealed cup carries at most 4.3 kg against gravity.

**How the force is applied**: each physics step, before ``mj_step``, the holding force is put
on the sealed object through ``data.xfrc_applied`` (along the lip's axis, towards the cup, acting
at the lip's centre; the equal and opposite force on the lip's body), and taken away as soon as
the seal is lost. MuJoCo's ``adhesion`` actuator was not used: it spreads its force over
whichever contacts the body has, so a half-sealed ring would hold through its gap; here the seal
is judged first and the force follows from it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CUP_DIAMETER = 0.030  # m, diameter of the lip ring
CUP_AREA = np.pi * (CUP_DIAMETER / 2) ** 2  # m^2 inside the lip: 7.07e-4
VACUUM_PA = 60e3  # Pa below ambient
FORCE_LIMIT = VACUUM_PA * CUP_AREA  # N: 42.4
LIP_SEGMENTS = 12
LIP_RADIUS = 0.002  # m, radius of each lip sphere
CONTACT_TOL = 0.001  # m: a lip segment nearer than this to a surface counts as resting on it
NORMAL_TOL_DEG = 10.0  # the contact normal within this angle of the lip's axis
SEAL_MIN = 0.75  # seal fraction at and below which the leak leaves no vacuum
COMPLIANCE_STROKE = 0.015  # m the spring-loaded cup can be pushed in
COMPLIANCE_STIFFNESS = 300.0  # N/m
COMPLIANCE_PRELOAD = 3.0  # N with the cup fully out
SWIVEL_DEG = 15.0  # the lip turns to lie on a face up to this far from square to the tool
#: how far (m) each segment of the bin cell's bellows lip gives along the cup's axis, so that the
#: ring follows a curved face (a modelling assumption for a 30 mm bellows cup of soft silicone, like
#: the leak rule: it seals on a cylinder of radius >= (a^2 + d^2) / 2d = 30 mm, a = the ring's 15 mm
#: radius); 0 = a rigid ring (the conveyor's 8 mm cup, the container's pad)
BELLOWS_TRAVEL = 0.004
#: N/m per segment: the lip gives (0.2 N a segment at full travel) before the 3 N compensator moves
LIP_SEGMENT_STIFFNESS = 50.0
#: the bellows segments' travel stop, as a direct spring-damper (N/m, N s/m) on an armature (kg) that
#: keeps it stable at the 2 ms step: MuJoCo's default limit scales with the 1 g segment's mass, so the
#: 3.5 N each segment carries under a full vacuum drove it 4-12 mm past its 4 mm stop (seen on a
#: mustard bottle, nineteenth session; 20 mm in tests/cell/test_cell_suction.py); this one lets it
#: 1.2 mm past when a full vacuum comes on and 0.4-0.7 mm once settled
SEGMENT_STOP_STIFFNESS = 1.0e4
SEGMENT_ARMATURE = 0.05
SEGMENT_STOP_DAMPING = 2 * np.sqrt(SEGMENT_STOP_STIFFNESS * SEGMENT_ARMATURE)  # critical
SWIVEL_STIFFNESS = 0.05  # N m / rad back to square
PLATE = 0.008  # m, changer plate thickness (the tool side of the changer)
TUBE = 0.09  # m from the plate to the cup's housing
HOUSING = 0.015  # m, the cup's housing


def force_limit(diameter: float = CUP_DIAMETER) -> float:
    """The vacuum times the area inside a lip ring of ``diameter`` (m): the most a sealed cup holds (N)."""
    return VACUUM_PA * np.pi * (float(diameter) / 2) ** 2


def holding_force(seal_fraction: float, limit: float = FORCE_LIMIT) -> float:
    """The force (N) the cup holds with ``seal_fraction`` of its lip sealed (leak rule above), for a
    cup whose force limit is ``limit`` (N)."""
    s = float(seal_fraction)
    if s >= 1.0 - 1e-9:
        return limit
    return limit * float(np.clip((s - SEAL_MIN) / (1.0 - SEAL_MIN), 0.0, 1.0))


def smallest_radius(diameter: float = CUP_DIAMETER, travel: float = BELLOWS_TRAVEL) -> float:
    """The smallest radius (m) of a cylinder the lip ring of ``diameter`` follows with ``travel`` per
    segment: where the cylinder's sag across the ring, ``R - sqrt(R^2 - a^2)``, equals the travel
    (infinite for a rigid ring)."""
    a = float(diameter) / 2
    return float("inf") if travel <= 0 else (a * a + travel * travel) / (2 * travel)


def normal_tolerance_deg(diameter: float = CUP_DIAMETER, travel: float = BELLOWS_TRAVEL) -> float:
    """How far (degrees) a contact's normal may lie from the cup's axis and still seal: a rigid ring
    :data:`NORMAL_TOL_DEG`; a bellows lip as far as the surface of its :func:`smallest_radius` turns
    at the ring (30 degrees for the bin's cup), since its segments tilt with the face they follow."""
    r = smallest_radius(diameter, travel)
    if not np.isfinite(r):
        return NORMAL_TOL_DEG
    return max(NORMAL_TOL_DEG, float(np.degrees(np.arcsin(min(1.0, diameter / 2 / r)))))


def suction_tool_spec(mass: float = 0.4, diameter: float = CUP_DIAMETER, travel: float = 0.0):
    """The suction tool as an MjSpec whose first body ``tool`` has its frame on the changer face
    (z along the tool, away from the flange); sites ``mount`` (the face) and ``tcp`` (the lip's
    centre, the cup fully out). ``diameter``: of the lip ring (the conveyor's small cup: 8 mm);
    ``travel``: each lip segment on its own spring slide along the axis that far (a bellows lip,
    :data:`BELLOWS_TRAVEL` for the bin cell's cup; 0: a rigid ring)."""
    import mujoco

    from graspkit.cell.world import _apply_contact

    spec = mujoco.MjSpec()
    _apply_contact(spec)
    cyl = mujoco.mjtGeom.mjGEOM_CYLINDER
    tool = spec.worldbody.add_body(name="tool")
    tool.add_site(name="mount")
    tool.add_geom(name="plate", type=cyl, size=[0.032, PLATE / 2, 0], pos=[0, 0, PLATE / 2], mass=0.6 * mass,
                  rgba=[0.25, 0.25, 0.28, 1])
    tool.add_geom(name="tube", type=cyl, size=[0.01, TUBE / 2, 0], pos=[0, 0, PLATE + TUBE / 2], mass=0.2 * mass,
                  rgba=[0.7, 0.7, 0.72, 1])
    cup = tool.add_body(name="cup", pos=[0, 0, PLATE + TUBE])
    rest = COMPLIANCE_PRELOAD / COMPLIANCE_STIFFNESS  # the spring's rest lies beyond the fully-out stop
    cup.add_joint(name="compliance", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1],
                  range=[-COMPLIANCE_STROKE, 0.0], stiffness=COMPLIANCE_STIFFNESS, springref=rest, damping=20.0,
                  armature=0.01)
    r = diameter / 2
    cup.add_geom(name="housing", type=cyl, size=[0.012, HOUSING / 2, 0], pos=[0, 0, HOUSING / 2],
                 mass=0.15 * mass, rgba=[0.15, 0.15, 0.15, 1], contype=0, conaffinity=0)
    # the lip swivels about the centre of its ring (a swivel / bellows cup), up to SWIVEL_DEG
    z = HOUSING + LIP_RADIUS
    lip = cup.add_body(name="lip", pos=[0, 0, z])
    lip.add_joint(name="swivel", type=mujoco.mjtJoint.mjJNT_BALL, range=[0, SWIVEL_DEG], stiffness=SWIVEL_STIFFNESS,
                  damping=0.02, armature=1e-4)
    lip.add_geom(name="bellows", type=cyl, size=[r + 0.001, 0.003, 0], pos=[0, 0, -0.003], mass=0.05 * mass,
                 rgba=[0.1, 0.1, 0.1, 1], contype=0, conaffinity=0)
    for i in range(LIP_SEGMENTS):
        a = 2 * np.pi * i / LIP_SEGMENTS
        at = [r * np.cos(a), r * np.sin(a), 0]
        holder, pos = lip, at
        if travel > 0:  # a bellows segment: pushed in along the axis against its spring, out at rest
            holder, pos = lip.add_body(name=f"segment{i}", pos=at), [0, 0, 0]
            holder.add_joint(name=f"give{i}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1], range=[-travel, 0.0],
                             stiffness=LIP_SEGMENT_STIFFNESS, springref=0.002, damping=0.5,
                             armature=SEGMENT_ARMATURE,
                             solref_limit=[-SEGMENT_STOP_STIFFNESS, -SEGMENT_STOP_DAMPING])
        holder.add_geom(name=f"lip{i}", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[LIP_RADIUS, 0, 0],
                        pos=pos, mass=0.001, rgba=[0.1, 0.1, 0.1, 1],
                        margin=CONTACT_TOL, gap=CONTACT_TOL, friction=[0.9, 0.01, 0.0001], condim=4)
    lip.add_site(name="tcp", pos=[0, 0, LIP_RADIUS])
    return spec


@dataclass
class Seal:
    """The lip's state: which object (body id, -1 none) it seals on, the share of the ring sealed,
    the force held (N) and, per segment, whether it rests on that object."""

    body: int
    fraction: float
    force: float
    segments: np.ndarray

    @property
    def sealed(self) -> bool:
        return self.force > 0.0


class SuctionCup:
    """The suction tool of a compiled model (names under ``prefix``): judges the seal from the
    contacts and applies the holding force each step while the vacuum is on.

    ``objects``: body ids it may hold (the seal is judged only against these); ``diameter`` and
    ``travel``: of the tool's lip ring (as built by :func:`suction_tool_spec`), which set the force
    limit and how far from the axis a sealing contact's normal may turn."""

    def __init__(self, model, prefix: str, objects, diameter: float = CUP_DIAMETER, travel: float = 0.0) -> None:
        import mujoco

        def gid(name):
            return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, prefix + name)

        self.model = model
        self.lips = np.array([gid(f"lip{i}") for i in range(LIP_SEGMENTS)])
        if (self.lips < 0).any():
            raise ValueError(f"no suction tool under the prefix {prefix!r} in this model")
        self.lip_index = np.full(model.ngeom, -1)
        self.lip_index[self.lips] = np.arange(LIP_SEGMENTS)
        # the body that carries the reaction: the lip, which the vacuum pulls on
        self.cup_body = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, prefix + "lip"))
        self.tcp_site = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, prefix + "tcp"))
        jnt = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, prefix + "compliance")
        self._slide = int(model.jnt_qposadr[jnt])
        self.objects = set(int(b) for b in objects)
        self.force_limit = force_limit(diameter)
        self.vacuum = False
        self.last = Seal(-1, 0.0, 0.0, np.zeros(LIP_SEGMENTS, bool))
        self._pushed: int = -1  # body carrying the force put on last step
        self.cos_tol = float(np.cos(np.deg2rad(normal_tolerance_deg(diameter, travel))))

    def compression(self, data) -> float:
        """How far (m) the cup is pushed into its spring: the level compensator's sensor."""
        return float(-data.qpos[self._slide])

    def axis(self, data) -> np.ndarray:
        """The cup's axis (unit, pointing out of the cup, towards what it sucks on)."""
        return data.site_xmat[self.tcp_site].reshape(3, 3)[:, 2].copy()

    def seal(self, data) -> Seal:
        """The seal from the current contacts (see the module's rule)."""
        m = self.model
        axis = self.axis(data)
        per: dict[int, np.ndarray] = {}
        n = data.ncon
        if n:
            g1, g2 = data.contact.geom1[:n], data.contact.geom2[:n]
            for i in np.flatnonzero((self.lip_index[g1] >= 0) | (self.lip_index[g2] >= 0)):
                c = data.contact[int(i)]
                lip, other = (c.geom1, c.geom2) if self.lip_index[c.geom1] >= 0 else (c.geom2, c.geom1)
                body = int(m.geom_bodyid[other])
                if body not in self.objects or c.dist > CONTACT_TOL:
                    continue
                if abs(float(np.asarray(c.frame[:3]) @ axis)) < self.cos_tol:
                    continue  # touching, but across the lip (an edge, a steep side): no seal there
                per.setdefault(body, np.zeros(LIP_SEGMENTS, bool))[self.lip_index[lip]] = True
        if not per:
            return Seal(-1, 0.0, 0.0, np.zeros(LIP_SEGMENTS, bool))
        body, seg = max(per.items(), key=lambda kv: (int(kv[1].sum()), -kv[0]))
        frac = float(seg.mean())
        return Seal(body, frac, holding_force(frac, self.force_limit), seg)

    def update(self, data) -> Seal:
        """Judge the seal and put the holding force on (vacuum on and sealed) or off; call before
        each ``mj_step``."""
        if self._pushed >= 0:
            data.xfrc_applied[self._pushed] = 0.0
            data.xfrc_applied[self.cup_body] = 0.0
            self._pushed = -1
        s = self.seal(data) if self.vacuum else Seal(-1, 0.0, 0.0, np.zeros(LIP_SEGMENTS, bool))
        self.last = s
        if s.sealed:
            axis = self.axis(data)
            p = data.site_xpos[self.tcp_site]
            f = -axis * s.force  # on the object: into the cup
            data.xfrc_applied[s.body, :3] = f
            data.xfrc_applied[s.body, 3:] = np.cross(p - data.xipos[s.body], f)
            data.xfrc_applied[self.cup_body, :3] = -f
            data.xfrc_applied[self.cup_body, 3:] = np.cross(p - data.xipos[self.cup_body], -f)
            self._pushed = s.body
        return s

    def release(self, data) -> None:
        self.vacuum = False
        self.update(data)
