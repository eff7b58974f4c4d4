"""The generated model equals Table 1 of the paper."""

import mujoco
import numpy as np
import pytest

from mjx_walk import robot
from mjx_walk.robot import RobotParams


@pytest.fixture(scope="module")
def model():
    return robot.build_model()


def body_mass(m, name):
    return m.body_mass[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)]


def test_dof_and_actuators(model):
    assert model.nv == 27  # free base 6 + waist 3 + legs 2x6 + arms 2x3
    assert model.nu == 21
    assert model.njnt == 22
    assert tuple(model.actuator(i).name for i in range(model.nu)) == robot.joint_names()


def test_masses_equal_table1(model):
    assert model.body_mass.sum() == pytest.approx(30.0)
    assert body_mass(model, "torso") == pytest.approx(15.0)
    assert body_mass(model, "pelvis") == pytest.approx(5.0)
    for s in ("left", "right"):
        assert body_mass(model, f"{s}_thigh") == pytest.approx(1.25)
        assert body_mass(model, f"{s}_calf") == pytest.approx(1.25)
        assert body_mass(model, f"{s}_foot") == pytest.approx(1.0)
        assert body_mass(model, f"{s}_arm") == pytest.approx(1.5)
    # II: "the upper body accounts for approximately 70% of the total mass, and each leg for
    # approximately 15%": from MuJoCo's subtree masses of the compiled model
    sub = lambda n: model.body_subtreemass[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n)]
    total = model.body_subtreemass[0]
    legs = [sub(f"{s}_thigh") for s in ("left", "right")]
    upper = sub("pelvis") - sum(legs)
    assert upper / total == pytest.approx(0.70, abs=0.08)
    for leg in legs:
        assert leg / total == pytest.approx(0.15, abs=0.04)


def test_lengths_and_height(model):
    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, 0)
    mujoco.mj_forward(model, d)
    # Total height: top of the head above the floor.
    head = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "head")
    top = d.geom_xpos[head][2] + model.geom_size[head][0]
    assert top == pytest.approx(1.40, abs=1e-6)
    bid = lambda n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n)
    assert -model.body_pos[bid("left_calf")][2] == pytest.approx(0.35)  # thigh
    assert -model.body_pos[bid("left_foot")][2] == pytest.approx(0.35)  # calf
    hips = d.xpos[bid("right_thigh")] - d.xpos[bid("left_thigh")]
    assert np.linalg.norm(hips) == pytest.approx(0.15)
    sh = d.xpos[bid("right_arm")] - d.xpos[bid("left_arm")]
    assert np.linalg.norm(sh) == pytest.approx(0.30)
    waist = d.xpos[bid("torso")][2] - d.xpos[bid("pelvis")][2]
    assert waist == pytest.approx(0.10)
    arm = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "left_arm")
    half = model.geom_size[arm][1] + model.geom_size[arm][0]
    assert 2 * half + 0.0 == pytest.approx(0.60, abs=1e-6)


def test_foot_geometry(model):
    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, 0)
    mujoco.mj_forward(model, d)
    for s in ("left", "right"):
        names = [f"{s}_{l}_{k}" for l in ("heel", "toe") for k in ("in", "out")]
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in names]
        p = d.geom_xpos[ids]
        r = model.geom_size[ids[0]][0]
        length = p[:, 1].max() - p[:, 1].min() + 2 * r
        width = p[:, 0].max() - p[:, 0].min() + 2 * r
        assert length == pytest.approx(0.135, abs=1e-9)
        assert width == pytest.approx(0.08, abs=1e-9)
        assert np.allclose(p[:, 2] - r, 0.0, atol=1e-9)  # all four touch the floor when standing


def test_feet_collide_with_the_floor_only_by_contype(model):
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    pairs = []
    for a in range(model.ngeom):
        for b in range(a + 1, model.ngeom):
            ok = (model.geom_contype[a] & model.geom_conaffinity[b]) or (
                model.geom_contype[b] & model.geom_conaffinity[a])
            if ok and model.geom_bodyid[a] != model.geom_bodyid[b]:
                pairs.append((a, b))
    assert len(pairs) == 8
    for a, b in pairs:
        other = b if a == floor else a
        assert floor in (a, b)
        name = model.geom(other).name
        assert ("_heel_" in name or "_toe_" in name)


