"""Choosing sweep rows and rebuilding their configs (mjx_walk.sweep.select), on synthetic rows."""

import numpy as np
import pytest

from mjx_walk import config, configio




def test_select_rows(sweep_rows):
    from mjx_walk.sweep.select import SelectError, compile_where, select_rows

    ids = lambda rs: [r["walker"] for r in rs]  # noqa: E731
    rows = sweep_rows
    assert ids(select_rows(rows, best=2)) == [2, 1]
    assert ids(select_rows(rows, worst=2)) == [0, 3]
    assert ids(select_rows(rows, where="fell")) == [0, 3]
    assert ids(select_rows(rows, where="not fell and controller.k1 >= 30")) == [2]
    assert ids(select_rows(rows, where="not fell", best=1)) == [2]
    assert ids(select_rows(rows, walker=[3, 1])) == [3, 1]
    assert compile_where("abs(controller.k1 - 20) < 1", rows[0].keys())(rows[1])
    with pytest.raises(SelectError, match="unknown column"):
        select_rows(rows, where="nope > 1")
    with pytest.raises(SelectError, match="may be called"):
        compile_where("__import__('os')", rows[0].keys())
    with pytest.raises(SelectError, match="not allowed"):
        compile_where("fell[0]", rows[0].keys())
    with pytest.raises(SelectError, match="no walker"):
        select_rows(rows, walker=[9])
    with pytest.raises(SelectError, match="choose walkers"):
        select_rows(rows)


def test_row_config_decodes_json_values_and_derived_names():
    from mjx_walk.sweep.select import SelectError, row_config

    cfg = config.load("configs/default.toml")
    man = {"base_config": configio.to_dict(cfg), "axes": ["scenario.speed_profile", "scenario.push.magnitude"]}
    # Non-scalar axis values come as JSON text; the sweep's derived names are understood.
    row = {"walker": 7, "seed": 3, "scenario.speed_profile": "[[0.0, 0.4], [2.0, 0.6]]",
           "scenario.push.magnitude": 50.0}
    c = row_config(man, row)
    assert c.scenario.speed_profile == ((0.0, 0.4), (2.0, 0.6)) and c.scenario.seed == 3
    assert abs(np.hypot(c.scenario.push.force_x, c.scenario.push.force_y) - 50.0) < 1e-6
    assert c.controller == cfg.controller
    with pytest.raises(SelectError, match="row has no column 'scenario.push.magnitude'"):
        row_config(man, {"walker": 8, "seed": 1, "scenario.speed_profile": "[[0.0, 0.5]]"})
    with pytest.raises(SelectError, match="walker 9: config error"):
        row_config(man, {**row, "walker": 9, "scenario.push.magnitude": -1.0})
