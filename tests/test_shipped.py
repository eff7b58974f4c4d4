"""Every shipped config loads and every shipped sweep spec expands (no compilation)."""

from pathlib import Path

import pytest

from mjx_walk import config, sweep

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("path", sorted((ROOT / "configs").glob("*.toml")), ids=lambda p: p.name)
def test_config_loads(path):
    cfg = config.load(str(path))
    assert cfg.sim.substeps >= 1 and cfg.scenario.duration > 0


SPECS = sorted((ROOT / "sweeps").glob("*.toml"))


@pytest.mark.parametrize("path", [p for p in SPECS if not p.name.startswith("tune_")], ids=lambda p: p.name)
def test_sweep_spec_expands(path):
    spec = sweep.load_spec(path)
    assert spec.n_walkers >= 1
    assert spec.axis_names


@pytest.mark.parametrize("path", [p for p in SPECS if p.name.startswith("tune_")], ids=lambda p: p.name)
def test_tune_spec_parses(path):
    from mjx_walk import tune

    spec = tune.load_tune_spec(path)
    assert spec.batch >= 2 and spec.gains
    # every case's first generation is a valid set of walkers
    assert len(tune.generation_walkers(spec, 0)) == spec.walkers_per_candidate


def test_a_tune_spec_given_to_sweep_and_a_sweep_spec_given_to_tune_say_so():
    from mjx_walk import tune

    with pytest.raises(sweep.SpecError, match="mjx-walk tune"):
        sweep.load_spec(ROOT / "sweeps/tune_speed_range_cpu.toml")
    with pytest.raises(tune.TuneSpecError, match="mjx-walk sweep"):
        tune.load_tune_spec(ROOT / "sweeps/smoke.toml")


def test_paper_2ms_is_the_paper_scenario_on_a_2ms_step():
    a, b = config.load(str(ROOT / "configs/paper.toml")), config.load(str(ROOT / "configs/paper_2ms.toml"))
    assert b.sim.timestep == pytest.approx(2 * a.sim.timestep)
    for key in ("duration", "speed_profile", "steady_start", "walkers"):  # the same scenario ...
        assert getattr(b.scenario, key) == getattr(a.scenario, key), key
    assert b.controller == a.controller  # ... run by the same paper-faithful controller
    legacy = config.load(str(ROOT / "configs/paper_legacy_2ms.toml"))
    assert legacy.sim.timestep == b.sim.timestep
    assert legacy.controller.flat_foot == 1.0  # the pre-audit controller (paper_legacy.toml) on 2 ms


def test_paper_kick_is_paper_toml_with_the_kick_start_of_before():
    """configs/paper_kick.toml: paper.toml's walk started by the 0.69 m/s kick, no hand, the STAND
    settings of before 2026-12-18; nothing else differs (the historical sweeps use it as base)."""
    from mjx_walk import configio

    a = configio.to_dict(config.load(str(ROOT / "configs/paper.toml")))
    b = configio.to_dict(config.load(str(ROOT / "configs/paper_kick.toml")))
    assert a["scenario"]["start"] == "stand" and a["scenario"]["hand"]["release"] > 0
    assert b["scenario"]["start"] == "kick" and b["scenario"]["init_speed"] == 0.69
    assert b["scenario"]["hand"]["release"] < 0
    assert b["controller"]["stand_hold_kp"] == 0.0 and b["controller"]["start_push_sweep"] == 0.0
    # the kick start's foot, f(0), arms and landing width of before 2026-12-18
    old = {"rocker_offset": 0.0, "f_init": 150.0, "arm_swing": 0.5, "kp_arm": 40.0, "step_width": 0.03}
    new = {"rocker_offset": 0.04, "f_init": 60.0, "arm_swing": 1.5, "kp_arm": 120.0, "step_width": 0.055}
    assert {k: b["controller"][k] for k in old} == old and {k: a["controller"][k] for k in new} == new
    for part in (a, b):
        part["scenario"].pop("hand")
        part["scenario"].pop("start")
        for k in ("stand_hold_kp", "start_push_sweep", *old):
            part["controller"].pop(k)
    assert a == b


def _switches():
    """Controller fields params.py marks "switch (not the paper's)", read from its source."""
    import re

    src = (ROOT / "mjx_walk" / "control" / "params.py").read_text()
    return re.findall(r"^\s+(\w+): float = [^#]*# switch \(not the paper's\)", src, re.M)


@pytest.mark.parametrize("path", ["paper.toml", "paper_2ms.toml", "tuned_range_gpu.toml"])
def test_every_departure_switch_is_off_in_the_paper_configs(path):
    """Faithful first: each switch is 0 in the paper's configs (and in the tuned set, which is
    paper-faithful); a new switch is caught by its params.py comment."""
    names = _switches()
    assert {"flat_foot", "step_speed_apex", "land_from_com", "lip_push"} <= set(names)
    ctrl = config.load(str(ROOT / "configs" / path)).controller
    on = {n: getattr(ctrl, n) for n in names if getattr(ctrl, n) != 0.0}
    assert not on, f"{path}: departures on: {on}"


