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
        before = np.concatenate([[0], phase[:-1]])  # the kick start begins in SSP_HEEL (0)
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
