"""A walker whose state goes non-finite is frozen, flagged and withheld; its batch neighbours are untouched.

The same batch of four walkers runs twice, once with walker 1 given an absurd gain (``k1 = NaN``:
its first push drives the state non-finite); the other walkers' final states and rows must be
bit for bit those of the run without it.
"""

import dataclasses
import json
import math

import jax
import numpy as np
import pytest

from mjx_walk import config

DURATION = 1.0


@pytest.fixture(scope="module")
def runs(engine):
    cfg = config.load("configs/default.toml", ["scenario.walkers=4", f"scenario.duration={DURATION}"])
    bad_cfg = dataclasses.replace(cfg, controller=dataclasses.replace(cfg.controller, k1=float("nan")))
    normal = [engine.params_from_config(cfg, i) for i in range(4)]
    mixed = list(normal)
    mixed[1] = engine.params_from_config(bad_cfg, 1)
    a = engine.run(engine.stack(normal), DURATION)
    b = engine.run(engine.stack(mixed), DURATION)
    b_short = engine.run(engine.stack(mixed), 0.6)
    return a, b, b_short


def test_diverged_walker_is_flagged_and_withheld(runs):
    a, b, _ = runs
    assert not any(r["diverged"] for r in a.rows)
    assert all(r["t_diverged"] is None for r in a.rows)
    row = b.rows[1]
    assert row["diverged"] and not row["fell"]
    assert 0.0 < row["t_diverged"] < 0.6  # the first push (the kick start pushes at ~0.35 s)
    assert row["time"] <= row["t_diverged"] + 1e-6
    floats = {k: v for k, v in row.items() if isinstance(v, float)}
    kept = {"time", "t_diverged"}
    assert all(math.isnan(v) for k, v in floats.items() if k not in kept), floats
    assert "diverged" in row["missing"]
    from mjx_walk.atomic import json_safe

    json.dumps(json_safe(row), allow_nan=False)  # standard JSON: null, never NaN or garbage


def test_diverged_walker_is_frozen_at_a_finite_state(runs):
    _, b, b_short = runs
    leaves = lambda ws: jax.tree.leaves(jax.tree.map(lambda x: np.asarray(x)[1], ws.data))
    for x in leaves(b.state):
        if np.issubdtype(x.dtype, np.floating):
            assert np.all(np.isfinite(x))
    # frozen since the divergence (before 0.6 s): the state at 0.6 s and at 1.0 s are one state
    for x, y in zip(leaves(b.state), leaves(b_short.state)):
        assert x.tobytes() == y.tobytes()
    assert int(b.state.tick[1]) == int(round(DURATION / 0.001))  # the clock still runs


def test_other_walkers_are_bitwise_unchanged(runs):
    a, b, _ = runs
    others = [0, 2, 3]
    for x, y in zip(jax.tree.leaves(a.state), jax.tree.leaves(b.state)):
        x, y = np.asarray(x)[others], np.asarray(y)[others]
        assert x.tobytes() == y.tobytes()
    for i in others:
        assert not b.rows[i]["diverged"]
        assert json.dumps(a.rows[i], sort_keys=True) == json.dumps(b.rows[i], sort_keys=True)