def test_tuned_range_top_lean_short_lowers_only_the_step_ceiling_and_only_near_the_top():
    """configs/tuned_range_top_lean_short.toml: tuned_range_top_lean with step_length_max alone
    lowered, to a ceiling the step-length law (swing.step_length) reaches only above 0.95 m/s, so
    the walk below that average speed is tuned_range_top_lean's (and tuned_range_top's)."""
    import numpy as np

    from mjx_walk import configio
    from mjx_walk.control import swing

    a = configio.to_dict(config.load(str(ROOT / "configs/tuned_range_top_lean.toml")))
    b = configio.to_dict(config.load(str(ROOT / "configs/tuned_range_top_lean_short.toml")))
    ca, cb = a["controller"], b["controller"]
    assert cb["step_length_max"] < ca["step_length_max"]
    ca.pop("step_length_max"), cb.pop("step_length_max")
    assert a == b
    c = config.load(str(ROOT / "configs/tuned_range_top_lean_short.toml")).controller
    v = np.linspace(0.0, 1.3, 131)  # average speed, m/s
    law = lambda l_max: np.asarray(swing.step_length(v, c.step_length0, c.step_length_gain, l_max))
    same = law(c.step_length_max) == law(10.0)  # where the ceiling does not bind
    assert same[v <= 0.95].all() and not same[v >= 1.0].any()


def test_tuned_range_lip_sets_differ_from_tuned_range_top_lean_in_their_switches_only():
    """configs/tuned_range_top_lip.toml is tuned_range_top_lean with lip_push on (a switch), and
    configs/tuned_range_lip.toml that with more lean above lean_speed0; every other value equal,
    and the lean the same below lean_speed0 (posture.torso_lean)."""
    import numpy as np

    from mjx_walk import configio
    from mjx_walk.control import posture

    base, top_lip, lip = (configio.to_dict(config.load(str(ROOT / f"configs/{n}.toml")))
                          for n in ("tuned_range_top_lean", "tuned_range_top_lip", "tuned_range_lip"))
    assert base["controller"]["lip_push"] == 0.0 and top_lip["controller"]["lip_push"] == 1.0
    assert lip["controller"]["lean_per_speed"] > top_lip["controller"]["lean_per_speed"]
    c = config.load(str(ROOT / "configs/tuned_range_lip.toml")).controller
    v = np.linspace(0.3, 1.3, 101)
    lean = lambda k: np.asarray(posture.torso_lean(v, c.torso_pitch, k, c.lean_speed0))
    below = v <= c.lean_speed0
    k_top = top_lip["controller"]["lean_per_speed"]
    assert (lean(c.lean_per_speed)[below] == lean(k_top)[below]).all()
    assert (lean(c.lean_per_speed)[~below] > lean(k_top)[~below]).all()
    top_lip["controller"]["lip_push"] = 0.0
    lip["controller"]["lip_push"] = 0.0
    lip["controller"]["lean_per_speed"] = top_lip["controller"]["lean_per_speed"]
    assert base == top_lip == lip


def test_tuned_range_grip_is_tuned_range_lip_with_the_friction_estimate_only():
    """configs/tuned_range_grip.toml is tuned_range_lip with mu_adapt on (a switch) over the
    k_yaw_slip cap that tuned_range_lip already has, and that switch's floor; every other value equal."""
    from mjx_walk import configio

    lip, grip = (configio.to_dict(config.load(str(ROOT / f"configs/{n}.toml")))
                 for n in ("tuned_range_lip", "tuned_range_grip"))
    assert lip["controller"]["mu_adapt"] == 0.0 and grip["controller"]["mu_adapt"] > 0.0
    assert grip["controller"]["k_yaw_slip"] > 0.0, "the estimate acts through the k_yaw_slip cap"
    assert grip["controller"]["mu_min_share"] > lip["controller"]["mu_min_share"]
    grip["controller"]["mu_adapt"] = 0.0
    grip["controller"]["mu_min_share"] = lip["controller"]["mu_min_share"]  # acts only while mu_adapt > 0
    grip["controller"]["mu_skip_steps"] = lip["controller"]["mu_skip_steps"]  # the same
    assert lip == grip


