"""Every shipped config loads and every shipped sweep spec expands (no compilation)."""

from pathlib import Path

import pytest

from mjx_walk import config, sweep

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("path", sorted((ROOT / "configs").glob("*.toml")), ids=lambda p: p.name)
def test_config_loads(path):
    cfg = config.load(str(path))
    assert cfg.sim.substeps >= 1 and cfg.scenario.duration > 0


@pytest.mark.parametrize("path", sorted((ROOT / "sweeps").glob("*.toml")), ids=lambda p: p.name)
def test_sweep_spec_expands(path):
    spec = sweep.load_spec(path)
    assert spec.n_walkers >= 1
    assert spec.axis_names


def test_paper_2ms_is_the_paper_scenario_on_a_2ms_step():
    a, b = config.load(str(ROOT / "configs/paper.toml")), config.load(str(ROOT / "configs/paper_2ms.toml"))
    assert b.sim.timestep == pytest.approx(2 * a.sim.timestep)
    for key in ("duration", "speed_profile", "steady_start", "walkers"):  # the same scenario ...
        assert getattr(b.scenario, key) == getattr(a.scenario, key), key
    assert b.controller == a.controller  # ... run by the same paper-faithful controller
    legacy = config.load(str(ROOT / "configs/paper_legacy_2ms.toml"))
    assert legacy.sim.timestep == b.sim.timestep
    assert legacy.controller.flat_foot == 1.0  # the pre-audit controller (paper_legacy.toml) on 2 ms
