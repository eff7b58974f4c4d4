"""Batched rollouts: vmap consistency, one compilation for any parameter values, metrics."""

import dataclasses

import jax
import numpy as np
import pytest

from mjx_walk import config


def _variant(cfg, **ctrl):
    return dataclasses.replace(cfg, controller=dataclasses.replace(cfg.controller, **ctrl))


def test_batch_equals_each_walker_alone(engine, small_cfg):
    cfgs = [_variant(small_cfg, k1=100.0), _variant(small_cfg, kp_torso=300.0, k_vf=2.0),
            _variant(small_cfg, swing_height=0.08)]
    batch = engine.stack([engine.params_from_config(c, i) for i, c in enumerate(cfgs)])
    res = engine.run(batch, 0.3)
    alone = engine.run(engine.stack([engine.params_from_config(cfgs[1], 1)]), 0.3)
    qb = np.asarray(res.state.data.qpos[1])
    qa = np.asarray(alone.state.data.qpos[0])
    np.testing.assert_allclose(qb, qa, atol=2e-4)
    assert res.rows[1]["distance"] == pytest.approx(alone.rows[0]["distance"], abs=1e-4)
    # and the walkers really differ from each other
    assert not np.allclose(np.asarray(res.state.data.qpos[0]), qb, atol=1e-4)


def test_parameter_values_do_not_recompile(engine, small_cfg):
    p1 = engine.batch_params(small_cfg, 3)
    engine.run(p1, 0.3)
    n = engine.compile_count
    p2 = engine.batch_params(_variant(small_cfg, k1=10.0, k2=3.0, k_vf=3.0, kp_pelvis=123.0), 3)
    p2 = p2.replace(speed_v=p2.speed_v * 1.5, seed=p2.seed + 7)
    engine.run(p2, 0.3)
    assert engine.compile_count == n
    # jax's own cache agrees: the segment function was traced once for this shape
    fn = engine.segment_fn(*next(k for k in engine._compiled if k[0] != "init")[:2])
    assert fn._cache_size() <= 1


def test_metrics_and_trajectory(engine, small_cfg):
    p = engine.batch_params(small_cfg, 3)
    res = engine.run(p, 0.3, record=2, record_hz=50)
    assert len(res.rows) == 3
    assert res.frames.qpos.shape[1] == 2  # only the recorded walkers
    assert res.frames.qpos.shape[0] == pytest.approx(0.3 * 50, abs=1)
    assert np.all(np.diff(res.frames.t[:, 0]) > 0)
    for r in res.rows:
        assert r["time"] > 0.25 and np.isfinite(r["distance"])
    # the recorded final pose is the state's pose
    np.testing.assert_allclose(res.frames.qpos[-1, 0], np.asarray(res.state.data.qpos[0]), atol=1e-5)


def test_memory_is_per_walker_not_per_tick(engine, small_cfg):
    p = engine.batch_params(small_cfg, 3)
    res = engine.run(p, 0.3, record=0)
    assert res.frames is None
    sizes = [x.size for x in jax.tree.leaves(res.state.acc)]
    # scalars, a few counters and the 1 s moving-average ring per walker: nothing grows with ticks
    from mjx_walk import metrics

    assert max(sizes) == 3 * metrics.MOVAVG_BINS < res.ticks * 3


def test_speed_profile_interpolation():
    import jax.numpy as jnp

    from mjx_walk.engine import _pad_knots, interp_speed

    kt, kv = _pad_knots([[0.0, 0.69], [20.0, 0.69], [40.0, 0.83]])
    f = lambda t: float(interp_speed(jnp.float32(t), kt, kv))
    assert f(10.0) == pytest.approx(0.69)
    assert f(30.0) == pytest.approx(0.76)
    assert f(150.0) == pytest.approx(0.83)


def test_scan_unroll_is_validated():
    """sim.scan_unroll (the tick loop's inner scan and bench's physics-only loop)."""
    with pytest.raises(Exception, match="scan_unroll"):
        config.load(None, ["sim.scan_unroll=0"])
    with pytest.raises(Exception, match="tick_loop"):
        config.load(None, ['sim.tick_loop="unrolled"'])


def test_tick_loop_auto_is_peeled_on_cpu_only():
    from mjx_walk.engine import resolve_tick_loop

    assert resolve_tick_loop("auto", "cpu") == "scan_peel"
    assert resolve_tick_loop("auto", "gpu") == "scan"
    assert resolve_tick_loop("scan_peel", "gpu") == "scan_peel"
    assert resolve_tick_loop("scan", "cpu") == "scan"