def test_legs_collide_with_each_other_through_explicit_pairs(model):
    """Self-collision: 4 frictionless pairs; crossing the right leg into the left gives a contact."""
    names = {frozenset((model.geom(int(model.pair_geom1[i])).name, model.geom(int(model.pair_geom2[i])).name))
             for i in range(model.npair)}
    assert names == {frozenset(p) for p in robot.SELF_COLLISION_PAIRS}
    assert np.all(model.pair_dim == 1)
    off = robot.build_model(RobotParams(), robot.PhysicsParams(self_collision=False))
    assert off.npair == 0

    def leg_contacts(m, roll):
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        d.qpos[2] += 0.2  # in the air: only leg-leg contacts can appear
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "right_hip_roll")
        d.qpos[m.jnt_qposadr[j]] = roll  # a negative roll swings the right leg toward -X (the left leg)
        mujoco.mj_forward(m, d)
        return [c for c in d.contact[:d.ncon]]

    assert leg_contacts(model, 0.0) == []
    hits = leg_contacts(model, -0.2)
    assert hits and all(c.dist < 0 for c in hits)
    assert leg_contacts(off, -0.2) == []


def test_self_collision_margin_keeps_the_legs_apart_under_mujocos_dynamics():
    """The pairs' margin: MuJoCo's own dynamics, in the air without gravity, the right hip rolled
    into the left leg at full torque (150 N m) for 0.4 s. Without a margin the soft contact's give is an overlap (dist < 0); with
    1 cm it settles outside the geometry (dist > 0), and the pair acts at a positive distance."""
    def closest(margin):
        m = robot.build_model(RobotParams(), robot.PhysicsParams(self_collision_margin=margin,
                                                                 self_collision_solref=(0.01, 1.0)))
        np.testing.assert_allclose(m.pair_margin, margin)
        m.opt.gravity[:] = 0.0
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        d.qpos[2] += 0.2  # in the air: only leg-leg contacts can appear
        a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "right_hip_roll")
        gaps, active = [], []
        for _ in range(400):
            d.ctrl[:] = 0.0
            d.ctrl[a] = m.actuator_ctrlrange[a, 0]  # the right leg toward -X, at full torque
            mujoco.mj_step(m, d)
            legs = [c for c in d.contact[:d.ncon] if c.geom[0] >= 0 and
                    {m.geom(int(c.geom[0])).name, m.geom(int(c.geom[1])).name} in
                    [set(p) for p in robot.SELF_COLLISION_PAIRS]]
            gaps += [c.dist for c in legs]
            active += [c.dist for c in legs if c.efc_address >= 0 and d.efc_force[c.efc_address] > 1.0]
        assert m.npair and gaps, "the legs never came within the margin"
        return min(gaps), active

    soft, _ = closest(0.0)
    held, active = closest(0.01)
    assert soft < -5e-3  # the right calf pressed 5 mm or more into the left (7.7 mm measured)
    assert held > 1e-3  # never closer than 1 mm (1.8 mm measured)
    assert active and min(active) > 0.0  # pushing the legs apart before they touch


def test_params_change_model():
    m = robot.build_model(RobotParams(torso_mass=20.0, thigh_length=0.4, total_height=1.5))
    assert m.body_mass.sum() == pytest.approx(35.0)


def test_bad_params_refused():
    with pytest.raises(ValueError, match="head height"):
        robot.build_model(RobotParams(total_height=1.0))
    with pytest.raises(ValueError, match="torso_mass"):
        robot.build_model(RobotParams(torso_mass=-1.0))


def test_mjcf_roundtrip(tmp_path):
    xml = robot.to_xml()
    p = tmp_path / "h.xml"
    p.write_text(xml)
    m = mujoco.MjModel.from_xml_path(str(p))
    assert m.nv == 27 and m.body_mass.sum() == pytest.approx(30.0)


def test_joint_limit_options():
    """sim.joint_limits: all 21 hinges, knees + ankles only, or none limited."""
    from mjx_walk import config

    counts = {}
    for jl in ("all", "legs", "none"):
        m = robot.build_model(phys=robot.PhysicsParams(joint_limits=jl))
        names = [m.joint(j).name for j in range(m.njnt) if m.jnt_limited[j]]
        counts[jl] = len(names)
        if jl == "legs":
            assert all(("knee" in n) or ("ankle" in n) for n in names)
    assert counts == {"all": 21, "legs": 6, "none": 0}
    with pytest.raises(Exception, match="joint_limits"):
        config.load(None, ['sim.joint_limits="arms"'])


def test_eulerdamp_option_sets_the_disable_flag():
    """sim.eulerdamp = false sets mjDSBL_EULERDAMP; the default leaves it clear."""
    from mjx_walk import config

    bit = int(mujoco.mjtDisableBit.mjDSBL_EULERDAMP)
    on = robot.build_model(phys=config.load(None, []).sim.physics())
    off = robot.build_model(phys=config.load(None, ['sim.integrator="euler"', "sim.eulerdamp=false"]).sim.physics())
    assert not on.opt.disableflags & bit
    assert off.opt.disableflags & bit
    assert off.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
