"""``mjx-walk tune``: spec refusals, the gain box, the staged objective's ranking, each generation's
batch against configs built the sweep's way, an improving CPU-sized tune, and a killed-then-resumed
tune that ends bit for bit where an uninterrupted one does."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pyarrow.parquet as pq
import pytest

from mjx_walk import cli, sweep, tune
from mjx_walk import engine as engine_mod
from mjx_walk.tune import TuneSpecError, parse_tune_spec
from mjx_walk.metrics import Results

engine_mod.enable_compilation_cache()

# Built-in defaults (the conftest engine's robot/sim) with a kick start: population x seeds = 4
# walkers, the conftest engine's batch bucket, so the tune reuses its compiled rollout.
CPU = '''
name = "cpu"
[tune]
seed = 1
population = 4
generations = 3
sigma = 0.3
[settings]
"scenario.duration" = 2.0
"scenario.steady_start" = 0.8
"scenario.start" = "kick"
"scenario.init_speed" = 0.69
"scenario.init_noise" = 0.01
"scenario.speed_profile" = [[0.0, 0.69]]
[[gain]]
name = "controller.k1"
min = 10.0
max = 800.0
log = true
init = 12.0
[[gain]]
name = "controller.f_init"
min = 20.0
max = 300.0
init = 40.0
[[case]]
name = "v069"
seeds = 1
'''

GAIN = '[[gain]]\nname = "controller.k1"\nmin = 10.0\nmax = 800.0\n'


def spec(text: str = CPU):
    return parse_tune_spec(text)


# ------------------------------------------------------------------------------- refusals
BAD = [
    (GAIN + "bogus = 1\n", "unknown key 'bogus'"),
    ('[tune]\npopulaton = 8\n' + GAIN, "did you mean 'population'"),
    ('[tune]\npopulation = 1\n' + GAIN, "tune.population"),
    ('[tune]\nsigma = -1\n' + GAIN, "tune.sigma"),
    ('[tune]\nresample = "yes"\n' + GAIN, "tune.resample"),
    ('[objective]\nspeed_err = 1.0\n' + GAIN, "did you mean 'speed_err_rms'"),
    ('[objective]\nbar_rms = 0.0\n' + GAIN, "objective.bar_rms"),
    ('[objective]\nspeed_bar_miss = 2.0\n' + GAIN, "objective.speed_bar_miss"),
    ('[objective]\nspeed_bar_miss = 1.0\n' + GAIN + '[[case]]\nbar = 0.1\n', "bar: expected [rms, worst step]"),
    ('[objective]\nspeed_bar_miss = 1.0\n' + GAIN + '[[case]]\nbar = [0.1, 0.0]\n', "bar worst step"),
    (GAIN + '[[case]]\nname = "top"\nbar = [0.1, 0.2]\n', "case 'top' bar: a speed bar is set but"),
    ('[objective]\nbar_max = 0.1\n' + GAIN, "[objective] bar_max: a speed bar is set but"),
    ("", "at least one [[gain]]"),
    ('[[gain]]\nname = "controller.kk1"\nmin = 1.0\nmax = 2.0\n', "did you mean 'controller.k1'"),
    ('[[gain]]\nname = "robot.mass_torso"\nmin = 1.0\nmax = 2.0\n', "not a controller gain"),
    ('[[gain]]\nname = "controller.k1"\nmax = 2.0\n', "'min' is required"),
    ('[[gain]]\nname = "controller.k1"\nmin = 5.0\nmax = 2.0\n', "max must be above min"),
    ('[[gain]]\nname = "controller.k1"\nmin = 0.0\nmax = 2.0\nlog = true\n', "needs min > 0"),
    ('[[gain]]\nname = "controller.k1"\nmin = 1.0\nmax = 2.0\n', "init 115"),  # default outside box
    ('[[gain]]\nname = "controller.k_vf"\nmin = 0.5\nmax = 2.0\n', "min 0.5 is refused"),
    (GAIN + GAIN, "listed twice"),
    (GAIN + '[[case]]\nset = { "scenario.bogus" = 1 }\n', "scenario.bogus"),
    (GAIN + '[[case]]\nset = { "sim.timestep" = 0.002 }\n', "change the compiled model"),
    (GAIN + '[[case]]\nset = { "scenario.duration" = 3.0 }\n', "one duration per sweep"),
    (GAIN + '[[case]]\nrandom = { "scenario.push.time" = [2.0] }\n', "expected [low, high]"),
    (GAIN + '[[case]]\nset = { "scenario.target_speed" = 9.0 }\n', "target speed"),
    (GAIN + '[[case]]\nset = { "controller.k1" = 50.0 }\n', "a searched gain"),
    (GAIN + '[[case]]\nname = "a"\n[[case]]\nname = "a"\n', "case names must differ"),
    (GAIN + '[[case]]\nseeds = 0\n', "seeds"),
    ('[tune]\npopulation = 65536\n' + GAIN + '[[case]]\nseeds = 4\n', "walkers a generation"),
    ('base = "nope.toml"\n' + GAIN, "not found"),
    ("x = [", "invalid TOML"),
]


@pytest.mark.parametrize("text,needle", BAD, ids=[b[1][:30] for b in BAD])
def test_a_bad_spec_is_refused_naming_the_key(text, needle):
    with pytest.raises(TuneSpecError) as e:
        parse_tune_spec(text)
    assert needle in str(e.value), str(e.value)


def test_cli_refuses_a_bad_spec_with_exit_2_and_writes_nothing(tmp_path, capsys):
    p = tmp_path / "t.toml"
    p.write_text('[[gain]]\nname = "controller.k1"\nmin = 1\nmax = 2000\nlgo = true\n')
    rc = cli.main(["tune", str(p), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and "did you mean 'log'" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_dry_run_prints_the_walkers_per_generation(tmp_path, capsys):
    p = tmp_path / "t.toml"
    p.write_text(CPU.replace("seeds = 1", "seeds = 3"))
    assert cli.main(["tune", str(p), "--out", str(tmp_path / "o"), "--dry-run"]) == 0
    out = capsys.readouterr()
    assert out.out.strip() == "12"  # population 4 x 3 seeds
    # ... which the engine pads to 16 walkers: the same cost as a population of... 16 / 3 is no
    # whole population, so the note names the padding alone
    assert "12 walkers run as a batch of 16" in out.err and "population of" not in out.err
    p.write_text(CPU.replace("seeds = 1", "seeds = 2").replace("population = 4", "population = 5"))
    assert cli.main(["tune", str(p), "--out", str(tmp_path / "o"), "--dry-run"]) == 0
    assert "10 walkers run as a batch of 16: a population of 8 would cost the same" in capsys.readouterr().err


# ------------------------------------------------------------------------------- the box
def test_unit_box_maps_linear_and_log_gains_and_clips():
    s = spec()
    k1, fi = s.gains
    rng = np.random.default_rng(0)
    v = np.exp(rng.uniform(np.log(10.0), np.log(800.0), 50))
    u = np.array([k1.to_unit(x) for x in v])
    np.testing.assert_allclose(k1.from_unit(u), v, rtol=1e-12)
    np.testing.assert_allclose(np.log10(k1.from_unit(np.array([0.0, 0.5, 1.0]))),
                               [1.0, 0.5 * (1.0 + np.log10(800.0)), np.log10(800.0)], rtol=1e-12)
    np.testing.assert_allclose(fi.from_unit(np.array([0.0, 0.25, 1.0])), [20.0, 90.0, 300.0])
    np.testing.assert_allclose(fi.from_unit(np.array([-0.5, 1.7])), [20.0, 300.0])  # clipped
    vals, pen = tune.candidate_values(s, np.array([[0.5, 0.5], [1.5, -0.2], [0.0, 1.0]]))
    np.testing.assert_allclose(pen, [0.0, 0.25 + 0.04, 0.0])
    np.testing.assert_allclose(vals["controller.f_init"], [160.0, 20.0, 300.0])


# ------------------------------------------------------------------------------- objective
def _row(fell=False, t_fall=None, rms=0.05, mx=0.1, cot=0.3, diverged=False, t_div=None, yaw=0.02):
    return {"fell": fell, "t_fall": t_fall, "diverged": diverged, "t_diverged": t_div,
            "speed_err_rms": rms, "speed_err_max": mx, "cost_of_transport": cot, "pelvis_yaw_max": yaw}


def test_pelvis_yaw_term_ranks_a_twisting_gait_below_a_straight_one():
    """pelvis_yaw_max (rad) is a survivors' term like the others: off unless weighted; weighted,
    two candidates with the same speed errors rank by their walkers' mean largest pelvis yaw."""
    assert parse_tune_spec(GAIN).weights["pelvis_yaw_max"] == 0.0
    s = parse_tune_spec('[objective]\nspeed_err_rms = 1.0\npelvis_yaw_max = 0.5\n' + GAIN)
    s = dataclasses.replace(s, population=2, cases=(dataclasses.replace(s.cases[0], seeds=2),))
    rows = [_row(rms=0.01, yaw=0.4), _row(rms=0.01, yaw=0.5),  # twisting (the tuned sets at 0.8 m/s)
            _row(rms=0.01, yaw=0.01), _row(rms=0.01, yaw=0.03)]  # straight (paper.toml there)
    j = tune.objective(s, Results.from_rows(rows), np.ones(2, bool), np.zeros(2))["objective"]
    np.testing.assert_allclose(j, [0.01 + 0.5 * 0.45, 0.01 + 0.5 * 0.02], atol=1e-12)
    with pytest.raises(TuneSpecError, match="pelvis_yaw_max"):
        parse_tune_spec('[objective]\npelvis_yaw_max = 2.0\n' + GAIN)


