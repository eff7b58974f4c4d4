"""The online accumulators (metrics.update_acc) recomputed independently from a recorded trajectory.

Two walkers (of a batch of three: the program other tests compile), 4 s of the paper's scenario
recorded at every control tick; numpy recomputes the
push-end causes, the single-support heel/toe/flat shares, the heel -> toe transitions, the
push impulse ratio and the torso-speed bands (instantaneous and 1 s moving average) from the
frames, and they must equal what the rollout accumulated.
"""

import numpy as np
import pytest


@pytest.fixture(scope="module")
def recorded(recorded_walk):
    cfg, _, res = recorded_walk  # conftest: one rollout shared with test_ledger
    return cfg, res


def test_push_end_causes_and_shares_from_frames(recorded):
    cfg, res = recorded
    fr = res.frames
    assert fr.t.shape[0] == res.ticks  # every tick recorded
    f_on = cfg.controller.f_liftoff
    for w in range(2):
        row = res.rows[w]
        assert not row["fell"]  # the accumulators stop at a fall; the frames do not
        cause = np.asarray(fr.push_cause[:, w])
        ends = (cause[1:] != 0) & (cause[:-1] == 0)
        counts = [int(np.sum(ends & (cause[1:] == k))) for k in (1, 2, 3)]
        assert counts == [row["push_end_tar"], row["push_end_liftoff"], row["push_end_timer"]]
        assert row["pushes"] == sum(counts) > 0
        phase, stance = np.asarray(fr.phase[:, w]), np.asarray(fr.stance[:, w])
        rows = np.arange(len(phase))
        heel = np.asarray(fr.heel_force[:, w])[rows, stance] > f_on
        toe = np.asarray(fr.toe_force[:, w])[rows, stance] > f_on
        ssp = phase <= 1
        n = ssp.sum()
        assert row["ssp_heel_share"] == pytest.approx(np.sum(ssp & heel & ~toe) / n)
        assert row["ssp_toe_share"] == pytest.approx(np.sum(ssp & toe & ~heel) / n)
        assert row["ssp_flat_share"] == pytest.approx(np.sum(ssp & heel & toe) / n)
        before = np.concatenate([[0], phase[:-1]])  # before the first frame: as SSP_HEEL (the walk starts in STAND or SSP_HEEL)
        trans = np.sum((before == 0) & (phase == 1))
        steps = int(np.sum(np.diff(np.asarray(fr.step[:, w])) > 0))
        assert row["steps"] == steps
        assert row["heel_toe_per_step"] == pytest.approx(trans / max(steps, 1))
        f_des, f_act = np.asarray(fr.out.f_des[:, w]), np.asarray(fr.out.f_push_actual[:, w])
        push = f_des > 0
        assert row["push_impulse_ratio"] == pytest.approx(f_act[push].sum() / f_des[push].sum(), rel=1e-4)


def test_speed_bands_from_frames(recorded):
    cfg, res = recorded
    fr = res.frames
    dt = cfg.sim.control_dt
    t_tick = np.asarray(fr.t[:, 0]) - dt  # a frame holds the sensors read at the start of its tick
    for w in range(2):
        row = res.rows[w]
        v = np.asarray(fr.v_torso[:, w])
        win = t_tick >= cfg.scenario.steady_window_start - 1e-6
        assert row["speed_inst_min"] == pytest.approx(v[win].min(), abs=1e-6)
        assert row["speed_inst_max"] == pytest.approx(v[win].max(), abs=1e-6)
        bins = v.reshape(-1, 10).mean(axis=1)  # 10 ms bins
        mov = np.convolve(bins, np.ones(100) / 100, mode="valid")  # 1 s windows, ending at bin k + 99
        end_t = (np.arange(len(mov)) + 100) * 10 * dt - dt  # tick time of each window's last tick
        ok = end_t >= cfg.scenario.steady_window_start - 1e-6
        assert row["speed_1s_min"] == pytest.approx(mov[ok].min(), abs=1e-5)
        assert row["speed_1s_max"] == pytest.approx(mov[ok].max(), abs=1e-5)


