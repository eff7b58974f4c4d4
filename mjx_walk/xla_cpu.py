"""A batched Cholesky for XLA's CPU backend that cannot deadlock (``sim.cpu_cholesky``).

MJX factorises three small dense matrices per step with ``jax.scipy.linalg.cho_factor``: the
mass matrix, the implicit integrator's ``M - dt D`` and the Newton solver's Hessian. On the CPU,
JAX lowers a batched Cholesky to jaxlib's LAPACK ``potrf`` kernel, which splits the batch over
XLA's intra-op thread pool (``jax::ParallelBatchMap``) and blocks on a counter until the pieces
are done, while itself running on a worker of that same pool. When as many such kernels run
concurrently as the pool has workers (two on a 2-core machine; the integrator's and the mass
matrix's factorisations are independent, so XLA runs them side by side), every worker waits for
a free worker and the program never finishes (native stacks of the hung process: both
``tf_XLAEigen`` workers in ``BlockingCounter::Wait`` under ``lapack_spotrf_ffi``; a 3-line
reproducer in ``tests/test_xla_cpu.py``). It needs a batch large enough for the kernel to split
(256+ matrices here), so small test batches never met it.

``use_cpu_cholesky("auto")`` (the default, called by ``Engine``) lowers ``cholesky_p`` on the CPU
to :func:`loop_cholesky` (plain XLA ops in a 27-step loop, no custom call, no thread pool of its
own) for batches of more than ``LAPACK_MAX_BATCH`` matrices, and keeps LAPACK up to it, where no
hang has been seen (one was, at 32) and where LAPACK is faster (the measurements behind the threshold:
docs/benchmarks.md, "Measurements behind code choices").
``"xla"`` uses the loop at every batch, ``"lapack"`` JAX's own lowering at every batch. GPUs are
not affected (their lowering is cuSOLVER's). The choice is process-wide (a JAX lowering rule)
and applies to programs compiled after it.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
from jax import lax

LAPACK_MAX_BATCH = 16  # "auto": LAPACK for batches of at most this many matrices, the loop above


def loop_cholesky(a):
    """Lower Cholesky factor L (L Lᵀ = A) of a batch (..., n, n), reading A's lower triangle.

    Cholesky-Crout, one column per step of a ``fori_loop`` (fixed shapes: the columns not yet
    computed are zero, so ``A[:, j] - L L[j, :]ᵀ`` is the update); matrices that are not positive
    definite come back all-NaN, as JAX's LAPACK lowering returns them.
    """
    n = a.shape[-1]
    rows = jnp.arange(n)

    def column(j, L):
        a_j = lax.dynamic_index_in_dim(a, j, axis=-1, keepdims=False)  # (..., n): A[:, j]
        l_j = lax.dynamic_index_in_dim(L, j, axis=-2, keepdims=False)  # (..., n): L[j, :], k < j set
        s = a_j - jnp.sum(L * l_j[..., None, :], axis=-1)
        d = jnp.sqrt(lax.dynamic_index_in_dim(s, j, axis=-1, keepdims=True))
        col = jnp.where(rows > j, s / d, jnp.where(rows == j, d, 0.0))
        return lax.dynamic_update_index_in_dim(L, col[..., :, None], j, axis=-1)  # in place

    L = lax.fori_loop(0, n, column, jnp.zeros_like(a))
    ok = jnp.all(jnp.isfinite(L) & (jnp.diagonal(L, axis1=-2, axis2=-1)[..., None, :] > 0),
                 axis=(-2, -1), keepdims=True)
    return jnp.where(ok, L, jnp.nan)


def _rule(kind: str):
    from jax._src.interpreters import mlir
    from jax._src.lax import linalg as lg

    loop = mlir.lower_fun(loop_cholesky, multiple_results=False)

    def lowering(ctx, x):
        batch = math.prod(ctx.avals_in[0].shape[:-2])
        if kind == "auto" and batch <= LAPACK_MAX_BATCH:
            return lg._cholesky_cpu_lowering(ctx, x)
        return loop(ctx, x)

    return lg._cholesky_cpu_lowering if kind == "lapack" else lowering


_current = "lapack"  # JAX's own, until use_cpu_cholesky is called
KINDS = ("auto", "xla", "lapack")


def use_cpu_cholesky(kind: str) -> None:
    """Choose how batched Cholesky factorisations lower on the CPU: "auto", "xla" or "lapack"."""
    global _current
    if kind not in KINDS:
        raise ValueError(f"sim.cpu_cholesky must be one of {KINDS}, got {kind!r}")
    if kind == _current:
        return
    from jax._src.interpreters import mlir
    from jax._src.lax import linalg as lg

    mlir.register_lowering(lg.cholesky_p, _rule(kind), platform="cpu")
    _current = kind


def current() -> str:
    """The CPU Cholesky lowering in use in this process."""
    return _current