def test_any_fall_ranks_below_any_walker_that_stays_up_then_time_then_speed():
    s = dataclasses.replace(spec(), population=5, weights={"speed_err_rms": 1.0, "speed_err_max": 0.5,
                                                          "cost_of_transport": 0.1})
    T = s.duration
    rows = [
        _row(rms=2.9, mx=5.0, cot=float("nan")),  # all up, terrible speed (clipped, still < 10)
        _row(rms=0.01, mx=0.02, cot=0.2),  # all up, good
        _row(fell=True, t_fall=0.99 * T, rms=0.0),  # fell at the very end
        _row(fell=True, t_fall=0.2 * T),  # fell early
        _row(diverged=True, t_div=0.5 * T, rms=float("nan")),  # diverged: a fall at t_diverged
    ]
    valid = np.array([True, True, True, True, True])
    o = tune.objective(s, Results.from_rows(rows), valid, np.zeros(5))
    j = o["objective"]
    assert list(np.argsort(j)) == [1, 0, 2, 4, 3]
    assert j[0] < tune.J_FALL <= j[2]
    assert math.isclose(j[1], 0.01 + 0.5 * 0.02 + 0.1 * 0.2, rel_tol=1e-12)
    assert math.isclose(j[3], tune.J_FALL + 10 * 0.8, rel_tol=1e-9)
    assert list(o["walkers_up"]) == [1, 1, 0, 0, 0]
    bad = tune.objective(s, Results.from_rows(rows), np.array([True, False, True, True, True]), np.zeros(5))["objective"]
    assert bad[1] == tune.J_INVALID and bad[1] > j.max()