def test_tuned_range_wide_is_tuned_range_grip_with_the_push_floor_only():
    """configs/tuned_range_wide.toml is tuned_range_grip with f_min (a switch, the push floor) on;
    every other value equal."""
    from mjx_walk import configio

    grip, wide = (configio.to_dict(config.load(str(ROOT / f"configs/{n}.toml")))
                  for n in ("tuned_range_grip", "tuned_range_wide"))
    assert grip["controller"]["f_min"] == 0.0 and wide["controller"]["f_min"] > 0.0
    wide["controller"]["f_min"] = 0.0
    assert grip == wide


def test_tuned_range_up_is_tuned_range_wide_with_the_higher_turn_threshold_only():
    """configs/tuned_range_up.toml is tuned_range_wide with mu_adapt's yaw_slip_turn raised (the
    uphill's steady foot turns stay under it); every other value equal."""
    from mjx_walk import configio

    wide, up = (configio.to_dict(config.load(str(ROOT / f"configs/{n}.toml")))
                for n in ("tuned_range_wide", "tuned_range_up"))
    assert up["controller"]["yaw_slip_turn"] > wide["controller"]["yaw_slip_turn"]
    up["controller"]["yaw_slip_turn"] = wide["controller"]["yaw_slip_turn"]
    assert wide == up


def test_tuned_range_up_cross_is_tuned_range_up_with_tuned_range_crosss_crossing_switches():
    """configs/tuned_range_up_cross.toml is tuned_range_up with tuned_range_cross's crossing step
    and uncrossing swing (step_width_min, swing_width_min, uncross_behind at its values), that
    swing started only for a sole across the stance sole (uncross_width 0); every other value equal."""
    from mjx_walk import configio

    up, cross, upc = (configio.to_dict(config.load(str(ROOT / f"configs/{n}.toml")))
                      for n in ("tuned_range_up", "tuned_range_cross", "tuned_range_up_cross"))
    keys = ("step_width_min", "swing_width_min", "uncross_behind")
    for k in keys:
        assert upc["controller"][k] == cross["controller"][k] != up["controller"][k], k
        upc["controller"][k] = up["controller"][k]
    assert cross["controller"]["uncross_width"] == up["controller"]["uncross_width"] == 1.0
    assert upc["controller"]["uncross_width"] == 0.0
    upc["controller"]["uncross_width"] = up["controller"]["uncross_width"]
    assert up == upc


def test_tuned_range_up_reach_is_tuned_range_up_cross_with_tuned_range_reachs_swing_reach():
    """configs/tuned_range_up_reach.toml is tuned_range_up_cross with tuned_range_reach's swing
    that reaches for the floor (swing_reach at its value); every other value equal."""
    from mjx_walk import configio

    upc, reach, upr = (configio.to_dict(config.load(str(ROOT / f"configs/{n}.toml")))
                       for n in ("tuned_range_up_cross", "tuned_range_reach", "tuned_range_up_reach"))
    assert upr["controller"]["swing_reach"] == reach["controller"]["swing_reach"] > 0.0
    assert upc["controller"]["swing_reach"] == 0.0
    upr["controller"]["swing_reach"] = 0.0
    assert upc == upr


def _assert_tuned_gains_only(spec_name, start_name, best_name):
    """The config ``best_name`` (a tune's best) is ``start_name`` but for the gains of the tune spec
    ``spec_name``, each moved and within the spec's [min, max]; returns the spec."""
    from mjx_walk import configio, tune

    spec = tune.load_tune_spec(ROOT / f"sweeps/{spec_name}.toml")
    start, best = (configio.to_dict(config.load(str(ROOT / f"configs/{n}.toml")))
                   for n in (start_name, best_name))
    for g in spec.gains:
        section, key = g.name.split(".")
        assert g.lo <= best[section][key] <= g.hi, g.name
        assert best[section][key] != start[section][key], g.name
        best[section][key] = start[section][key]
    assert best == start
    return spec


def test_tuned_push_bar_differs_from_its_start_in_the_tuned_gains_only_each_within_its_range():
    """configs/tuned_push_bar.toml (a tune's best) is tuned_range_up_cross, the base of
    sweeps/tune_push_bar.toml, but for that spec's gains, each within the spec's [min, max]."""
    _assert_tuned_gains_only("tune_push_bar", "tuned_range_up_cross", "tuned_push_bar")


def test_tuned_push_bar_clear_is_tuned_push_bar_with_a_higher_arch_and_more_lean_only():
    """configs/tuned_push_bar_clear.toml is tuned_push_bar with swing_height raised (legs longer
    than the model) and lean_per_speed raised (acts above lean_speed0 only); every other value equal."""
    from mjx_walk import configio

    pb, clear = (configio.to_dict(config.load(str(ROOT / f"configs/{n}.toml")))
                 for n in ("tuned_push_bar", "tuned_push_bar_clear"))
    assert clear["controller"]["swing_height"] > pb["controller"]["swing_height"]
    assert clear["controller"]["lean_per_speed"] > pb["controller"]["lean_per_speed"] > 0.0
    assert clear["controller"]["lean_speed0"] == pb["controller"]["lean_speed0"] == 1.0
    for k in ("swing_height", "lean_per_speed"):
        clear["controller"][k] = pb["controller"][k]
    assert clear == pb


