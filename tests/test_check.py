"""mjx_walk.check: the comparison functions on synthetic arrays, the MjData -> mjx.Data conversion
at the initial state, and a short MJX-against-MuJoCo-C run held to the early-window tolerances."""

import math

import numpy as np
import pytest

from mjx_walk import check


def _frames(n=2000, dt=0.001, **over):
    t = np.arange(n) * dt  # tick start times
    f = {"t": t, "bodies": np.zeros((n, 4, 3)), "v_torso": np.full(n, 0.69),
         "heel_force": np.zeros((n, 2)), "toe_force": np.zeros((n, 2)),
         "phase": (np.floor(t / 0.25) % 4).astype(int)}
    f.update(over)
    return f


def test_window_stats_max_and_rms():
    t = np.arange(10) * 0.1  # 0.0 .. 0.9
    err = np.array([1, -3, 0, 0, 0, 2, 2, 2, 2, 2], float)
    st = check.window_stats(t, np.abs(err), windows=((0.0, 0.5), (0.5, 1.0), (1.0, 2.0)))
    assert [w["window"] for w in st] == ["0-0.5 s", "0.5-1 s"]  # an empty window is left out
    assert st[0]["ticks"] == 5 and st[0]["max"] == 3.0
    assert st[0]["rms"] == pytest.approx(math.sqrt(10 / 5))
    assert st[1]["max"] == 2.0 and st[1]["rms"] == pytest.approx(2.0)


def test_phase_switches_and_matching():
    t = np.arange(10) * 0.01
    a = [0, 0, 1, 1, 2, 3, 3, 0, 0, 1]
    b = [0, 0, 0, 1, 2, 3, 0, 0, 0, 2]
    sa, sb = check.phase_switches(t, a), check.phase_switches(t, b)
    assert sa == [(0.02, 0, 1), (0.04, 1, 2), (0.05, 2, 3), (0.07, 3, 0), (0.09, 0, 1)]
    assert check.phase_switches(t, a, n=2) == sa[:2]
    m = check.match_switches(sa, sb)
    assert m["pairs"] == [(0, 0), (1, 1), (2, 2), (3, 3)]
    assert m["dt"] == pytest.approx([0.01, 0.0, 0.0, -0.01])
    assert m["unmatched_a"] == [4] and m["unmatched_b"] == [4]  # 0 -> 1 against 0 -> 2
    assert m["first_mismatch"] == pytest.approx(0.09)
    assert check.match_switches(sa, sb, t_end=0.09)["first_mismatch"] is None  # at the end: not judged
    # an extra switch in one run (a knife-edge event) leaves the later ones paired
    extra = [(0.001, 0, 1)] + sa
    m = check.match_switches(extra, sa)
    assert m["matched"] == 5 and m["unmatched_a"] == [0] and m["first_mismatch"] == 0.001
    assert check.match_switches(sa, [(x[0] + 0.2, x[1], x[2]) for x in sa])["matched"] == 0  # too far apart


def test_compare_identical_runs_pass():
    f = _frames()
    rep = check.compare(f, dict(f))
    assert rep["pass"]
    for s in rep["signals"].values():
        for w in s["windows"]:
            assert w.get("max", 0.0) == 0.0 and w.get("agree", 1.0) == 1.0
    assert rep["switches"]["matched"] == len(rep["switches"]["mjx"]) > 0