def test_speed_bar_miss_is_a_soft_count_of_the_walkers_outside_the_bar():
    """Against a per-walker loop: 0 inside the bar, 1 at twice the bar or more on both metrics,
    linear in each metric's relative excess between; NaN (no steady steps) counts as outside."""
    rng = np.random.default_rng(4)
    rms, worst = rng.uniform(0, 0.06, 200), rng.uniform(0, 0.2, 200)
    want = []
    for r, m in zip(rms, worst):
        a = 0.0 if r <= 0.015 else min((r - 0.015) / 0.015, 1.0)
        b = 0.0 if m <= 0.05 else min((m - 0.05) / 0.05, 1.0)
        want.append((a + b) / 2)
    np.testing.assert_allclose(tune.speed_bar_miss(rms, worst, 0.015, 0.05), want, rtol=0, atol=1e-12)
    assert tune.speed_bar_miss(0.0149, 0.0499, 0.015, 0.05) == 0.0
    assert tune.speed_bar_miss(0.5, 3.0, 0.015, 0.05) == 1.0
    # in the objective: the spec's bar and weight, NaN metrics clipped to TERM_CLIP (a miss)
    s = parse_tune_spec('[objective]\nspeed_err_rms = 0.0\nspeed_bar_miss = 1.0\nbar_rms = 0.02\n'
                        'bar_max = 0.04\n' + GAIN)
    assert s.bar == (0.02, 0.04) and s.weights["speed_bar_miss"] == 1.0
    s = dataclasses.replace(s, population=3, cases=(dataclasses.replace(s.cases[0], seeds=2),))
    rows = [_row(rms=0.01, mx=0.03), _row(rms=0.01, mx=0.03),  # both inside: 0
            _row(rms=0.03, mx=0.06), _row(rms=0.01, mx=0.03),  # one at (0.5 + 0.5) / 2, one 0
            _row(rms=float("nan"), mx=float("nan")), _row(rms=0.5, mx=1.0)]  # both out: 1
    j = tune.objective(s, Results.from_rows(rows), np.ones(3, bool), np.zeros(3))["objective"]
    np.testing.assert_allclose(j, [0.0, 0.25, 1.0], atol=1e-12)
    assert parse_tune_spec(GAIN).weights["speed_bar_miss"] == 0.0  # off unless asked for


