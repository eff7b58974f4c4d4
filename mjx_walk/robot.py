"""The paper's 27-DoF humanoid (Table 1), built with ``mujoco.MjSpec`` from parameters.

Frames follow the paper's planning coordinate system (PCS): the robot faces world +Y (the
walking direction), +X points to its right, +Z up. Joint axes follow the paper's Euler
sequence z -> (-y) -> x (eq. 10): every 3-DoF joint (waist, hips, shoulders) is yaw about +z,
then roll about -y, then pitch about +x. Knees flex positively about -x; ankles pitch about +x
then roll about -y.

The foot contact spheres (two at the heel line, two at the toe line of each foot) collide with
the floor: floor contype=1/conaffinity=0, spheres contype=0/conaffinity=1, everything else 0/0.
With ``PhysicsParams.self_collision`` the legs also collide with each other through explicit,
frictionless contact pairs (calf-calf, foot-foot, each foot with the other calf; each foot has a
collision capsule along its inner edge), so a swing foot cannot pass through the stance leg.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np

SIDES = ("left", "right")  # left is -X side? no: robot faces +Y, so its left is -X.
SIDE_SIGN = {"left": -1.0, "right": 1.0}  # X coordinate sign of each side

# Joint order of the 21 actuated joints (also the actuator order).
WAIST_JOINTS = ("waist_yaw", "waist_roll", "waist_pitch")
LEG_JOINTS = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
ARM_JOINTS = ("shoulder_yaw", "shoulder_roll", "shoulder_pitch")

# MuJoCo contact sensor data fields (bit of each in the sensor's dataspec, mjtConDataField) and
# the ones each foot-sphere sensor records, in this order: found (1), force (3, contact frame:
# normal, tangent, the third axis), pos (3), normal (3), tangent (3).
CONTACT_DATA_BITS = {"found": 0, "force": 1, "torque": 2, "dist": 3, "pos": 4, "normal": 5, "tangent": 6}
CONTACT_DATA_SIZE = {"found": 1, "force": 3, "torque": 3, "dist": 1, "pos": 3, "normal": 3, "tangent": 3}
CONTACT_SENSOR_DATA = ("found", "force", "pos", "normal", "tangent")
CONTACT_SENSOR_PREFIX = "contact_"  # sensor name = prefix + foot-sphere geom name


def contact_record_slices() -> dict[str, slice]:
    """Where each field of ``CONTACT_SENSOR_DATA`` sits in one foot-sphere sensor's record."""
    out, at = {}, 0
    for name in CONTACT_SENSOR_DATA:
        out[name] = slice(at, at + CONTACT_DATA_SIZE[name])
        at += CONTACT_DATA_SIZE[name]
    return out

# Foot contact spheres: two on each heel and toe line, inner and outer (geom names).
FOOT_SPHERE_LINES, FOOT_SPHERE_SIDES = ("heel", "toe"), ("in", "out")
FOOT_SPHERES = tuple(f"{s}_{line}_{k}" for s in SIDES for line in FOOT_SPHERE_LINES for k in FOOT_SPHERE_SIDES)

# Leg-leg contact pairs (geom names) when PhysicsParams.self_collision is on.
SELF_COLLISION_PAIRS = (("left_calf", "right_calf"), ("left_foot_col", "right_foot_col"),
                        ("left_foot_col", "right_calf"), ("right_foot_col", "left_calf"))

AXIS_YAW = (0.0, 0.0, 1.0)
AXIS_ROLL = (0.0, -1.0, 0.0)
AXIS_PITCH = (1.0, 0.0, 0.0)
AXIS_KNEE = (-1.0, 0.0, 0.0)


def joint_names() -> tuple[str, ...]:
    """Names of the 21 actuated joints, in actuator order."""
    names = list(WAIST_JOINTS)
    for side in SIDES:
        names += [f"{side}_{j}" for j in LEG_JOINTS]
    for side in SIDES:
        names += [f"{side}_{j}" for j in ARM_JOINTS]
    return tuple(names)


