"""The energy ledger (mjx_walk.ledger) balances: MuJoCo C's energies against the work of every force.

- a bouncing, motor-driven pendulum simulated by MuJoCo C itself: the work terms add up to the
  change of KE + PE, and the contact's work is a loss;
- a recorded walker (the 1 kHz program test_metrics compiles: 3 walkers, 2 recorded, 4 s): every
  step closes within 0.5 % of its gross work, the landing impact is a loss, and the push impulse
  equals what the frames' own forces give;
- frames too sparse or without velocities are refused with the reason.
"""

import numpy as np
import pytest

import mujoco

from mjx_walk import ledger

PENDULUM = """
<mujoco>
  <option timestep="0.001" integrator="implicitfast"/>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1"/>
    <body name="arm" pos="0 0 0.4">
      <joint name="hinge" type="hinge" axis="0 1 0" damping="0.05"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 -0.3" size="0.03" mass="1"/>
      <geom type="sphere" pos="0.3 0 -0.3" size="0.05" mass="0.5"/>
    </body>
  </worldbody>
  <actuator><motor joint="hinge" gear="1"/></actuator>
</mujoco>
"""


def test_pendulum_hitting_the_floor_balances():
    m = mujoco.MjModel.from_xml_string(PENDULUM)
    d = mujoco.MjData(m)
    d.qpos[0] = -1.2  # arm raised; it swings down onto the floor
    n = 1500
    qpos, qvel, ctrl = np.zeros((n, 1)), np.zeros((n, 1)), np.zeros((n, 1))
    qpos[0], qvel[0] = d.qpos, d.qvel
    for k in range(1, n):
        d.ctrl[0] = ctrl[k, 0] = 0.8 * np.sin(6.0 * k * 1e-3)  # a motor that does work both ways
        mujoco.mj_step(m, d)
        qpos[k], qvel[k] = d.qpos, d.qvel
    pw = ledger.tick_powers(m, qpos, qvel, ctrl, 1e-3)
    e = pw["pe"] + pw["ke"]
    work = pw["w_act"].sum(axis=1) + pw["w_passive"] + pw["w_constraint"]
    gross = np.abs(pw["w_act"]).sum() + np.abs(pw["w_passive"]).sum() + np.abs(pw["w_constraint"]).sum()
    assert pw["w_constraint"].sum() < -0.05  # the floor took energy
    assert np.abs(pw["w_act"]).sum() > 0.05 and pw["w_passive"].sum() < 0  # motor and damping did work
    assert abs((e[-1] - e[0]) - work.sum()) < 1e-3 * gross  # measured: 2e-5 J of 5.1 J
    assert m.opt.enableflags == mujoco.MjModel.from_xml_string(PENDULUM).opt.enableflags  # flag restored


@pytest.fixture(scope="module")
def recorded(recorded_walk):
    cfg, eng, res = recorded_walk  # conftest: one rollout shared with test_metrics
    from mjx_walk.cli import _flatten

    return cfg, eng, {k: np.asarray(v) for k, v in _flatten(res.frames).items()}


def test_walker_steps_balance(recorded):
    cfg, eng, frames = recorded
    for w in range(2):
        rows = ledger.step_ledger(frames, eng.mj_model, cfg, w)
        assert len(rows) >= 6
        for r in rows:
            assert r["residual_share"] < 0.005, r
            assert r["w_impact"] < 0  # touchdown loses energy
            assert r["w_passive"] < 0  # joint damping only takes
            assert r["w_act_pos"] > 0 > r["w_act_neg"]
        # the push impulse recomputed from the frames' foot forces and stance, tick by tick
        t = frames["t"][:, w]
        stance, f_des = frames["stance"][:, w], frames["out.f_des"][:, w]
        grf = np.linalg.norm(frames["foot_force"][:, w], axis=-1)[np.arange(len(t)), 1 - stance]
        a, b = (np.searchsorted(t, rows[0]["t_start"]) + 1, np.searchsorted(t, rows[-1]["t_end"]) + 1)
        want = np.sum((grf * (f_des > 0))[a:b]) * cfg.sim.control_dt
        assert sum(r["impulse"] for r in rows) == pytest.approx(want, rel=1e-6)
    s = ledger.summary(rows)
    assert s["steps"] == len(rows) and s["residual_share_max"] < 0.005


def test_the_hands_work_is_in_the_ledger(recorded):
    """paper.toml starts by hand (scenario.hand, let go at 3 s): the steps under it have external
    work, those after it none, and without the recorded force the balance no longer closes."""
    cfg, eng, frames = recorded
    assert cfg.scenario.hand.release == 3.0
    rows = ledger.step_ledger(frames, eng.mj_model, cfg, 0)
    held = [r for r in rows if r["t_end"] <= cfg.scenario.hand.release - cfg.scenario.hand.fade]
    free = [r for r in rows if r["t_start"] >= cfg.scenario.hand.release]
    assert held and free
    assert all(abs(r["w_external"]) > 0.05 for r in held), [r["w_external"] for r in held]
    assert all(r["w_external"] == 0.0 for r in free)
    assert ledger.summary(rows)["w_external"] == pytest.approx(sum(r["w_external"] for r in rows))
    assert ledger.summary(free)["w_external"] == 0.0
    blind = {k: np.zeros_like(v) if k == "ext_force" else v for k, v in frames.items()}
    rows_blind = ledger.step_ledger(blind, eng.mj_model, cfg, 0)
    assert max(r["residual_share"] for r in rows_blind[:len(held)]) > 0.005