def test_a_case_may_set_its_own_speed_bar():
    """``bar = [rms, worst]`` in a [[case]] replaces the spec's bar for that case's walkers only
    (walker order: case by case, seeds within), e.g. a looser bar for the top of the range."""
    s = parse_tune_spec('[objective]\nspeed_err_rms = 0.0\nspeed_bar_miss = 1.0\n' + GAIN
                        + '[[case]]\nname = "slow"\nseeds = 2\n'
                        + '[[case]]\nname = "fast"\nseeds = 1\nbar = [0.1, 0.2]\n')
    rms, mx = s.walker_bars()
    np.testing.assert_array_equal(rms, [0.015, 0.015, 0.1])
    np.testing.assert_array_equal(mx, [0.05, 0.05, 0.2])
    s = dataclasses.replace(s, population=2)
    # the same walker (RMS 3 %, worst 15 %) misses the spec's bar fully and the fast case's not at all
    rows = [_row(rms=0.01, mx=0.03), _row(rms=0.01, mx=0.03), _row(rms=0.03, mx=0.15),
            _row(rms=0.03, mx=0.15), _row(rms=0.01, mx=0.03), _row(rms=0.01, mx=0.03)]
    j = tune.objective(s, Results.from_rows(rows), np.ones(2, bool), np.zeros(2))["objective"]
    np.testing.assert_allclose(j, [0.0, 1.0 / 3.0], atol=1e-12)


def test_speed_with_falls_scores_the_walkers_that_stand_in_a_candidate_that_lost_one():
    """``speed_with_falls`` = w: a candidate that lost a walker gets J = 10 + 10 lost + w x (its
    survivors' weighted terms, averaged over the walkers that stayed up, a per-walker loop here);
    off (0, the default) it is exactly the time-only stage; any fall still ranks below any
    candidate whose walkers all stand, and never reaches J_INVALID."""
    base = parse_tune_spec('[objective]\nspeed_err_rms = 1.0\nspeed_bar_miss = 1.0\n' + GAIN)
    assert base.weights["speed_with_falls"] == 0.0
    on = parse_tune_spec('[objective]\nspeed_err_rms = 1.0\nspeed_bar_miss = 1.0\nspeed_with_falls = 2.0\n' + GAIN)
    T = base.duration
    rows = [_row(rms=0.2, mx=0.4), _row(rms=0.2, mx=0.4), _row(fell=True, t_fall=0.5 * T),  # up ones far off
            _row(rms=0.01, mx=0.02), _row(rms=0.01, mx=0.02), _row(fell=True, t_fall=0.5 * T),  # up ones on target
            _row(rms=0.3, mx=0.5), _row(rms=0.3, mx=0.5), _row(rms=0.3, mx=0.5),  # all up, far off
            _row(fell=True, t_fall=0.1 * T), _row(rms=9.0, mx=9.0), _row(rms=9.0, mx=9.0)]  # clipped terms
    res = Results.from_rows(rows)
    j = {}
    for name, sp in (("off", base), ("on", on)):
        sp = dataclasses.replace(sp, population=4, cases=(dataclasses.replace(sp.cases[0], seeds=3),))
        j[name] = tune.objective(sp, res, np.ones(4, bool), np.zeros(4))["objective"]
    lost = np.array([0.5, 0.5, 0.0, 0.9]) / 3
    np.testing.assert_array_equal(j["off"][[0, 1, 3]], tune.J_FALL + 10 * lost[[0, 1, 3]])
    for c, w_rows in ((0, rows[0:2]), (1, rows[3:5])):
        want = 0.0
        for r in w_rows:  # the survivors' terms, walker by walker
            miss = 0.5 * min(max(r["speed_err_rms"] / 0.015 - 1, 0), 1) + 0.5 * min(max(r["speed_err_max"] / 0.05 - 1, 0), 1)
            want += (r["speed_err_rms"] + miss) / len(w_rows)
        assert math.isclose(j["on"][c], tune.J_FALL + 10 * lost[c] + 2.0 * want, rel_tol=1e-9)
    assert j["on"][1] < j["on"][0]  # the same falls: the one whose survivors track wins
    assert j["on"][2] == j["off"][2] < tune.J_FALL < min(j["on"][[0, 1, 3]])
    assert math.isclose(j["on"][3], tune.J_FALL + 10 * lost[3] + 4.9, rel_tol=1e-9) and j["on"][3] < tune.J_INVALID
    with pytest.raises(TuneSpecError, match="speed_with_falls"):
        parse_tune_spec('[objective]\nspeed_with_falls = -1\n' + GAIN)