@dataclass(frozen=True)
class RobotParams:
    """Robot geometry and mass (Table 1 defaults, SI units) plus drive and contact settings."""

    total_height: float = 1.40  # l_total, m
    torso_length: float = 0.40  # l_t, m (waist joint to shoulder top)
    shoulder_width: float = 0.30  # l_s, m (between shoulder joints)
    hip_width: float = 0.15  # l_h, m (between hip joints)
    waist_height: float = 0.10  # l_w, m (hip joints to waist joint)
    arm_length: float = 0.60  # l_a, m
    thigh_length: float = 0.35  # l_th, m
    calf_length: float = 0.35  # l_c, m
    foot_length: float = 0.135  # l_f, m
    foot_width: float = 0.08  # l_wf, m
    torso_mass: float = 15.0  # m_tor, kg (head included)
    pelvis_mass: float = 5.0  # m_pel, kg
    thigh_mass: float = 1.25  # m_th, kg
    calf_mass: float = 1.25  # m_c, kg
    foot_mass: float = 1.0  # m_f, kg
    arm_mass: float = 1.5  # m_a, kg
    ankle_height: float = 0.05  # sole to ankle axis, m
    heel_to_ankle: float = 0.035  # heel line behind the ankle axis, m
    contact_radius: float = 0.01  # radius of the heel/toe contact spheres, m
    friction: float = 1.0  # foot-floor sliding friction coefficient
    # Spin (torsional) friction of each heel/toe contact, m (MuJoCo condim 4): a contact patch of
    # radius r resists spin with about (2/3) mu r. 0: point contacts (condim 3), no spin friction.
    torsional_friction: float = 0.03
    # Drives (N m), rotor armature (kg m^2) and viscous joint damping (N m s/rad).
    torque_hip: float = 150.0
    torque_knee: float = 150.0
    torque_ankle_pitch: float = 80.0
    torque_ankle_roll: float = 40.0
    torque_waist: float = 100.0
    torque_shoulder: float = 20.0
    armature_leg: float = 0.02
    armature_upper: float = 0.01
    joint_damping: float = 0.3

    def validate(self) -> None:
        """Refuse physically impossible geometry and masses."""
        for f in dataclasses.fields(self):
            if getattr(self, f.name) < 0:
                raise ValueError(f"{f.name} must be >= 0, got {getattr(self, f.name)}")
        for name in ("torso_mass", "pelvis_mass", "thigh_mass", "calf_mass", "foot_mass",
                     "arm_mass", "thigh_length", "calf_length", "foot_length", "foot_width"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0")
        if self.head_height <= 0:
            raise ValueError(
                "total_height is too small for the legs, pelvis and torso: head height "
                f"{self.head_height:.3f} m <= 0")
        if self.heel_to_ankle >= self.foot_length:
            raise ValueError("heel_to_ankle must be shorter than foot_length")
        if 2 * self.contact_radius >= min(self.foot_width, self.foot_length, 2 * self.ankle_height):
            raise ValueError("contact_radius too large for the foot")

    @property
    def hip_height(self) -> float:
        """Hip-joint height above the floor in the straight-leg stance, m."""
        return self.ankle_height + self.calf_length + self.thigh_length

    @property
    def head_height(self) -> float:
        """Head height above the shoulders so that the robot is ``total_height`` tall, m."""
        return self.total_height - (self.hip_height + self.waist_height + self.torso_length)

    @property
    def total_mass(self) -> float:
        """Sum of Table 1's segment masses, kg."""
        return (self.torso_mass + self.pelvis_mass
                + 2 * (self.thigh_mass + self.calf_mass + self.foot_mass + self.arm_mass))


@dataclass(frozen=True)
class PhysicsParams:
    """MuJoCo solver settings used when compiling the model (the one definition: ``[sim]``,
    ``config.SimConfig``, extends it with the engine's own settings)."""

    timestep: float = 0.001  # physics step, s
    solver: Literal["newton", "cg"] = "newton"
    iterations: int = 2
    ls_iterations: int = 4
    integrator: Literal["implicitfast", "euler"] = "implicitfast"
    cone: Literal["pyramidal", "elliptic"] = "pyramidal"
    contact_solref: tuple[float, ...] = (0.01, 1.0)  # time constant (s), damping ratio
    # Planar base: the pelvis hangs on slide Y, slide Z, hinge X (pitch) instead of a free joint,
    # so the sagittal-plane hold is a true joint constraint (no per-step state projection).
    planar: bool = False
    # Which hinges carry joint-limit constraints: "all" (21), "legs" (knees and ankles: 6), or
    # "none". Each limited joint is one constraint row in MJX whether or not it is at its limit.
    joint_limits: Literal["all", "legs", "none"] = "all"
    # Euler only: integrate joint damping implicitly (MuJoCo's default). False sets
    # mjDSBL_EULERDAMP, which skips a second mass-matrix factorisation per step.
    eulerdamp: bool = True
    # Leg-leg contact pairs (calves and feet of opposite legs, frictionless, condim 1).
    self_collision: bool = True
    # Their contact margin, m: the soft constraint acts once the geoms are closer than this and
    # settles at this distance, so a soft contact's give stays outside the geometry (0: MuJoCo's
    # default, the give is an overlap). Time constant and damping ratio of those pairs.
    self_collision_margin: float = 0.0
    self_collision_solref: tuple[float, ...] = (0.02, 1.0)


# Fraction of torso mass that sits in the head sphere (the rest is the torso box).
_HEAD_MASS_FRACTION = 2.0 / 15.0


def build_spec(p: RobotParams = RobotParams(), phys: PhysicsParams = PhysicsParams(),
               contact_sensors: bool = False) -> mujoco.MjSpec:
    """Build the humanoid as an ``MjSpec`` (not yet compiled).

    ``contact_sensors``: one MuJoCo contact sensor per foot sphere against the floor
    (``CONTACT_SENSOR_DATA``), the foot-force path of MJX's Warp backend (``sensors.py``).
    """
    p.validate()
    spec = mujoco.MjSpec()
    spec.modelname = "mjx_walk_humanoid"
    spec.compiler.degree = False
    opt = spec.option
    opt.timestep = phys.timestep
    opt.iterations = phys.iterations
    opt.ls_iterations = phys.ls_iterations
    opt.solver = {"newton": mujoco.mjtSolver.mjSOL_NEWTON, "cg": mujoco.mjtSolver.mjSOL_CG}[phys.solver]
    opt.integrator = {
        "euler": mujoco.mjtIntegrator.mjINT_EULER,
        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    }[phys.integrator]
    opt.cone = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL,
                "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}[phys.cone]
    if not phys.eulerdamp:
        opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_EULERDAMP)

    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 720

    tex = spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
                           builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, width=256, height=256,
                           rgb1=[0.25, 0.3, 0.35], rgb2=[0.35, 0.4, 0.45])
    mat = spec.add_material(name="grid", texrepeat=[4, 4], reflectance=0.1)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name

    wb = spec.worldbody
    wb.add_light(name="sun", pos=[0, 0, 4], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    wb.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
                material="grid", contype=1, conaffinity=0, condim=3,
                friction=[p.friction, 0.005, 0.0001], solref=list(phys.contact_solref))

    def geom(body, name, gtype, mass, rgba, **kw):
        return body.add_geom(name=name, type=gtype, mass=mass, rgba=rgba, contype=0,
                             conaffinity=0, **kw)

    if phys.joint_limits not in ("all", "legs", "none"):
        raise ValueError(f"joint_limits must be 'all', 'legs' or 'none', got {phys.joint_limits!r}")

    def hinge(body, name, axis, rng, armature):
        on = (phys.joint_limits == "all"
              or (phys.joint_limits == "legs" and ("knee" in name or "ankle" in name)))
        return body.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(axis),
                              range=list(rng), armature=armature, damping=p.joint_damping,
                              limited=mujoco.mjtLimited.mjLIMITED_TRUE if on
                              else mujoco.mjtLimited.mjLIMITED_FALSE)

    skin = [0.75, 0.75, 0.8, 1]
    dark = [0.3, 0.35, 0.45, 1]
    BOX, CAP, SPH = mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_SPHERE

    # Pelvis: free base; frame origin midway between the hip joints.
    pelvis = wb.add_body(name="pelvis", pos=[0, 0, p.hip_height])
    if phys.planar:
        for name, jt, axis in (("root_y", mujoco.mjtJoint.mjJNT_SLIDE, (0, 1, 0)),
                               ("root_z", mujoco.mjtJoint.mjJNT_SLIDE, (0, 0, 1)),
                               ("root_pitch", mujoco.mjtJoint.mjJNT_HINGE, (1, 0, 0))):
            pelvis.add_joint(name=name, type=jt, axis=list(axis),
                             limited=mujoco.mjtLimited.mjLIMITED_FALSE)
    else:
        pelvis.add_freejoint(name="root")
    geom(pelvis, "pelvis", BOX, p.pelvis_mass, dark,
         size=[p.hip_width / 2 + 0.03, 0.06, p.waist_height / 2], pos=[0, 0, p.waist_height / 2])

    # Torso (with head) on the 3-DoF waist.
    torso = pelvis.add_body(name="torso", pos=[0, 0, p.waist_height])
    hinge(torso, "waist_yaw", AXIS_YAW, (-0.8, 0.8), p.armature_upper)
    hinge(torso, "waist_roll", AXIS_ROLL, (-0.6, 0.6), p.armature_upper)
    hinge(torso, "waist_pitch", AXIS_PITCH, (-0.8, 0.8), p.armature_upper)
    m_head = p.torso_mass * _HEAD_MASS_FRACTION
    geom(torso, "torso", BOX, p.torso_mass - m_head, skin,
         size=[p.shoulder_width / 2 - 0.03, 0.08, p.torso_length / 2], pos=[0, 0, p.torso_length / 2])
    r_head = p.head_height / 2
    geom(torso, "head", SPH, m_head, skin, size=[r_head, 0, 0], pos=[0, 0, p.torso_length + r_head])
    torso.add_site(name="imu", pos=[0, 0, p.torso_length / 2], size=[0.01, 0, 0])

    for side in SIDES:
        sx = SIDE_SIGN[side]
        arm = torso.add_body(name=f"{side}_arm", pos=[sx * p.shoulder_width / 2, 0, p.torso_length - 0.03])
        hinge(arm, f"{side}_shoulder_yaw", AXIS_YAW, (-1.0, 1.0), p.armature_upper)
        hinge(arm, f"{side}_shoulder_roll", AXIS_ROLL, (-1.5, 1.5), p.armature_upper)
        hinge(arm, f"{side}_shoulder_pitch", AXIS_PITCH, (-2.0, 2.0), p.armature_upper)
        r_arm = 0.03
        geom(arm, f"{side}_arm", CAP, p.arm_mass, skin, size=[r_arm, 0, 0],
             fromto=[0, 0, -r_arm, 0, 0, -(p.arm_length - r_arm)])

    for side in SIDES:
        sx = SIDE_SIGN[side]
        thigh = pelvis.add_body(name=f"{side}_thigh", pos=[sx * p.hip_width / 2, 0, 0])
        hinge(thigh, f"{side}_hip_yaw", AXIS_YAW, (-0.6, 0.6), p.armature_leg)
        hinge(thigh, f"{side}_hip_roll", AXIS_ROLL, (-0.6, 0.6), p.armature_leg)
        hinge(thigh, f"{side}_hip_pitch", AXIS_PITCH, (-1.8, 1.2), p.armature_leg)
        geom(thigh, f"{side}_thigh", CAP, p.thigh_mass, dark, size=[0.04, 0, 0],
             fromto=[0, 0, -0.02, 0, 0, -p.thigh_length + 0.02])
        calf = thigh.add_body(name=f"{side}_calf", pos=[0, 0, -p.thigh_length])
        hinge(calf, f"{side}_knee", AXIS_KNEE, (0.0, 2.4), p.armature_leg)
        geom(calf, f"{side}_calf", CAP, p.calf_mass, skin, size=[0.035, 0, 0],
             fromto=[0, 0, -0.02, 0, 0, -p.calf_length + 0.02])
        foot = calf.add_body(name=f"{side}_foot", pos=[0, 0, -p.calf_length])
        hinge(foot, f"{side}_ankle_pitch", AXIS_PITCH, (-1.0, 1.0), p.armature_leg)
        hinge(foot, f"{side}_ankle_roll", AXIS_ROLL, (-0.5, 0.5), p.armature_leg)
        h = p.ankle_height
        y_heel, y_toe = -p.heel_to_ankle, p.foot_length - p.heel_to_ankle
        # The foot's mass and inertia: a box of the Table-1 footprint. With self-collision it is
        # drawn as what collides (below), so it is hidden then.
        geom(foot, f"{side}_foot", BOX, p.foot_mass, [*dark[:3], 0.0] if phys.self_collision else dark,
             size=[p.foot_width / 2, p.foot_length / 2, 0.4 * h],
             pos=[0, (y_heel + y_toe) / 2, -0.6 * h], group=3 if phys.self_collision else 0)
        r = p.contact_radius
        for line, y in zip(FOOT_SPHERE_LINES, (y_heel + r, y_toe - r)):
            for k, x in zip(FOOT_SPHERE_SIDES, (-sx, sx)):
                foot.add_geom(name=f"{side}_{line}_{k}", type=SPH, size=[r, 0, 0], mass=0.0,
                              pos=[x * (p.foot_width / 2 - r), y, -h + r], rgba=[0.9, 0.4, 0.2, 1],
                              contype=0, conaffinity=1, condim=4 if p.torsional_friction > 0 else 3,
                              friction=[p.friction, p.torsional_friction or 0.005, 0.0001],
                              solref=list(phys.contact_solref))
            foot.add_site(name=f"{side}_{line}", pos=[0, y, -h], size=[0.005, 0, 0])
        foot.add_site(name=f"{side}_sole", pos=[0, (y_heel + y_toe) / 2, -h], size=[0.005, 0, 0])
        if phys.self_collision:
            # Leg-leg contact: a capsule along the foot's inner edge (massless). The foot is drawn
            # as that capsule plus a box from the capsule's axis to the outer edge, so what one
            # sees of the inner side is what collides: two feet drawn apart are apart.
            rc = 0.4 * h
            xin = -sx * (p.foot_width / 2 - rc)
            foot.add_geom(name=f"{side}_foot_col", type=CAP, size=[rc, 0, 0], mass=0.0,
                          fromto=[xin, y_heel + rc, -0.6 * h, xin, y_toe - rc, -0.6 * h],
                          contype=0, conaffinity=0, rgba=dark)
            xout = sx * p.foot_width / 2
            geom(foot, f"{side}_foot_vis", BOX, 0.0, dark,
                 size=[abs(xout - xin) / 2, p.foot_length / 2, 0.4 * h],
                 pos=[(xout + xin) / 2, (y_heel + y_toe) / 2, -0.6 * h])
    if phys.self_collision:
        for g1, g2 in SELF_COLLISION_PAIRS:
            spec.add_pair(name=f"{g1}--{g2}", geomname1=g1, geomname2=g2, condim=1,
                          margin=phys.self_collision_margin, solref=list(phys.self_collision_solref))

    limits = {
        "waist": p.torque_waist, "hip": p.torque_hip, "knee": p.torque_knee,
        "ankle_pitch": p.torque_ankle_pitch, "ankle_roll": p.torque_ankle_roll,
        "shoulder": p.torque_shoulder,
    }
    for name in joint_names():
        key = next(k for k in limits if k in name)
        spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          ctrlrange=[-limits[key], limits[key]],
                          ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE, gear=[1, 0, 0, 0, 0, 0])

    # Side camera on the robot's right (+X), looking at -X, image-right = walking direction.
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]], float).ravel())
    wb.add_camera(name="side", pos=[3.5, 0.0, 0.8], quat=quat.tolist(),
                  mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM)
    spec.add_key(name="stand", qpos=standing_qpos(p, phys.planar).tolist())
    if contact_sensors:
        for g in FOOT_SPHERES:
            sen = spec.add_sensor(name=CONTACT_SENSOR_PREFIX + g, type=mujoco.mjtSensor.mjSENS_CONTACT,
                                  objtype=mujoco.mjtObj.mjOBJ_GEOM, objname=g,
                                  reftype=mujoco.mjtObj.mjOBJ_GEOM, refname="floor")
            sen.intprm[0] = sum(1 << CONTACT_DATA_BITS[n] for n in CONTACT_SENSOR_DATA)
            sen.intprm[1] = 0  # reduce: none
            sen.intprm[2] = 1  # one contact (a sphere on a plane has at most one)
    return spec


