"""The CPU Cholesky lowering (mjx_walk.xla_cpu): numpy reference, no LAPACK call, no deadlock."""

import subprocess
import sys
import textwrap

import jax
import numpy as np
import pytest

from mjx_walk import xla_cpu


def _spd(rng, batch, n):
    a = rng.standard_normal((batch, n, n)).astype(np.float32)
    return a @ a.transpose(0, 2, 1) + n * np.eye(n, dtype=np.float32)


@pytest.mark.parametrize("n", [1, 2, 7, 27])
def test_loop_cholesky_matches_numpy(n):
    """loop_cholesky = np.linalg.cholesky on random SPD batches (float32 tolerance)."""
    rng = np.random.default_rng(n)
    a = _spd(rng, 5, n)
    L = np.asarray(jax.jit(xla_cpu.loop_cholesky)(a))
    ref = np.linalg.cholesky(a.astype(np.float64))
    np.testing.assert_allclose(L, ref, rtol=1e-5, atol=1e-5 * np.sqrt(n))
    assert np.all(np.triu(L, 1) == 0)


def test_loop_cholesky_reads_the_lower_triangle_and_nans_a_non_spd_matrix():
    rng = np.random.default_rng(1)
    a = _spd(rng, 2, 6)
    garbage = a + np.triu(rng.standard_normal((2, 6, 6)).astype(np.float32) * 100, 1)
    np.testing.assert_allclose(np.asarray(xla_cpu.loop_cholesky(garbage)),
                               np.asarray(xla_cpu.loop_cholesky(a)), rtol=0, atol=0)
    bad = a.copy()
    bad[1] = -np.eye(6, dtype=np.float32)
    L = np.asarray(xla_cpu.loop_cholesky(bad))
    assert np.all(np.isfinite(L[0])) and np.all(np.isnan(L[1]))


def test_use_cpu_cholesky_switches_the_lowering():
    """"xla" leaves no LAPACK potrf call in the CPU program; "lapack" has one; "auto" keeps LAPACK
    up to LAPACK_MAX_BATCH matrices only. Every lowering factorises correctly."""
    before = xla_cpu.current()
    rng = np.random.default_rng(2)
    small, big = _spd(rng, 4, 27), _spd(rng, xla_cpu.LAPACK_MAX_BATCH + 1, 27)
    try:
        has_potrf = {}
        for kind in ("lapack", "xla", "auto"):
            xla_cpu.use_cpu_cholesky(kind)
            f = jax.jit(lambda x: jax.scipy.linalg.cho_factor(x, lower=True)[0])
            for name, a in (("small", small), ("big", big)):
                has_potrf[kind, name] = "potrf" in f.lower(a).as_text()
                L = np.tril(np.asarray(f(a)))
                np.testing.assert_allclose(L @ L.transpose(0, 2, 1), a, rtol=1e-4, atol=1e-3)
        assert has_potrf == {("lapack", "small"): True, ("lapack", "big"): True,
                             ("xla", "small"): False, ("xla", "big"): False,
                             ("auto", "small"): True, ("auto", "big"): False}
        with pytest.raises(ValueError, match="cpu_cholesky"):
            xla_cpu.use_cpu_cholesky("cusolver")
    finally:
        xla_cpu.use_cpu_cholesky(before)


def test_engine_uses_the_configured_lowering(engine):
    assert xla_cpu.current() == engine.cfg.sim.cpu_cholesky == "auto"


_THREE_CHOLESKYS = textwrap.dedent("""
    import sys, numpy as np, jax, jax.numpy as jnp
    from mjx_walk import xla_cpu
    xla_cpu.use_cpu_cholesky(sys.argv[1])
    a = np.random.default_rng(0).standard_normal((1024, 27, 27)).astype(np.float32)
    a = a @ a.transpose(0, 2, 1) + 27 * np.eye(27, dtype=np.float32)
    f = jax.jit(lambda a: (jnp.linalg.cholesky(a), jnp.linalg.cholesky(2 * a), jnp.linalg.cholesky(3 * a)))
    for _ in range(20):
        jax.block_until_ready(f(a))
    print("done")
""")


def test_three_independent_batched_choleskys_finish():
    """The deadlock's reproducer (three independent 1024-batch factorisations, 20 calls) finishes
    with the default lowering; with "lapack" it hangs on the 2-core CPU (not run here)."""
    out = subprocess.run([sys.executable, "-c", _THREE_CHOLESKYS, "auto"], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().endswith("done")