def test_bar_miss_as_fall_ranks_a_walker_off_its_speed_bar_with_the_falls():
    """``bar_miss_as_fall`` = m: a walker that stands but misses its speed bar counts as lost m x
    its soft miss of the scenario (a per-walker loop here), a fallen one keeps its fall time; so a
    candidate that keeps every walker up by leaving the bar ranks below one whose walkers all
    stand within it, and beside the ones that lose walkers. Off (0, the default) nothing changes."""
    txt = '[objective]\nspeed_err_rms = 1.0\nspeed_bar_miss = 1.0\nspeed_with_falls = 1.0\n'
    base = parse_tune_spec(txt + GAIN)
    assert base.weights["bar_miss_as_fall"] == 0.0
    on = parse_tune_spec(txt + 'bar_miss_as_fall = 0.5\n' + GAIN)
    T = base.duration
    rows = [_row(rms=0.01, mx=0.02), _row(rms=0.01, mx=0.03), _row(rms=0.012, mx=0.04),  # all within the bar
            _row(rms=0.02, mx=0.06), _row(rms=0.5, mx=0.9), _row(rms=0.01, mx=0.02),  # two up off the bar
            _row(fell=True, t_fall=0.8 * T), _row(rms=0.01, mx=0.02), _row(rms=0.01, mx=0.02)]  # one late fall
    res = Results.from_rows(rows)
    j, parts = {}, {}
    for name, sp in (("off", base), ("on", on)):
        sp = dataclasses.replace(sp, population=3, cases=(dataclasses.replace(sp.cases[0], seeds=3),))
        parts[name] = tune.objective(sp, res, np.ones(3, bool), np.zeros(3))
        j[name] = parts[name]["objective"]
    np.testing.assert_array_equal(j["on"][0], j["off"][0])  # within the bar: unchanged, < J_FALL
    assert j["off"][1] < tune.J_FALL < j["on"][1]  # off: all up; on: ranked with the falls
    for c in range(3):  # the lost shares, walker by walker
        want_lost, surv, n_up = 0.0, 0.0, 0
        for r in rows[3 * c:3 * c + 3]:
            if r["fell"]:
                want_lost += (1 - r["t_fall"] / T) / 3
                continue
            miss = 0.5 * min(max(r["speed_err_rms"] / 0.015 - 1, 0), 1) + 0.5 * min(max(r["speed_err_max"] / 0.05 - 1, 0), 1)
            want_lost += min(0.5 * miss, 1.0) / 3
            if miss == 0:
                surv += r["speed_err_rms"] + miss
                n_up += 1
        if want_lost > 0:
            assert math.isclose(j["on"][c], tune.J_FALL + 10 * want_lost + surv / max(n_up, 1), rel_tol=1e-9), c
    assert list(parts["on"]["walkers_up"]) == [3, 3, 2]  # the physical count: walkers that stand
    assert j["on"][0] < j["on"][1] and j["on"][0] < j["on"][2]
    with pytest.raises(TuneSpecError, match="bar_miss_as_fall"):
        parse_tune_spec('[objective]\nbar_miss_as_fall = 2\n' + GAIN)


def test_walker_lost_counts_the_earlier_of_fall_and_divergence():
    lost = tune.walker_lost(Results.from_rows([_row(), _row(fell=True, t_fall=1.0),
                                                _row(fell=True, t_fall=1.5, diverged=True, t_div=0.5)]), 2.0)
    np.testing.assert_allclose(lost, [0.0, 0.5, 0.75])


