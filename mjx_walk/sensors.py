"""What the controller may read, as one pytree, and the static indices behind it.

Static indices (bodies, joints, contact slots) are resolved once from the ``MjModel`` into a
:class:`RobotIndex` of numpy arrays; :func:`read_sensors` then gathers the readings from an
``mjx.Data`` with pure JAX. The readings are those of a real robot's IMU, joint encoders and
heel/toe force sensors, plus a base-state estimate (torso and pelvis pose and velocity, foot
poses) that a real robot would get from kinematics and its IMU; here it is read exactly.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from mjx_walk.runtime import quiet_stdout

with quiet_stdout():  # "Failed to import warp" (MJX's JAX implementation is used)
    from mujoco import mjx
from mjx_walk.tree import pytree

from mjx_walk.robot import CONTACT_SENSOR_PREFIX, SIDES, contact_record_slices, joint_names


@dataclasses.dataclass(frozen=True)
class RobotIndex:
    """Static ids and addresses resolved once from the ``MjModel`` (numpy, never traced)."""

    joint_qadr: np.ndarray  # (21,) qpos address of each actuated joint
    joint_dadr: np.ndarray  # (21,) qvel address
    joint_id: np.ndarray  # (21,) joint id
    torso: int
    pelvis: int
    thigh: np.ndarray  # (2,) body ids, [left, right]
    foot: np.ndarray  # (2,)
    heel_site: np.ndarray  # (2,)
    toe_site: np.ndarray  # (2,)
    sole_site: np.ndarray  # (2,)
    floor_slots: np.ndarray  # (nfloor,) MJX contact slots of a foot sphere on the floor
    contact_side: np.ndarray  # (nfloor,) 0 left, 1 right
    contact_is_toe: np.ndarray  # (nfloor,) bool
    leg_slots: np.ndarray  # (nleg,) contact slots of the leg-leg pairs (empty without self-collision)
    contact_sensor_adr: np.ndarray  # (nfloor,) sensordata address of each foot sphere's contact sensor (Warp backend; empty on JAX)
    ncon: int  # floor slots
    foot_half_width: float  # half the sole width (lateral COP range), m
    contact_half_span: float  # half the lateral distance between a heel (toe) line's contact points, m
    friction: float  # foot-floor sliding friction coefficient
    nu: int  # actuators (= actuated joints)
    total_mass: float
    upper_mass: float  # torso + arms, kg
    pelvis_mass: float
    leg_length: float  # hip joint to sole, straight, m
    thigh_length: float  # hip to knee, m
    calf_length: float  # knee to ankle, m
    ankle_height: float  # ankle axis above the sole, m
    heel_to_ankle: float  # ankle axis ahead of the heel line, m
    toe_to_ankle: float  # toe line ahead of the ankle axis, m
    # Joint slots (positions in the 21-vector) by role.
    waist: np.ndarray  # (3,) yaw, roll, pitch
    hip: np.ndarray  # (2, 3) per side: yaw, roll, pitch
    knee: np.ndarray  # (2,)
    ankle_pitch: np.ndarray  # (2,)
    ankle_roll: np.ndarray  # (2,)
    shoulder: np.ndarray  # (2, 3)
    ctrl_limit: np.ndarray  # (21,) torque limits, N m


def contact_slot_geoms_traced(m: mujoco.MjModel) -> np.ndarray:
    """(ncon, 2) geom pair of every MJX contact slot, read from one jitted ``mjx.forward``."""
    mx = mjx.put_model(m, device=jax.local_devices()[0], impl="jax")
    dx = mjx.make_data(mx, impl="jax")
    dx = jax.jit(mjx.forward)(mx, dx.replace(qpos=jnp.asarray(m.key_qpos[0])))
    return np.asarray(dx._impl.contact.geom)


def contact_slot_geoms(m: mujoco.MjModel) -> np.ndarray:
    """(ncon, 2) geom pair of every MJX contact slot, in MJX's slot order, without tracing.

    MJX lays its contact slots out statically: its collision driver's geom-pair groups, each
    repeated by its collision function's contact count, concatenated by condim. Reading that
    layout costs nothing; a jitted forward pass (``contact_slot_geoms_traced``, the fallback when
    MJX culls pairs or its driver changes) costs a compilation or a cache load per process.
    ``tests/test_sensors.py`` checks that both agree.
    """
    try:
        from mujoco.mjx._src import collision_driver as cd

        if cd._numeric(m, "max_geom_pairs") > -1 or cd._numeric(m, "max_contact_points") > -1:
            return contact_slot_geoms_traced(m)
        by_condim: dict[int, list[np.ndarray]] = {}
        for key, pairs in cd._geom_groups(m).items():
            g = np.repeat(np.asarray(pairs, dtype=np.int64)[:, :2], cd._COLLISION_FUNC[key.types].ncon, axis=0)
            by_condim.setdefault(int(key.condim), []).append(g)
        return np.concatenate([g for k in sorted(by_condim) for g in by_condim[k]])
    except (ImportError, AttributeError, KeyError):
        return contact_slot_geoms_traced(m)


def build_index(m: mujoco.MjModel, impl: str = "jax") -> RobotIndex:
    """Resolve every static index the engine and controller use.

    ``impl`` "jax": foot forces from MJX's static contact slots; "warp": from the foot spheres'
    contact sensors (``robot.build_model(contact_sensors=True)``), since MuJoCo Warp lays its
    contacts out per step, not in fixed slots.
    """
    names = joint_names()
    slot = {n: i for i, n in enumerate(names)}
    jid = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names])
    body = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n)
    site = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, n)
    if impl == "warp":
        sens = [i for i in range(m.nsensor) if m.sensor_type[i] == mujoco.mjtSensor.mjSENS_CONTACT
                and (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SENSOR, i) or "").startswith(CONTACT_SENSOR_PREFIX)]
        if not sens:
            raise ValueError("impl 'warp' reads the feet through contact sensors: build the model "
                             "with robot.build_model(..., contact_sensors=True)")
        gnames = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SENSOR, i)[len(CONTACT_SENSOR_PREFIX):] for i in sens]
        sensor_adr = m.sensor_adr[sens].astype(np.int64)
        floor_slots = leg_slots = np.zeros(0, np.int64)
    elif impl == "jax":
        pairs = contact_slot_geoms(m)
        floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        floor_slots = np.flatnonzero(pairs[:, 0] == floor)
        leg_slots = np.flatnonzero(pairs[:, 0] != floor)
        gnames = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, int(g)) for g in pairs[floor_slots, 1]]
        sensor_adr = np.zeros(0, np.int64)
    else:
        raise ValueError(f"impl must be 'jax' or 'warp', got {impl!r}")
    side = np.array([0 if g.startswith("left") else 1 for g in gnames])
    is_toe = np.array(["_toe_" in g for g in gnames])
    sphere = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "left_heel_in")
    half_width = float(abs(m.geom_pos[sphere][0]) + m.geom_size[sphere][0])
    half_span = float(abs(m.geom_pos[sphere][0]))
    arm_mass = sum(m.body_mass[body(f"{s}_arm")] for s in SIDES)
    heel = m.site_pos[site("left_heel")]
    leg = -(m.body_pos[body("left_calf")][2] + m.body_pos[body("left_foot")][2] + heel[2])
    return RobotIndex(
        joint_qadr=m.jnt_qposadr[jid].copy(), joint_dadr=m.jnt_dofadr[jid].copy(), joint_id=jid,
        torso=body("torso"), pelvis=body("pelvis"),
        thigh=np.array([body(f"{s}_thigh") for s in SIDES]),
        foot=np.array([body(f"{s}_foot") for s in SIDES]),
        heel_site=np.array([site(f"{s}_heel") for s in SIDES]),
        toe_site=np.array([site(f"{s}_toe") for s in SIDES]),
        sole_site=np.array([site(f"{s}_sole") for s in SIDES]),
        floor_slots=floor_slots, contact_side=side, contact_is_toe=is_toe, leg_slots=leg_slots,
        contact_sensor_adr=sensor_adr, ncon=len(side), foot_half_width=half_width, contact_half_span=half_span,
        friction=float(m.geom_friction[sphere][0]), nu=int(m.nu),
        total_mass=float(m.body_mass.sum()),
        upper_mass=float(m.body_mass[body("torso")] + arm_mass),
        pelvis_mass=float(m.body_mass[body("pelvis")]), leg_length=float(leg),
        thigh_length=float(-m.body_pos[body("left_calf")][2]),
        calf_length=float(-m.body_pos[body("left_foot")][2]),
        ankle_height=float(-heel[2]), heel_to_ankle=float(-heel[1]),
        toe_to_ankle=float(m.site_pos[site("left_toe")][1]),
        waist=np.array([slot[n] for n in ("waist_yaw", "waist_roll", "waist_pitch")]),
        hip=np.array([[slot[f"{s}_hip_{a}"] for a in ("yaw", "roll", "pitch")] for s in SIDES]),
        knee=np.array([slot[f"{s}_knee"] for s in SIDES]),
        ankle_pitch=np.array([slot[f"{s}_ankle_pitch"] for s in SIDES]),
        ankle_roll=np.array([slot[f"{s}_ankle_roll"] for s in SIDES]),
        shoulder=np.array([[slot[f"{s}_shoulder_{a}"] for a in ("yaw", "roll", "pitch")] for s in SIDES]),
        ctrl_limit=m.actuator_ctrlrange[:, 1].copy(),
    )


@pytree
class Sensors:
    """Readings of one walker at one control tick (world = PCS axes; SI units)."""

    q: jax.Array  # (21,) joint angles, rad
    qd: jax.Array  # (21,) joint rates, rad/s
    torso_R: jax.Array  # (3, 3) torso orientation (IMU)
    torso_omega: jax.Array  # (3,) torso angular velocity, world axes, rad/s (IMU gyro)
    torso_com: jax.Array  # (3,) torso mass centre O, m
    torso_com_vel: jax.Array  # (3,) its velocity, m/s
    upper_com: jax.Array  # (3,) mass centre of torso + arms, m
    pelvis_R: jax.Array  # (3, 3)
    pelvis_omega: jax.Array  # (3,) rad/s
    pelvis_com: jax.Array  # (3,) pelvis mass centre P, m
    waist_pos: jax.Array  # (3,) waist joint W, m
    hip_pos: jax.Array  # (2, 3) hip joints H [left, right], m
    com: jax.Array  # (3,) whole-robot mass centre, m
    heel_pos: jax.Array  # (2, 3) heel line centres, m
    toe_pos: jax.Array  # (2, 3) toe line centres, m
    sole_pos: jax.Array  # (2, 3) sole centres, m
    foot_R: jax.Array  # (2, 3, 3)
    heel_force: jax.Array  # (2,) heel normal force, N
    toe_force: jax.Array  # (2,) toe normal force, N
    foot_force: jax.Array  # (2, 3) total contact force on each foot, world, N
    cop: jax.Array  # (2, 3) centre of pressure of each foot, m
    joint_axis: jax.Array  # (21, 3) joint axes, world
    joint_anchor: jax.Array  # (21, 3) joint anchors, world, m
    leg_gap: jax.Array  # smallest distance between the legs' collision geoms, m (< 0: overlap; 1 without pairs; NaN on Warp: not read)


def contact_sensor_forces_world(d: mjx.Data, adr) -> tuple[jax.Array, jax.Array]:
    """Force (on the foot, world, N) and position of each foot sphere, from its contact sensor.

    A sensor's record (``robot.CONTACT_SENSOR_DATA``): found, the force in the contact frame
    (normal, tangent, normal x tangent), the position, the normal and the tangent. The sensor's
    geom1 is the sphere, so its frame's normal points from the sphere into the floor and its force
    is the sphere's push on the floor: the floor's push on the foot is the negative
    (tests/test_sensors.py checks it against MuJoCo's ``mj_contactForce``).
    """
    at = contact_record_slices()
    size = max(sl.stop for sl in at.values())
    rec = d.sensordata[jnp.asarray(adr)[:, None] + jnp.arange(size)]  # (n, record)
    found = rec[:, at["found"]] > 0.0
    normal, tangent = rec[:, at["normal"]], rec[:, at["tangent"]]
    frame = jnp.stack([normal, tangent, jnp.cross(normal, tangent)], axis=1)  # (n, 3, 3) rows
    f = -jnp.einsum("ni,nij->nj", rec[:, at["force"]], frame)
    return jnp.where(found, f, 0.0), jnp.where(found, rec[:, at["pos"]], 0.0)


def contact_forces_world(m: mjx.Model, d: mjx.Data, slots) -> tuple[jax.Array, jax.Array]:
    """Force (on the foot, world, N) and position of the given contact slots (JAX backend)."""
    from mujoco.mjx._src import support

    f = jnp.stack([support.contact_force(m, d, int(i), to_world_frame=True)[:3] for i in slots])
    # The contact frame's normal points from geom1 (floor) to geom2 (foot sphere): the force on
    # geom2 is +f. Slots that are not active have zero force already.
    return f, d._impl.contact.pos[jnp.asarray(slots)]


def read_sensors(idx: RobotIndex, m: mjx.Model, d: mjx.Data) -> Sensors:
    """Gather one walker's sensor pytree from MJX data (pure, jittable)."""
    q = d.qpos[idx.joint_qadr]
    qd = d.qvel[idx.joint_dadr]
    root_com = d.subtree_com[0]

    def point_vel(body, p):
        cv = d.cvel[body]
        return cv[3:] - jnp.cross(p - root_com, cv[:3])

    torso_com = d.xipos[idx.torso]
    if len(idx.contact_sensor_adr):  # Warp backend: the contact sensors
        f, pos = contact_sensor_forces_world(d, idx.contact_sensor_adr)
    else:
        f, pos = contact_forces_world(m, d, idx.floor_slots)
    fz = jnp.maximum(f[:, 2], 0.0)
    side = jnp.asarray(idx.contact_side)
    toe = jnp.asarray(idx.contact_is_toe)
    onehot = jax.nn.one_hot(side, 2)  # (ncon, 2)
    heel_force = onehot.T @ (fz * ~toe)
    toe_force = onehot.T @ (fz * toe)
    foot_force = onehot.T @ f
    fsum = heel_force + toe_force
    cop = (onehot.T @ (pos * fz[:, None])) / jnp.maximum(fsum, 1e-6)[:, None]
    sole = d.site_xpos[idx.sole_site]
    cop = jnp.where(fsum[:, None] > 1e-3, cop, sole)
    # Upper body (torso + arms) mass centre from subtree_com of the torso.
    upper_com = d.subtree_com[idx.torso]
    return Sensors(
        q=q, qd=qd,
        torso_R=d.xmat[idx.torso], torso_omega=d.cvel[idx.torso][:3],
        torso_com=torso_com, torso_com_vel=point_vel(idx.torso, torso_com),
        upper_com=upper_com,
        pelvis_R=d.xmat[idx.pelvis], pelvis_omega=d.cvel[idx.pelvis][:3],
        pelvis_com=d.xipos[idx.pelvis], waist_pos=d.xanchor[idx.joint_id[idx.waist[0]]],
        hip_pos=d.xanchor[idx.joint_id[idx.hip[:, 0]]],
        com=root_com,
        heel_pos=d.site_xpos[idx.heel_site], toe_pos=d.site_xpos[idx.toe_site], sole_pos=sole,
        foot_R=d.xmat[idx.foot],
        heel_force=heel_force, toe_force=toe_force, foot_force=foot_force, cop=cop,
        joint_axis=d.xaxis[idx.joint_id], joint_anchor=d.xanchor[idx.joint_id],
        leg_gap=(jnp.min(d._impl.contact.dist[jnp.asarray(idx.leg_slots)]) if len(idx.leg_slots)
                 else jnp.full((), jnp.nan) if len(idx.contact_sensor_adr)  # Warp: not read
                 else jnp.ones(())),
    )