def root_layout(planar: bool) -> dict:
    """qpos/qvel addresses of the base: nq/nv of the root, forward (Y) and height (Z) slots.

    Free root: qpos = [x y z qw qx qy qz], qvel = [vx vy vz wx wy wz]; height in qpos is absolute.
    Planar root: qpos = qvel = [y z pitch]; the Z slide is measured from the pelvis' build height.
    """
    if planar:
        return dict(nq=3, nv=3, qpos_y=0, qpos_z=1, qvel_y=0, z_absolute=False)
    return dict(nq=7, nv=6, qpos_y=1, qpos_z=2, qvel_y=1, z_absolute=True)


def standing_qpos(p: RobotParams = RobotParams(), planar: bool = False) -> np.ndarray:
    """Straight-leg standing posture: feet flat on the floor, everything upright."""
    lay = root_layout(planar)
    q = np.zeros(lay["nq"] + len(joint_names()))
    if not planar:
        q[2] = p.hip_height
        q[3] = 1.0
    return q


def build_model(p: RobotParams = RobotParams(), phys: PhysicsParams = PhysicsParams(),
                contact_sensors: bool = False) -> mujoco.MjModel:
    """Compile the humanoid to an ``MjModel`` (``contact_sensors``: see ``build_spec``)."""
    return build_spec(p, phys, contact_sensors).compile()


def to_xml(p: RobotParams = RobotParams(), phys: PhysicsParams = PhysicsParams()) -> str:
    """MJCF text of the generated model (open it in MuJoCo's viewer)."""
    spec = build_spec(p, phys)
    spec.compile()
    return spec.to_xml()