# ------------------------------------------------------------------------------- the batch
def test_generation_params_equal_configs_built_the_sweeps_way(engine):
    """Candidate-major walkers; each candidate's gains and each case's settings and seeds as
    apply_values + params_from_config would give them (the sweep's path)."""
    text = CPU.replace('[[case]]\nname = "v069"\nseeds = 1\n',
                       '[[case]]\nname = "slow"\nseeds = 1\nset = { "scenario.target_speed" = 0.5 }\n'
                       '[[case]]\nname = "pushed"\nseeds = 2\nrandom = { "scenario.push.time" = [1.0, 1.5] }\n'
                       'set = { "scenario.push.magnitude" = 60.0, "scenario.push.angle" = 90.0 }\n')
    text = text.replace("[tune]\n", "[tune]\nresample = true\n")
    s = parse_tune_spec(text)
    assert s.walkers_per_candidate == 3 and s.batch == 12
    u = np.random.default_rng(3).uniform(0, 1, (4, 2))
    vals, _ = tune.candidate_values(s, u)
    for g in (0, 2):
        walkers = tune.generation_walkers(s, g)
        got = tune.batch_params(engine, s, walkers, vals)
        pushes = [cfg.scenario.push.time for _, cfg in walkers[1:]]
        assert all(1.0 <= t <= 1.5 for t in pushes) and pushes[0] != pushes[1]
        for p in range(4):
            for w, (ci, _) in enumerate(walkers):
                cfg = sweep.apply_values(s.cases[ci].cfg, {
                    "controller.k1": float(vals["controller.k1"][p]),
                    "controller.f_init": float(vals["controller.f_init"][p]),
                    "scenario.seed": s.base.scenario.seed + g * 3 + w,
                    **({"scenario.push.time": pushes[w - 1]} if ci == 1 else {})})
                ref = engine.params_from_config(cfg, 0)
                mine = jax_index(got, p * 3 + w)
                for a, b in zip(_leaves(ref), _leaves(mine)):
                    np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-6)
    w0, w2 = tune.generation_walkers(s, 0), tune.generation_walkers(s, 2)
    assert [c.scenario.seed for _, c in w0] != [c.scenario.seed for _, c in w2]  # resample: new seeds


def jax_index(tree, i):
    import jax

    return jax.tree.map(lambda x: x[i], tree)


def _leaves(tree):
    import jax

    return jax.tree.leaves(tree)


def test_state_file_round_trips_exactly(tmp_path):
    import jax

    s = spec()
    es, params = tune.make_es(s)
    key = jax.random.PRNGKey(5)
    st = es.init(key, jax.numpy.full(2, 0.3), params)
    pop, st = es.ask(key, st, params)
    st, _ = es.tell(key, pop, jax.numpy.arange(4.0), st, params)
    tune.save_state(tmp_path / "s.npz", st, key, 7, {"u": np.array([0.1, 0.2]), "objective": 1.5,
                                                      "generation": 3})
    st2, key2, g, best = tune.load_state(tmp_path / "s.npz", es.init(key, jax.numpy.zeros(2), params))
    for a, b in zip(jax.tree.leaves(st), jax.tree.leaves(st2)):
        assert np.array_equal(np.asarray(a), np.asarray(b))
    assert np.array_equal(key, key2) and g == 7 and best["generation"] == 3
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp file left


# ------------------------------------------------------------------------------- the loop
@pytest.fixture(scope="module")
def tuned(engine, tmp_path_factory):
    out = tmp_path_factory.mktemp("tune") / "full"
    res = tune.run_tune(spec(), out, engine=engine)
    return out, res


def test_a_cpu_tune_improves_on_generation_0_and_writes_its_results(tuned):
    out, res = tuned
    h = tune.read_history(out)
    assert [r["generation"] for r in h] == [0, 1, 2] and res.generations_run == [0, 1, 2]
    assert h[-1]["best_so_far"] < h[0]["best"]  # better than the best of generation 0
    assert all(h[i + 1]["best_so_far"] <= h[i]["best_so_far"] for i in range(2))
    # the best so far is the best evaluated objective over all rows
    objs = [pq.read_table(out / "generations" / f"gen-{g:05d}.parquet").column("objective").to_pylist()
            for g in range(3)]
    assert math.isclose(min(min(o) for o in objs), h[-1]["best_so_far"], rel_tol=1e-12)
    # the start gains on population draws, copy 0 on generation 0's walkers
    bl = pq.read_table(out / "baseline.parquet").to_pydict()
    g0 = pq.read_table(out / "generations" / "gen-00000.parquet").to_pydict()
    assert len(bl["seed"]) == 4 and set(bl["controller.k1"]) == {12.0} and set(bl["controller.f_init"]) == {40.0}
    assert bl["seed"][0] == g0["seed"][0] and bl["candidate"] == [0, 1, 2, 3]
    t0 = pq.read_table(out / "generations" / "gen-00000.parquet")
    assert t0.num_rows == 4 and {"controller.k1", "objective", "fell", "speed_err_rms"} <= set(t0.column_names)
    # the tuned config loads and holds the best gains
    from mjx_walk import config

    cfg = config.load(str(out / "tuned.toml"))
    assert math.isclose(cfg.controller.k1, res.best["values"]["controller.k1"], rel_tol=1e-12)
    assert math.isclose(cfg.controller.f_init, res.best["values"]["controller.f_init"], rel_tol=1e-12)