def test_pelvis_yaw_max_from_frames(recorded):
    """pelvis_yaw_max (from the pelvis's rotation matrix, in the rollout) against the heading of
    the root quaternion the frames hold, by the quaternion formula: a frame's qpos is the state
    the next tick's sensors read."""
    cfg, res = recorded
    fr = res.frames
    t_read = np.asarray(fr.t[:-1, 0])  # tick time of the sensors that read frame k's state
    for w in range(2):
        q = np.asarray(fr.qpos[:-1, w, 3:7], np.float64)  # w, x, y, z
        yaw = np.arctan2(2 * (q[:, 0] * q[:, 3] + q[:, 1] * q[:, 2]), 1 - 2 * (q[:, 2] ** 2 + q[:, 3] ** 2))
        win = t_read >= cfg.scenario.steady_window_start - 1e-6
        assert win.sum() > 100
        assert res.rows[w]["pelvis_yaw_max"] == pytest.approx(np.abs(yaw[win]).max(), abs=2e-5)


def test_results_columns_rows_and_parquet_round_trip(tmp_path):
    """summarize's columns: one kind per metric, NaN where a count is 0, None for a time that
    does not apply in a row; a Parquet chunk read back is the same columns (nulls as NaN)."""
    import jax
    import pyarrow.parquet as pq

    from mjx_walk import metrics, sweep
    from mjx_walk.metrics import Results

    acc = jax.tree.map(np.asarray, jax.vmap(metrics.init_acc)(np.array([0.0, 1.0, 2.0], np.float32)))
    acc = acc.replace(fell=np.array([False, True, False]), t_fall=np.array([-1.0, 0.5, -1.0], np.float32),
                      n_steady=np.array([4, 0, 2], np.int32), err_sum=np.array([0.2, 0.0, -0.1], np.float32),
                      err_sq=np.array([0.04, 0.0, 0.02], np.float32), y=np.array([1.0, 1.02, 3.5], np.float32),
                      energy=np.array([30.0, 1.0, 60.0], np.float32), t=np.array([2.0, 0.5, 2.0], np.float32))
    res = metrics.summarize(acc, 30.0, 1e-3, 1.0, 2.0)
    assert list(res.names()) == list(metrics.METRICS) and len(res) == 3
    for k, kind in metrics.METRICS.items():
        assert res[k].dtype == np.dtype(metrics._DTYPES[kind]), k
    np.testing.assert_allclose(res["speed_err_mean"][[0, 2]], [0.05, -0.05], rtol=1e-6)
    assert np.isnan(res["speed_err_mean"][1]) and np.isnan(res["cost_of_transport"][1])  # 2 cm walked
    np.testing.assert_allclose(res["cost_of_transport"][[0, 2]], [30.0 / (30 * 9.81), 60.0 / (30 * 9.81 * 1.5)], rtol=1e-6)
    r0, r1 = res.row(0), res.row(1)
    assert r0["t_fall"] is None and r1["t_fall"] == 0.5 and isinstance(r0["steps"], int)
    assert r1["speed_err_rms"] != r1["speed_err_rms"]  # NaN stays NaN in a row (null in JSON)
    assert "fell at 0.50 s, before the steady window" in r1["missing"] and r0["missing"].startswith("speed_inst_")
    assert "pelvis_yaw_max: " in r0["missing"] and np.isnan(res["pelvis_yaw_max"]).all()  # no tick in the window
    spec = sweep.parse_spec('[[axis]]\nname = "controller.k1"\nvalues = [1.0, 2.0, 3.0]\n')
    pq.write_table(sweep.rows_table(spec, spec.walkers(), res, 0), tmp_path / "c.parquet")
    back = Results.from_arrow(pq.read_table(tmp_path / "c.parquet"))
    assert back.kinds["t_fall"] == "time" and back.kinds["controller.k1"] is None
    for k in metrics.METRICS:
        if k != "walker":
            np.testing.assert_array_equal(back[k], res[k], err_msg=k)
    assert back.row(1)["t_fall"] == 0.5 and back.row(0)["t_fall"] is None
    with pytest.raises(sweep.SweepError, match="2 result rows for 3 walkers"):
        sweep.rows_table(spec, spec.walkers(), res.take(slice(0, 2)), 0)