def test_ledger_refuses_what_it_cannot_balance(recorded):
    cfg, eng, frames = recorded
    sparse = {k: v[::4] for k, v in frames.items()}
    with pytest.raises(ledger.LedgerError, match="record_hz=1000"):
        ledger.step_ledger(sparse, eng.mj_model, cfg, 0)
    old = {k: v for k, v in frames.items() if k != "qvel"}
    with pytest.raises(ledger.LedgerError, match="qvel"):
        ledger.step_ledger(old, eng.mj_model, cfg, 0)


def test_ledger_figure_and_csv(recorded, tmp_path):
    cfg, eng, frames = recorded
    rows = ledger.step_ledger(frames, eng.mj_model, cfg, 0)
    p = ledger.figure(rows, tmp_path / "ledger.png")
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 20000
    c = ledger.write_csv(rows, tmp_path / "ledger.csv")
    lines = c.read_text().splitlines()
    assert len(lines) == len(rows) + 1 and lines[0].startswith("step,t_start")
    assert ledger.figure([], tmp_path / "empty.png").stat().st_size > 5000


def test_ledger_command(recorded, tmp_path, capsys):
    """`mjx-walk ledger RUN_DIR` on a directory laid out as `mjx-walk run --record` writes it."""
    import json

    from mjx_walk import cli, configio

    cfg, eng, frames = recorded
    run = tmp_path / "run"
    run.mkdir()
    assert cli.main(["ledger", str(run)]) == 2  # nothing recorded there yet
    assert "record_hz=1000" in capsys.readouterr().err
    (run / "metrics.json").write_text(json.dumps({"config": configio.to_dict(cfg), "config_path": "paper"}))
    np.savez_compressed(run / "trajectory.npz", **frames)
    assert cli.main(["ledger", str(run), "--walker", "5"]) == 2
    assert "walkers 0..1" in capsys.readouterr().err
    assert cli.main(["ledger", str(run), "--walker", "1", "--figure", str(tmp_path / "l.png")]) == 0
    out = capsys.readouterr().out
    assert "landing loss" in out and "balance residual" in out
    assert (run / "ledger_w1.csv").exists() and (tmp_path / "l.png").exists()


def test_ledger_work_by_joint(recorded, tmp_path, capsys):
    """The per-joint columns partition the actuator work, and each tick's work goes to the leg that is in stance then."""
    import json

    from mjx_walk import cli, configio

    cfg, eng, frames = recorded
    m = eng.mj_model
    rows = ledger.step_ledger(frames, m, cfg, 0)
    pw = ledger.tick_powers(m, frames["qpos"][:, 0].astype(float), frames["qvel"][:, 0].astype(float),
                            frames["out.ctrl"][:, 0].astype(float), cfg.sim.control_dt)
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu)]
    t, stance = frames["t"][:, 0], frames["stance"][:, 0]
    for r in rows:
        parts = [r[f"w_{role}_{j}"] for role in ("stance", "other") for j in ledger.LEG_JOINTS]
        assert sum(parts) + r["w_waist"] + r["w_arms"] == pytest.approx(r["w_act"], rel=1e-9, abs=1e-9)
        # tick by tick, by name: the stance side's hip pitch and the other side's knee
        ticks = range(np.searchsorted(t, r["t_start"]) + 1, np.searchsorted(t, r["t_end"]) + 1)
        hip = sum(pw["w_act"][k, names.index(f"{ledger.SIDES[stance[k]]}_hip_pitch")] for k in ticks)
        knee = sum(pw["w_act"][k, names.index(f"{ledger.SIDES[1 - stance[k]]}_knee")] for k in ticks)
        assert r["w_stance_hip_pitch"] == pytest.approx(hip, rel=1e-9, abs=1e-12)
        assert r["w_other_knee"] == pytest.approx(knee, rel=1e-9, abs=1e-12)
        assert r["w_other_hip_pitch"] > 0  # swinging the leg forward takes positive hip work
    table = dict((j, (a, b)) for j, a, b in ledger.joint_table(rows))
    assert table["hip_pitch"][1] == pytest.approx(np.mean([r["w_other_hip_pitch"] for r in rows]))
    run = tmp_path / "run"
    run.mkdir()
    (run / "metrics.json").write_text(json.dumps({"config": configio.to_dict(cfg), "config_path": "paper"}))
    np.savez_compressed(run / "trajectory.npz", **frames)
    t_mid = float(rows[len(rows) // 2]["t_end"])
    assert cli.main(["ledger", str(run), "--joints", "--to", str(t_mid)]) == 0
    out = capsys.readouterr().out
    assert "by joint" in out and "hip_pitch" in out and "arms" in out
    assert f"{len(rows) // 2 + 1} steps" in out  # steps ending after --to are left out
    assert cli.main(["ledger", str(run), "--from", "3", "--to", "2"]) == 2
    assert "later than --from" in capsys.readouterr().err
