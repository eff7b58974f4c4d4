"""Online metric accumulators (O(walkers) memory) updated inside the rollout, and their summary."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from mjx_walk.control.frames import G
from mjx_walk.tree import pytree


@pytree
class MetricAcc:
    """Running sums for one walker (SI units; speeds in m/s, angles in rad)."""

    fell: jax.Array  # bool
    t_fall: jax.Array  # s (-1 when standing)
    diverged: jax.Array  # bool, the state went non-finite (or past engine.DIVERGE_QVEL): frozen since
    t_div: jax.Array  # s (-1 when it did not)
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
    pushes: jax.Array  # (3,) pushes ended by TAR, by the trailing foot's lift-off, by the timer guard
    push_time_sum: jax.Array  # summed push durations, s
    impulse: jax.Array  # integral of the trailing foot's ground reaction while pushing, N s
    impulse_cmd: jax.Array  # integral of the commanded f(i) while pushing, N s
    ssp_ticks: jax.Array  # (4,) single-support ticks: heel only, toe only, flat (both), unloaded
    heel_toe: jax.Array  # heel -> toe sub-phase transitions
    leg_gap_min: jax.Array  # smallest leg-leg distance seen, m (< 0: the legs overlapped)
    v_inst_min: jax.Array  # torso forward speed band in the steady window, m/s
    v_inst_max: jax.Array
    v_bins: jax.Array  # (MOVAVG_BINS,) ring of 10 ms mean speeds (1 s moving average)
    v_bin_sum: jax.Array  # running sum of the current 10 ms bin
    v_avg_min: jax.Array  # 1 s moving-average torso speed band in the steady window, m/s
    v_avg_max: jax.Array
    y0: jax.Array  # start Y of the torso, m
    y: jax.Array  # current Y, m
    t: jax.Array  # elapsed time, s


MOVAVG_BINS = 100  # 1 s moving average of the torso speed, in 10 ms bins
BIN_S = 0.01


def init_acc(y0) -> MetricAcc:
    """Fresh accumulators."""
    z = jnp.zeros((), jnp.float32)
    i = jnp.zeros((), jnp.int32)
    return MetricAcc(fell=jnp.asarray(False), t_fall=z - 1.0, diverged=jnp.asarray(False), t_div=z - 1.0,
                     steps=i,
                     n_steady=i, err_sum=z, err_sq=z, err_max=z, v_max=z - 1e9, v_min=z + 1e9,
                     len_sum=z, len_sq=z, push_err_sum=z, push_err_max=z, push_ticks=i,
                     cap_count=i, unload_ticks=i, unload_max_run=i, unload_run=i, energy=z,
                     pushes=jnp.zeros(3, jnp.int32), push_time_sum=z, impulse=z, impulse_cmd=z,
                     ssp_ticks=jnp.zeros(4, jnp.int32), heel_toe=i, leg_gap_min=z + 1.0,
                     v_inst_min=z + 1e9, v_inst_max=z - 1e9, v_bins=jnp.zeros(MOVAVG_BINS, jnp.float32),
                     v_bin_sum=z, v_avg_min=z + 1e9, v_avg_max=z - 1e9,
                     y0=jnp.asarray(y0, jnp.float32), y=jnp.asarray(y0, jnp.float32), t=z)


def update_acc(a: MetricAcc, *, t, dt, tick, new_step, v_step, vd_step, step_len, capped, pushing,
               push_err, push_measured, f_lead, power, y, fallen, finite, steady_start,
               push_end, push_cause, push_time, f_push, f_cmd, ssp, heel_on, toe_on, heel_toe,
               leg_gap, v) -> MetricAcc:
    """Add one control tick (pure); ``tick`` counts control ticks from 0 (int).

    ``finite``: the state after this tick is finite and within bounds; a walker whose state is not
    is flagged ``diverged`` at ``t`` (also after a fall: its physics is no longer trustworthy).
    """
    alive = ~a.fell & ~a.diverged
    in_window = alive & (t >= steady_start)
    # 1 s moving average of the torso speed: 10 ms bins in a ring, the window's mean after each bin.
    per_bin = jnp.maximum(jnp.round(BIN_S / dt).astype(jnp.int32), 1)
    bin_sum = a.v_bin_sum + v
    bin_done = (tick + 1) % per_bin == 0
    slot = ((tick + 1) // per_bin) % MOVAVG_BINS
    bins = jnp.where(bin_done, a.v_bins.at[slot].set(bin_sum / per_bin), a.v_bins)
    full = (tick + 1) >= per_bin * MOVAVG_BINS
    mov = jnp.mean(bins)
    mov_ok = bin_done & full & in_window
    ended = alive & push_end
    ssp_kind = jnp.where(heel_on & ~toe_on, 0, jnp.where(toe_on & ~heel_on, 1, jnp.where(heel_on, 2, 3)))
    fell_now = alive & fallen
    div_now = ~a.diverged & ~finite
    step = alive & new_step
    steady = step & (t >= steady_start) & (a.steps >= 2)
    rel = (v_step - vd_step) / jnp.maximum(vd_step, 1e-3)
    push_tick = alive & pushing
    measured = alive & push_measured
    unloaded = push_tick & (f_lead <= 1.0)
    run = jnp.where(unloaded, a.unload_run + 1, 0)
    return a.replace(
        fell=a.fell | fell_now, t_fall=jnp.where(fell_now, t, a.t_fall),
        diverged=a.diverged | div_now, t_div=jnp.where(div_now, t, a.t_div),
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
        pushes=a.pushes + jnp.where(ended, jax.nn.one_hot(push_cause - 1, 3, dtype=jnp.int32), 0),
        push_time_sum=a.push_time_sum + jnp.where(ended, push_time, 0.0),
        impulse=a.impulse + jnp.where(push_tick, f_push * dt, 0.0),
        impulse_cmd=a.impulse_cmd + jnp.where(push_tick, f_cmd * dt, 0.0),
        ssp_ticks=a.ssp_ticks + jnp.where(alive & ssp, jax.nn.one_hot(ssp_kind, 4, dtype=jnp.int32), 0),
        heel_toe=a.heel_toe + (alive & heel_toe),
        leg_gap_min=jnp.where(alive, jnp.minimum(a.leg_gap_min, leg_gap), a.leg_gap_min),
        v_inst_min=jnp.where(in_window, jnp.minimum(a.v_inst_min, v), a.v_inst_min),
        v_inst_max=jnp.where(in_window, jnp.maximum(a.v_inst_max, v), a.v_inst_max),
        v_bins=bins, v_bin_sum=jnp.where(bin_done, 0.0, bin_sum),
        v_avg_min=jnp.where(mov_ok, jnp.minimum(a.v_avg_min, mov), a.v_avg_min),
        v_avg_max=jnp.where(mov_ok, jnp.maximum(a.v_avg_max, mov), a.v_avg_max),
        y=jnp.where(alive, y, a.y),
        t=jnp.where(alive, t, a.t),
    )


def summarize(acc, total_mass: float, dt: float, steady_start=None, t_end: float | None = None
              ) -> list[dict]:
    """Per-walker summary dicts from (batched) accumulators, on the host.

    A metric that cannot be computed is NaN (null in JSON and Parquet) and the row's ``missing``
    says why, group by group (empty when everything was computed); ``t_fall`` is ``None`` for a
    walker that did not fall, ``t_diverged`` for one that did not diverge; a diverged walker's
    float metrics are all NaN (``_withhold``). ``steady_start`` (s, per walker or one value) and ``t_end`` (s)
    let the reasons name the steady window.
    """
    a = jax.tree.map(np.asarray, acc)
    n = a.fell.shape[0]
    ss = np.broadcast_to(np.asarray(steady_start if steady_start is not None else np.nan, float), (n,))
    rows = []
    for i in range(n):
        ns = int(a.n_steady[i])
        mean = float(a.err_sum[i] / ns) if ns else float("nan")
        rms = float(np.sqrt(a.err_sq[i] / ns)) if ns else float("nan")
        lm = float(a.len_sum[i] / ns) if ns else float("nan")
        lstd = float(np.sqrt(max(a.len_sq[i] / ns - lm**2, 0.0))) if ns else float("nan")
        dist = float(a.y[i] - a.y0[i])
        pt = int(a.push_ticks[i])
        npush = int(a.pushes[i].sum())
        nssp = int(a.ssp_ticks[i].sum())
        band = bool(a.v_inst_max[i] > -1e8)
        mband = bool(a.v_avg_max[i] > -1e8)
        rows.append({
            "walker": i,
            "fell": bool(a.fell[i]),
            "t_fall": float(a.t_fall[i]) if bool(a.fell[i]) else None,
            "diverged": bool(a.diverged[i]),
            "t_diverged": float(a.t_div[i]) if bool(a.diverged[i]) else None,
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
            "cost_of_transport": float(a.energy[i] / (total_mass * G * dist)) if dist > 0.05 else float("nan"),
            "pushes": npush,
            "push_end_tar": int(a.pushes[i][0]),
            "push_end_liftoff": int(a.pushes[i][1]),
            "push_end_timer": int(a.pushes[i][2]),
            "push_timer_share": float(a.pushes[i][2] / npush) if npush else float("nan"),
            "push_time_mean": float(a.push_time_sum[i] / npush) if npush else float("nan"),
            "push_impulse_ratio": float(a.impulse[i] / a.impulse_cmd[i]) if a.impulse_cmd[i] > 0 else float("nan"),
            "ssp_heel_share": float(a.ssp_ticks[i][0] / nssp) if nssp else float("nan"),
            "ssp_toe_share": float(a.ssp_ticks[i][1] / nssp) if nssp else float("nan"),
            "ssp_flat_share": float(a.ssp_ticks[i][2] / nssp) if nssp else float("nan"),
            "heel_toe_per_step": float(a.heel_toe[i] / max(int(a.steps[i]), 1)),
            "leg_gap_min": float(a.leg_gap_min[i]),
            "speed_inst_min": float(a.v_inst_min[i]) if band else float("nan"),
            "speed_inst_max": float(a.v_inst_max[i]) if band else float("nan"),
            "speed_1s_min": float(a.v_avg_min[i]) if mband else float("nan"),
            "speed_1s_max": float(a.v_avg_max[i]) if mband else float("nan"),
        })
        if rows[-1]["diverged"]:
            _withhold(rows[-1])
        else:
            rows[-1]["missing"] = _missing(rows[-1], float(ss[i]), t_end)
    return rows


KEPT_WHEN_DIVERGED = ("time", "t_fall", "t_diverged")  # the float entries a diverged row keeps


def _withhold(r: dict) -> None:
    """A diverged walker's row: every float metric NaN (null in JSON and Parquet, left out of
    means), the flags, event counts up to the divergence and the times kept, ``missing`` saying why."""
    for k, v in r.items():
        if isinstance(v, float) and k not in KEPT_WHEN_DIVERGED:
            r[k] = float("nan")
    r["missing"] = (f"all float metrics: the state diverged at {r['t_diverged']:.3f} s (non-finite or "
                    f"past any physical speed; frozen since), so they are withheld")


def _missing(r: dict, steady_start: float, t_end: float | None) -> str:
    """Why the row's empty metrics are empty, as ``"group: reason; ..."`` ("" if none is)."""
    def window() -> str:
        if t_end is not None and steady_start == steady_start and steady_start >= t_end - 1e-9:
            return (f"the steady window starts at {steady_start:g} s, at or after the end of the "
                    f"run ({t_end:g} s)")
        if r["fell"] and steady_start == steady_start and r["t_fall"] < steady_start:
            return f"fell at {r['t_fall']:.2f} s, before the steady window (from {steady_start:g} s)"
        return "no step completed in the steady window"

    nan = lambda k: r[k] != r[k]
    out = []
    if nan("speed_err_mean"):
        out.append(f"speed_err_*, speed_max/min, step_length_*: {window()}")
    if nan("speed_inst_min") or nan("speed_1s_min"):
        out.append("speed_inst_*, speed_1s_*: " + (window() if nan("speed_inst_min") else
                                                     "less than 1 s of the steady window walked"))
    if nan("push_dir_err_mean_deg"):
        out.append("push_dir_err_*: no tick pushed with the trailing foot loaded")
    if nan("push_timer_share"):
        out.append("push_timer_share, push_time_mean: no push ended")
    if nan("push_impulse_ratio"):
        out.append("push_impulse_ratio: no push force was commanded")
    if nan("ssp_heel_share"):
        out.append("ssp_*_share: no single support")
    if nan("cost_of_transport"):
        out.append("cost_of_transport: walked under 5 cm")
    return "; ".join(out)