def test_compare_localizes_a_difference_in_time_and_signal():
    a = _frames(3000)
    bodies = np.zeros((3000, 4, 3))
    bodies[2500:, 1, 2] = 0.05  # the torso 5 cm off from 2.5 s
    heel = np.zeros((3000, 2))
    heel[100:110, 0] = 300.0  # a 10 ms heel-force step in the first window
    heel[200, 1] = 300.0  # a one-tick spike (impact chatter)
    b = _frames(3000, bodies=bodies, heel_force=heel)
    rep = check.compare(a, b)
    torso = {w["window"]: w for w in rep["signals"]["torso_pos"]["windows"]}
    assert torso["0-0.5 s"]["max"] == 0.0 and torso["1-2 s"]["max"] == 0.0
    assert torso["2-3 s"]["max"] == pytest.approx(0.05)
    assert "limit" not in torso["2-3 s"]  # reported, not held to a tolerance (chaotic divergence)
    assert rep["signals"]["torso_pos"]["pass"]
    raw = rep["signals"]["heel_force"]["windows"][0]
    assert raw["max"] == 300.0 and raw["rms"] == pytest.approx(300.0 * math.sqrt(11 / 500))
    assert "limit" not in raw  # per-tick forces are reported only
    binned = rep["signals"]["heel_force_10ms"]["windows"][0]
    assert binned["max"] == pytest.approx(300.0)  # the 10 ms step survives the 10 ms mean ...
    assert not binned["pass"] and not rep["signals"]["heel_force_10ms"]["pass"] and not rep["pass"]
    spike = check.compare(a, _frames(3000, heel_force=np.where(np.arange(3000)[:, None] == 200, 300.0, 0.0)))
    assert spike["signals"]["heel_force_10ms"]["windows"][0]["max"] == pytest.approx(30.0)  # ... a spike 1/10
    assert rep["signals"]["pelvis_pos"]["pass"]
    text = check.table(rep)
    assert "heel_force_10ms" in text and "FAIL" in text and "300" in text


def test_compare_phase_disagreement_fails():
    a = _frames()
    ph = a["phase"].copy()
    ph[240:260] = 3  # 20 ticks of 500 in the first window: 96 % agreement
    rep = check.compare(a, _frames(phase=ph))
    w = rep["signals"]["phase"]["windows"][0]
    assert w["agree"] == pytest.approx(0.96) and not w["pass"]
    assert not rep["signals"]["switch_time"]["pass"]  # the sequences part at the first switch


@pytest.fixture(scope="module")
def short_check():
    from mjx_walk import config

    cfg = config.load("configs/default.toml", ["scenario.walkers=1", "scenario.duration=0.8"])
    return check.run_check(cfg, 0.8)


def test_c_sensors_equal_mjx_sensors_at_the_initial_state(short_check):
    """MjData -> mjx.Data (put_data + the contact slots by geom pair) gives the engine's sensors."""
    import jax

    from mjx_walk.sensors import read_sensors

    eng = short_check["engine"]
    cfg = eng.cfg
    params = eng.batch_params(cfg, 1)
    ws0 = jax.tree.map(lambda x: x[0], eng.init(params))
    ref = check.CReference(eng)
    sc = ref.sensors(check._initial_mjdata(eng, ws0))
    sm = read_sensors(eng.idx, eng.mx, ws0.data)
    for k in ("q", "torso_com", "torso_com_vel", "heel_pos", "toe_pos", "cop", "leg_gap"):
        np.testing.assert_allclose(np.asarray(getattr(sc, k)), np.asarray(getattr(sm, k)), atol=1e-5, err_msg=k)
    for k in ("heel_force", "toe_force", "foot_force"):  # the two solvers' contact forces, same state
        np.testing.assert_allclose(np.asarray(getattr(sc, k)), np.asarray(getattr(sm, k)), atol=0.05, err_msg=k)
    assert float(np.sum(sm.heel_force) + np.sum(sm.toe_force)) > 100.0  # the feet are loaded: a real test


def test_short_mjx_against_c_within_early_tolerances(short_check):
    rep = short_check["report"]
    assert rep["ticks"] == 800
    assert set(check.TOLERANCES) <= set(rep["signals"])
    for name, s in rep["signals"].items():
        checked = [w for w in s["windows"] if "limit" in w]
        assert len(checked) == (2 if name in check.TOLERANCES else 0), name  # 0-0.5 s and 0.5-0.8 s
        assert s["pass"], (name, s["windows"])
    assert rep["pass"]
    assert rep["switches"]["matched"] >= 4 and rep["switches"]["first_mismatch"] is None
