"""Sensor pytree against MuJoCo's own sensors and contact forces (CPU reference)."""

import jax
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from mjx_walk import robot
from mjx_walk.sensors import build_index, read_sensors


def _model_with_mujoco_sensors():
    """The robot with MuJoCo's own IMU and encoder sensors added (the reference; the package's
    model has none: the engine reads its sensors from the state, mjx_walk.sensors)."""
    spec = robot.build_spec()
    spec.add_sensor(name="torso_quat", type=mujoco.mjtSensor.mjSENS_FRAMEQUAT,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname="imu")
    spec.add_sensor(name="torso_gyro", type=mujoco.mjtSensor.mjSENS_GYRO,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname="imu")
    for name in robot.joint_names():
        spec.add_sensor(name=f"{name}_pos", type=mujoco.mjtSensor.mjSENS_JOINTPOS,
                        objtype=mujoco.mjtObj.mjOBJ_JOINT, objname=name)
        spec.add_sensor(name=f"{name}_vel", type=mujoco.mjtSensor.mjSENS_JOINTVEL,
                        objtype=mujoco.mjtObj.mjOBJ_JOINT, objname=name)
    return spec.compile()


@pytest.fixture(scope="module")
def setup():
    m = _model_with_mujoco_sensors()
    idx = build_index(m)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    rng = np.random.default_rng(4)
    d.qpos[idx.joint_qadr] += rng.normal(0, 0.02, 21)
    d.qvel[:] = rng.normal(0, 0.3, m.nv)
    for _ in range(30):
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    mx = mjx.put_model(m, impl="jax")
    dx = mjx.put_data(m, d, impl="jax")
    dx = jax.jit(mjx.forward)(mx, dx)
    s = jax.jit(lambda dd: read_sensors(idx, mx, dd))(dx)
    return m, d, idx, s


def test_imu_and_encoders(setup):
    m, d, idx, s = setup
    quat = d.sensor("torso_quat").data
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, quat)
    np.testing.assert_allclose(np.asarray(s.torso_R), R.reshape(3, 3), atol=1e-4)
    gyro_local = d.sensor("torso_gyro").data
    np.testing.assert_allclose(np.asarray(s.torso_R).T @ np.asarray(s.torso_omega), gyro_local, atol=1e-3)
    for i, n in enumerate(robot.joint_names()):
        assert float(s.q[i]) == pytest.approx(d.sensor(f"{n}_pos").data[0], abs=1e-5)
        assert float(s.qd[i]) == pytest.approx(d.sensor(f"{n}_vel").data[0], abs=1e-4)


def test_heel_toe_forces_equal_mujoco(setup):
    m, d, idx, s = setup
    heel = np.zeros(2)
    toe = np.zeros(2)
    f6 = np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        mujoco.mj_contactForce(m, d, i, f6)
        name = m.geom(c.geom2).name
        side = 0 if name.startswith("left") else 1
        (toe if "_toe_" in name else heel)[side] += f6[0]
    np.testing.assert_allclose(np.asarray(s.heel_force), heel, rtol=0.05, atol=2.0)
    np.testing.assert_allclose(np.asarray(s.toe_force), toe, rtol=0.05, atol=2.0)
    assert float(s.heel_force.sum() + s.toe_force.sum()) > 100.0  # the robot stands on them


def test_torso_com_velocity(setup):
    m, d, idx, s = setup
    v = np.zeros(6)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, idx.torso, v, 0)
    # mjOBJ_BODY velocity is taken at the body's mass centre (xipos), world axes
    np.testing.assert_allclose(np.asarray(s.torso_com_vel), v[3:], atol=1e-3)


@pytest.mark.parametrize("planar", [False, True])
def test_contact_slot_layout_without_tracing_matches_mjx(planar):
    """The static reading of MJX's contact-slot layout equals what a forward pass produces."""
    from mjx_walk.sensors import contact_slot_geoms, contact_slot_geoms_traced

    m = robot.build_model(phys=robot.PhysicsParams(planar=planar))
    static = contact_slot_geoms(m)
    # heel and toe spheres on the floor (two a line, two feet) and the four leg-leg pairs
    assert static.shape == (8 + len(robot.SELF_COLLISION_PAIRS), 2)
    np.testing.assert_array_equal(static, contact_slot_geoms_traced(m))


def test_contact_sensor_forces_equal_mujoco_contact_forces():
    """The Warp backend's foot reading (contact sensors, ``contact_sensor_forces_world``) against
    MuJoCo C's own ``mj_contactForce`` of each foot sphere's contact, rotated to the world, and
    the same index on both paths (sides and heel/toe lines)."""
    import types

    from mjx_walk.sensors import contact_sensor_forces_world

    m = robot.build_model(contact_sensors=True)
    d = mujoco.MjData(m)
    d.qpos[:] = robot.standing_qpos()
    d.qpos[2] += 0.002
    d.qvel[1] = 0.3  # sliding forward: friction forces in the tangent plane too
    for _ in range(60):
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    idx = build_index(m, "warp")
    assert set(m.sensor_dim) == {max(sl.stop for sl in robot.contact_record_slices().values())}
    f, pos = contact_sensor_forces_world(types.SimpleNamespace(sensordata=jax.numpy.asarray(d.sensordata)),
                                         idx.contact_sensor_adr)
    f, pos = np.asarray(f), np.asarray(pos)
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SENSOR, i)[len(robot.CONTACT_SENSOR_PREFIX):]
             for i in range(m.nsensor)]
    floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    seen = 0
    for k, g in enumerate(names):
        gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g)
        hit = [i for i in range(d.ncon) if {d.contact[i].geom1, d.contact[i].geom2} == {gid, floor}]
        if not hit:
            np.testing.assert_array_equal(f[k], 0.0)
            continue
        i = hit[0]
        c6 = np.zeros(6)
        mujoco.mj_contactForce(m, d, i, c6)
        frame = d.contact[i].frame.reshape(3, 3)  # rows: normal (geom1 -> geom2), tangents
        on_geom2 = frame.T @ c6[:3]
        want = on_geom2 if d.contact[i].geom2 == gid else -on_geom2
        np.testing.assert_allclose(f[k], want, rtol=1e-4, atol=1e-4)
        np.testing.assert_allclose(pos[k], d.contact[i].pos, atol=1e-6)
        seen += 1
    assert seen >= 4 and f[:, 2].sum() == pytest.approx(-m.body_mass.sum() * m.opt.gravity[2], rel=0.2)
    assert np.abs(f[:, 1]).max() > 0.1  # friction read, not only normals
    jax_idx = build_index(robot.build_model())
    assert sorted(zip(idx.contact_side, idx.contact_is_toe)) == sorted(zip(jax_idx.contact_side, jax_idx.contact_is_toe))