def test_killed_then_resumed_tune_ends_bitwise_where_the_uninterrupted_one_does(tuned, engine, tmp_path):
    out_full, _ = tuned
    out = tmp_path / "killed"

    def kill(g, row):
        if g == 1:
            raise KeyboardInterrupt  # between generations 1 and 2: generation 2 never starts

    with pytest.raises(KeyboardInterrupt):
        tune.run_tune(spec(), out, engine=engine, on_generation=kill)
    assert [r["generation"] for r in tune.read_history(out)] == [0, 1]
    res = tune.run_tune(spec(), out, resume=True, engine=engine)
    assert res.generations_run == [2]
    a, b = np.load(out_full / "state.npz"), np.load(out / "state.npz")
    assert sorted(a.files) == sorted(b.files)
    for k in a.files:
        assert np.array_equal(a[k], b[k]), k
    for g in range(3):
        ta = pq.read_table(out_full / "generations" / f"gen-{g:05d}.parquet")
        tb = pq.read_table(out / "generations" / f"gen-{g:05d}.parquet")
        assert ta.equals(tb), g
    assert (out / "tuned.toml").read_text() == (out_full / "tuned.toml").read_text().replace(
        str(out_full), str(out))


def test_a_tune_dir_refuses_a_fresh_start_another_spec_and_an_empty_resume(tuned, engine, tmp_path):
    out, _ = tuned
    with pytest.raises(tune.TuneError, match="already holds a tune"):
        tune.run_tune(spec(), out, engine=engine)
    other = parse_tune_spec(CPU.replace("seed = 1\n", "seed = 2\n", 1))
    with pytest.raises(tune.TuneError, match="another tune"):
        tune.run_tune(other, out, resume=True, engine=engine)
    with pytest.raises(tune.TuneError, match="nothing to resume"):
        tune.run_tune(spec(), tmp_path / "empty", resume=True, engine=engine)


