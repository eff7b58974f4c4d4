"""Online metric accumulators (O(walkers) memory) updated inside the rollout, and their summary."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from mjx_walk.tree import pytree


@pytree
class MetricAcc:
    """Running sums for one walker (SI units; speeds in m/s, angles in rad)."""

    fell: jax.Array  # bool
    t_fall: jax.Array  # s (-1 when standing)
    diverged: jax.Array  # bool, non-finite state
    steps: jax.Array  # touchdowns
    n_steady: jax.Array  # steps in the steady window
    err_sum: jax.Array  # sum of relative per-step speed errors (v_a - v_d)/v_d
    err_sq: jax.Array
    err_max: jax.Array  # max |relative error|
    v_max: jax.Array
    v_min: jax.Array
    len_sum: jax.Array
    len_sq: jax.Array
    push_err_sum: jax.Array  # over pushing ticks
    push_err_max: jax.Array
    push_ticks: jax.Array  # pushing ticks with the trailing foot loaded (error measured)
    cap_count: jax.Array  # steps whose f(i) was limited by eq. (5)
    unload_ticks: jax.Array  # pushing ticks with the leading foot unloaded (f_s <= 0)
    unload_max_run: jax.Array  # longest unloaded run, ticks
    unload_run: jax.Array
    energy: jax.Array  # positive mechanical work of the joints, J
    y0: jax.Array  # start Y of the torso, m
    y: jax.Array  # current Y, m
    t: jax.Array  # elapsed time, s


def init_acc(y0) -> MetricAcc:
    """Fresh accumulators."""
    z = jnp.zeros((), jnp.float32)
    i = jnp.zeros((), jnp.int32)
    return MetricAcc(fell=jnp.asarray(False), t_fall=z - 1.0, diverged=jnp.asarray(False), steps=i,
                     n_steady=i, err_sum=z, err_sq=z, err_max=z, v_max=z - 1e9, v_min=z + 1e9,
                     len_sum=z, len_sq=z, push_err_sum=z, push_err_max=z, push_ticks=i,
                     cap_count=i, unload_ticks=i, unload_max_run=i, unload_run=i, energy=z,
                     y0=jnp.asarray(y0, jnp.float32), y=jnp.asarray(y0, jnp.float32), t=z)


def update_acc(a: MetricAcc, *, t, dt, new_step, v_step, vd_step, step_len, capped, pushing,
               push_err, push_measured, f_lead, power, y, fallen, finite, steady_start) -> MetricAcc:
    """Add one control tick (pure)."""
    alive = ~a.fell & ~a.diverged
    fell_now = alive & fallen
    div_now = alive & ~finite
    step = alive & new_step
    steady = step & (t >= steady_start) & (a.steps >= 2)
    rel = (v_step - vd_step) / jnp.maximum(vd_step, 1e-3)
    push_tick = alive & pushing
    measured = alive & push_measured
    unloaded = push_tick & (f_lead <= 1.0)
    run = jnp.where(unloaded, a.unload_run + 1, 0)
    return a.replace(
        fell=a.fell | fell_now, t_fall=jnp.where(fell_now, t, a.t_fall),
        diverged=a.diverged | div_now,
        steps=a.steps + step,
        n_steady=a.n_steady + steady,
        err_sum=a.err_sum + jnp.where(steady, rel, 0.0),
        err_sq=a.err_sq + jnp.where(steady, rel**2, 0.0),
        err_max=jnp.where(steady, jnp.maximum(a.err_max, jnp.abs(rel)), a.err_max),
        v_max=jnp.where(steady, jnp.maximum(a.v_max, v_step), a.v_max),
        v_min=jnp.where(steady, jnp.minimum(a.v_min, v_step), a.v_min),
        len_sum=a.len_sum + jnp.where(steady, step_len, 0.0),
        len_sq=a.len_sq + jnp.where(steady, step_len**2, 0.0),
        push_err_sum=a.push_err_sum + jnp.where(measured, push_err, 0.0),
        push_err_max=jnp.where(measured, jnp.maximum(a.push_err_max, push_err), a.push_err_max),
        push_ticks=a.push_ticks + measured,
        cap_count=a.cap_count + (step & capped),
        unload_ticks=a.unload_ticks + unloaded,
        unload_max_run=jnp.maximum(a.unload_max_run, run),
        unload_run=run,
        energy=a.energy + jnp.where(alive, power * dt, 0.0),
        y=jnp.where(alive, y, a.y),
        t=jnp.where(alive, t, a.t),
    )


def summarize(acc, total_mass: float, dt: float) -> list[dict]:
    """Per-walker summary dicts from (batched) accumulators, on the host."""
    a = jax.tree.map(np.asarray, acc)
    n = a.fell.shape[0]
    rows = []
    for i in range(n):
        ns = int(a.n_steady[i])
        mean = float(a.err_sum[i] / ns) if ns else float("nan")
        rms = float(np.sqrt(a.err_sq[i] / ns)) if ns else float("nan")
        lm = float(a.len_sum[i] / ns) if ns else float("nan")
        lstd = float(np.sqrt(max(a.len_sq[i] / ns - lm**2, 0.0))) if ns else float("nan")
        dist = float(a.y[i] - a.y0[i])
        pt = int(a.push_ticks[i])
        rows.append({
            "walker": i,
            "fell": bool(a.fell[i]),
            "t_fall": float(a.t_fall[i]),
            "diverged": bool(a.diverged[i]),
            "time": float(a.t[i]),
            "distance": dist,
            "steps": int(a.steps[i]),
            "steady_steps": ns,
            "speed_err_mean": mean,
            "speed_err_rms": rms,
            "speed_err_max": float(a.err_max[i]) if ns else float("nan"),
            "speed_max": float(a.v_max[i]) if ns else float("nan"),
            "speed_min": float(a.v_min[i]) if ns else float("nan"),
            "step_length_mean": lm,
            "step_length_std": lstd,
            "push_dir_err_mean_deg": float(np.degrees(a.push_err_sum[i] / pt)) if pt else float("nan"),
            "push_dir_err_max_deg": float(np.degrees(a.push_err_max[i])) if pt else float("nan"),
            "cap_activations": int(a.cap_count[i]),
            "unload_ticks": int(a.unload_ticks[i]),
            "unload_longest_s": float(a.unload_max_run[i] * dt),
            "cost_of_transport": float(a.energy[i] / (total_mass * 9.81 * dist)) if dist > 0.05 else float("nan"),
        })
    return rows