def test_tuned_push_bar_width_is_tuned_push_bar_clear_with_the_step_narrowed_above_1_m_s_only():
    """configs/tuned_push_bar_width.toml is tuned_push_bar_clear with width_per_speed on from
    width_speed0 = 1.0 m/s (the step width up_cross holds 1.2 m/s with at 1.2, the set's own at and
    below 1.0); every other value equal."""
    from mjx_walk import configio
    from mjx_walk.control import swing
    from mjx_walk.control.params import to_params

    clear, width = (configio.to_dict(config.load(str(ROOT / f"configs/{n}.toml")))
                    for n in ("tuned_push_bar_clear", "tuned_push_bar_width"))
    up_cross = configio.to_dict(config.load(str(ROOT / "configs/tuned_range_up_cross.toml")))
    p = to_params(config.load(str(ROOT / "configs/tuned_push_bar_width.toml")).controller)
    assert float(swing.step_width_at(p, 1.0)) == float(p.step_width)
    assert float(swing.step_width_at(p, 1.2)) == pytest.approx(up_cross["controller"]["step_width"], abs=3e-4)
    assert clear["controller"]["width_per_speed"] == 0.0 < width["controller"]["width_per_speed"]
    for k in ("width_per_speed", "width_speed0"):
        width["controller"][k] = clear["controller"][k]
    assert width == clear


def test_tuned_push_bar_lean_is_tuned_push_bar_width_with_more_lean_above_1_m_s_only():
    """configs/tuned_push_bar_lean.toml is tuned_push_bar_width with lean_per_speed raised (it acts
    above lean_speed0 = 1.0 m/s only, as the width schedule does); every other value equal."""
    from mjx_walk import configio

    width, lean = (configio.to_dict(config.load(str(ROOT / f"configs/{n}.toml")))
                   for n in ("tuned_push_bar_width", "tuned_push_bar_lean"))
    assert lean["controller"]["lean_per_speed"] > width["controller"]["lean_per_speed"] > 0.0
    assert lean["controller"]["lean_speed0"] == lean["controller"]["width_speed0"] == 1.0
    lean["controller"]["lean_per_speed"] = width["controller"]["lean_per_speed"]
    assert lean == width


def test_tuned_push_bar_floor_is_tuned_push_bar_lean_with_the_stalled_push_raised_only():
    """configs/tuned_push_bar_floor.toml is tuned_push_bar_lean with push_stall_floor on (0.8 of the
    eq. (5) cap below an apex speed of 0.1 m/s over the leading heel); every other value equal, and
    the switch stays off in paper.toml."""
    from mjx_walk import configio

    lean, floor, paper = (configio.to_dict(config.load(str(ROOT / f"configs/{n}.toml")))
                          for n in ("tuned_push_bar_lean", "tuned_push_bar_floor", "paper"))
    assert lean["controller"]["push_stall_floor"] == paper["controller"]["push_stall_floor"] == 0.0
    assert floor["controller"]["push_stall_floor"] == 0.8 and floor["controller"]["push_stall_speed"] == 0.1
    for k in ("push_stall_floor", "push_stall_speed"):
        floor["controller"][k] = lean["controller"][k]
    assert floor == lean


def test_tuned_push_bar_reach_is_tuned_push_bar_floor_with_the_reach_only():
    """configs/tuned_push_bar_reach.toml is tuned_push_bar_floor with swing_reach on (0.6 m per rad
    of TAR past the landing TAR, a switch that is off in paper.toml); every other value equal."""
    from mjx_walk import configio

    floor, reach, paper = (configio.to_dict(config.load(str(ROOT / f"configs/{n}.toml")))
                           for n in ("tuned_push_bar_floor", "tuned_push_bar_reach", "paper"))
    assert floor["controller"]["swing_reach"] == paper["controller"]["swing_reach"] == 0.0
    assert reach["controller"]["swing_reach"] == 0.6
    reach["controller"]["swing_reach"] = floor["controller"]["swing_reach"]
    assert reach == floor


def test_tuned_push_back_is_tuned_push_bar_reach_but_for_the_back_tunes_gains():
    """configs/tuned_push_back.toml (the best of sweeps/tune_push_back.toml) equals its start,
    tuned_push_bar_reach, but for that spec's 15 gains, each moved and within the spec's [min, max]."""
    spec = _assert_tuned_gains_only("tune_push_back", "tuned_push_bar_reach", "tuned_push_back")
    assert len(spec.gains) == 15