def test_ctrl_c_draws_the_objective_of_the_finished_generations(tmp_path, monkeypatch, capsys):
    """Interrupted, ``mjx-walk tune`` still draws objective.png from the history on disk."""
    import shutil
    from pathlib import Path

    p = tmp_path / "t.toml"
    p.write_text(CPU)
    out = tmp_path / "o"
    hist = Path(__file__).resolve().parents[1] / "docs" / "results" / "tune_robust_cpu_history.csv"

    def interrupted(spec, out_dir, **kw):
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        shutil.copy(hist, Path(out_dir) / "history.csv")  # two finished generations, say
        raise KeyboardInterrupt

    monkeypatch.setattr(tune, "run_tune", interrupted)
    assert cli.main(["tune", str(p), "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and "objective.png drawn" in err and "--resume" in err
    assert (out / "objective.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_set_overrides_reach_every_case_and_the_digest(tmp_path, capsys):
    """``--set`` lands in the base config (so in every case's config and in the digest a resume
    compares); a misspelt key is refused naming it."""
    plain, warp = spec(), parse_tune_spec(CPU, overrides=("sim.impl=warp", "controller.k2=7.5"))
    assert plain.base.sim.impl != "warp" and warp.base.sim.impl == "warp"
    assert all(c.cfg.sim.impl == "warp" and c.cfg.controller.k2 == 7.5 for c in warp.cases)
    assert warp.overrides == ("sim.impl=warp", "controller.k2=7.5")
    assert warp.digest() != plain.digest()
    assert parse_tune_spec(CPU, overrides=("sim.impl=warp", "controller.k2=7.5")).digest() == warp.digest()
    with pytest.raises(TuneSpecError, match="--set.*sim.imp'.*did you mean 'sim.impl'"):
        parse_tune_spec(CPU, overrides=("sim.imp=warp",))
    p = tmp_path / "t.toml"
    p.write_text(CPU)
    assert cli.main(["tune", str(p), "--out", str(tmp_path / "o"), "--dry-run",
                     "--set", "sim.imp=1"]) == 2
    assert "did you mean 'sim.impl'" in capsys.readouterr().err


def test_resume_command_repeats_the_set_overrides(tmp_path):
    import argparse

    from mjx_walk import tune_cli

    a = argparse.Namespace(spec="t.toml", out="o", generations=None, devices=None,
                           set=['sim.impl="warp"'])
    assert tune_cli._resume_cmd(a) == "mjx-walk tune t.toml --out o --resume --set 'sim.impl=\"warp\"'"


def test_no_matplotlib_leaves_the_tune_and_says_why(tmp_path, monkeypatch, capsys):
    """On a host without matplotlib (the GPU machine) the finished tune is kept; the plot is skipped
    with a note instead of a traceback."""
    import builtins
    import shutil
    from pathlib import Path

    from mjx_walk import tune_cli

    hist = Path(__file__).resolve().parents[1] / "docs" / "results" / "tune_robust_cpu_history.csv"
    shutil.copy(hist, tmp_path / "history.csv")
    real_import = builtins.__import__

    def no_mpl(name, *args, **kw):
        if name == "matplotlib" or name.startswith("matplotlib."):
            raise ImportError("No module named 'matplotlib'")
        return real_import(name, *args, **kw)

    monkeypatch.setattr(builtins, "__import__", no_mpl)
    tune_cli._plot(tmp_path, "cpu")
    assert "objective.png not drawn" in capsys.readouterr().err
    assert not (tmp_path / "objective.png").exists()


def test_objective_plot_of_a_tune_where_every_candidate_fell_lays_out(tmp_path, monkeypatch):
    """Every objective above J_FALL (a case no candidate survives): the dotted line and its note
    stay inside the axes and the axes fill the figure (the note used to sit below the axes at
    0.8 J_FALL, which squashed the plot into its top third)."""
    import matplotlib.pyplot as plt

    from mjx_walk import tune_cli
    from mjx_walk.tune import J_FALL

    figs = []
    monkeypatch.setattr(plt, "close", lambda fig=None: figs.append(fig))
    hist = [{"generation": g, "median": 12.5 - 0.1 * g, "best": 10.45 - 0.01 * g,
             "best_so_far": 10.45 - 0.01 * g} for g in range(20)]
    tune_cli.plot_history(hist, tmp_path / "o.png", "all fell", {"objective_draw0": 11.8})
    assert (tmp_path / "o.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    fig = figs[-1]
    ax = fig.axes[0]
    lo, hi = ax.get_ylim()
    assert lo <= J_FALL <= hi
    r = fig.canvas.get_renderer()
    box = ax.get_window_extent(r)
    assert box.height > 0.6 * fig.bbox.height  # the axes are not squashed
    for t in ax.texts:
        e = t.get_window_extent(r)
        assert box.y0 <= e.y0 and e.y1 <= box.y1, t.get_text()


def test_a_resume_survives_a_field_the_code_gained_at_its_default_only():
    """resume_mismatch: the same digest resumes; so does a manifest recorded before a controller
    field existed (its base_fields lack it) while the field is at its default; a recorded field
    that changed, a new field set away from its default, another spec text, or a manifest without
    base_fields (then only the digest can tell) are refused, naming the difference."""
    sp = spec()
    fields = sp.base_fields()
    assert fields["controller.k2"] == sp.base.controller.k2 and "controller.swing_reach" in fields
    assert sp.resume_mismatch({"digest": sp.digest()}) is None
    older = {k: v for k, v in fields.items() if k != "controller.swing_reach"}
    man = {"digest": "0123456789abcdef", "spec": sp.text, "base_fields": older}
    assert sp.resume_mismatch(man) is None
    why = sp.resume_mismatch({**man, "base_fields": {**older, "controller.k2": fields["controller.k2"] + 1.0}})
    assert why and "controller.k2" in why
    set_new = parse_tune_spec(CPU, overrides=("controller.swing_reach=0.3",))
    why = set_new.resume_mismatch(man)
    assert why and "controller.swing_reach (new, 0.3" in why
    assert "text differs" in sp.resume_mismatch({**man, "spec": sp.text + "\n# edited"})
    assert "does not record" in sp.resume_mismatch({"digest": "0123456789abcdef", "spec": sp.text})