@pytest.mark.slow
def test_tick_loop_shape_changes_speed_not_results(engine, small_cfg):
    """One scan of 100 ticks, unrolled by 2, steps the walkers as the peeled 99 + 1 loop does."""
    from mjx_walk import engine as engine_mod

    assert engine.tick_loop == "scan_peel"  # the session engine, on this CPU
    p = engine.batch_params(small_cfg, 3)
    ref = engine.run(p, 0.25, record=2, record_hz=100.0)
    cfg = config.load(None, ["scenario.walkers=3", "scenario.duration=0.3", "scenario.init_noise=0.02",
                             'sim.tick_loop="scan"', "sim.scan_unroll=2"])
    eng = engine_mod.Engine(cfg)
    assert eng.tick_loop == "scan"
    res = eng.run(eng.batch_params(cfg, 3), 0.25, record=2, record_hz=100.0)
    # 250 ticks: two whole chunks and a part one (the ticks past the end step, metrics frozen)
    np.testing.assert_array_equal(np.asarray(res.state.data.qpos), np.asarray(ref.state.data.qpos))
    np.testing.assert_array_equal(res.frames.qpos, ref.frames.qpos)
    assert [r["distance"] for r in res.rows] == [r["distance"] for r in ref.rows]


def test_duration_is_data_and_batches_are_padded(engine, small_cfg):
    """Any duration and any batch size of one bucket run the one program; the padding walkers
    are dropped, the metrics stop at the asked duration (not at the end of the last chunk)."""
    from mjx_walk import engine as engine_mod

    assert [engine_mod.batch_bucket(n) for n in (1, 2, 3, 4, 5, 8, 9)] == [1, 2, 4, 4, 8, 8, 16]
    p = engine.batch_params(small_cfg, 3)
    engine.run(p, 0.3)
    n = engine.compile_count
    r = engine.run(p, 0.137)  # not a whole chunk: ticks run to the chunk's end, metrics stop at 137
    assert engine.compile_count == n and len(r.rows) == 3 and r.ticks == 137
    assert all(abs(row["time"] - 0.136) < 1e-6 for row in r.rows)  # the last tick's time
    r4 = engine.run(engine.batch_params(small_cfg, 4), 0.137)
    assert engine.compile_count == n
    np.testing.assert_equal(r4.rows[:3], r.rows)  # walkers 0-2 bit for bit, a real fourth walker instead of padding


def test_batch_params_is_one_host_build_per_batch(engine, small_cfg):
    """batch_params == stacking each walker's params; 65 536 walkers build without per-walker work."""
    import time

    few = engine.batch_params(small_cfg, 5)
    ref = engine.stack([engine.params_from_config(small_cfg, i) for i in range(5)])
    for a, b in zip(jax.tree.leaves(few), jax.tree.leaves(ref)):
        assert a.dtype == b.dtype and a.shape == b.shape
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    np.testing.assert_array_equal(np.asarray(few.seed), small_cfg.scenario.seed + np.arange(5))
    t0 = time.perf_counter()
    big = engine.batch_params(small_cfg, 65536)
    # per-walker construction took ~4 ms a walker (256 s here); one build per leaf takes < 1 s
    assert time.perf_counter() - t0 < 20.0
    assert big.ctrl.k1.shape == (65536,) and int(big.seed[-1]) == small_cfg.scenario.seed + 65535


def _dot_precisions(jaxpr, out):
    for e in jaxpr.eqns:
        if e.primitive.name == "dot_general":
            out.append(e.params.get("precision"))
        for v in e.params.values():
            for sub in (v if isinstance(v, (list, tuple)) else [v]):
                inner = getattr(sub, "jaxpr", sub)
                if hasattr(inner, "eqns"):
                    _dot_precisions(inner, out)
    return out


@pytest.mark.parametrize("prec", ["highest", pytest.param("default", marks=pytest.mark.slow)])
def test_matmul_precision_reaches_every_product(prec):
    """sim.matmul_precision is traced into each dot of the rollout (GPU TF32 off by default)."""
    from mjx_walk import engine as engine_mod

    cfg = config.load(None, [f'sim.matmul_precision="{prec}"'])
    eng = engine_mod.Engine(cfg)
    p = eng.batch_params(cfg, 2)
    ws = eng.init(p)
    i32 = jax.numpy.int32
    jp = jax.make_jaxpr(eng.segment_fn(100, 0))(p, ws, i32(1), i32(2), i32(1))
    precs = {str(x) for x in _dot_precisions(jp.jaxpr, [])}
    assert precs, "the rollout has matrix products"
    highest = "(Precision.HIGHEST, Precision.HIGHEST)"
    if prec == "highest":
        assert precs == {highest}
    else:  # MJX pins a few products itself; the rest follow the setting
        assert "(Precision.DEFAULT, Precision.DEFAULT)" in precs
