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
    yaw_max: jax.Array  # largest |pelvis yaw| (heading from +Y) in the steady window, rad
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
                     v_bin_sum=z, v_avg_min=z + 1e9, v_avg_max=z - 1e9, yaw_max=z - 1.0,
                     y0=jnp.asarray(y0, jnp.float32), y=jnp.asarray(y0, jnp.float32), t=z)


def update_acc(a: MetricAcc, *, t, dt, tick, new_step, v_step, vd_step, step_len, capped, pushing,
               push_err, push_measured, f_lead, power, y, fallen, finite, steady_start,
               push_end, push_cause, push_time, f_push, f_cmd, ssp, heel_on, toe_on, heel_toe,
               leg_gap, v, pelvis_yaw) -> MetricAcc:
    """Add one control tick (pure); ``tick`` counts control ticks from 0 (int).

    ``pelvis_yaw``: the pelvis's heading error from the walking direction, rad (the twist of a
    stance foot that spins under the hip-yaw torque shows here, not in the speed metrics).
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
        yaw_max=jnp.where(in_window, jnp.maximum(a.yaw_max, jnp.abs(pelvis_yaw)), a.yaw_max),
        y=jnp.where(alive, y, a.y),
        t=jnp.where(alive, t, a.t),
    )


# The per-walker metrics of a run, in column order: name -> kind. Kinds: "bool", "int", "float"
# (NaN where it could not be computed: null in Parquet), "time" (a float that does not apply to
# every walker, NaN there: None in a row, null in Parquet) and "str".
METRICS = {
    "walker": "int", "fell": "bool", "t_fall": "time", "diverged": "bool", "t_diverged": "time",
    "time": "float", "distance": "float", "steps": "int", "steady_steps": "int",
    "speed_err_mean": "float", "speed_err_rms": "float", "speed_err_max": "float",
    "speed_max": "float", "speed_min": "float", "step_length_mean": "float", "step_length_std": "float",
    "push_dir_err_mean_deg": "float", "push_dir_err_max_deg": "float", "cap_activations": "int",
    "unload_ticks": "int", "unload_longest_s": "float", "cost_of_transport": "float",
    "pushes": "int", "push_end_tar": "int", "push_end_liftoff": "int", "push_end_timer": "int",
    "push_timer_share": "float", "push_time_mean": "float", "push_impulse_ratio": "float",
    "ssp_heel_share": "float", "ssp_toe_share": "float", "ssp_flat_share": "float",
    "heel_toe_per_step": "float", "leg_gap_min": "float", "speed_inst_min": "float",
    "speed_inst_max": "float", "speed_1s_min": "float", "speed_1s_max": "float",
    "pelvis_yaw_max": "float", "missing": "str",
}
_DTYPES = {"bool": bool, "int": np.int64, "float": np.float64, "time": np.float64, "str": object}


class Results:
    """Per-walker results as columns (name -> numpy array of one value per walker): the one shape
    from the accumulators (:func:`summarize`) to the Parquet chunks (``sweep.store``), the report,
    the tune's objective and ``metrics.json``.

    Floats are float64 with NaN where a value could not be computed or does not apply; a sweep's
    table read back (:meth:`from_arrow`) gives the same columns, with its ids and swept values
    beside the metrics. :meth:`row` / :meth:`rows` give plain dicts for JSON and printing (a
    ``time`` metric that does not apply is ``None`` there).
    """

    __slots__ = ("columns", "kinds")

    def __init__(self, columns: dict, kinds: dict | None = None):
        cols = {k: np.asarray(v) for k, v in columns.items()}
        lens = {len(v) for v in cols.values()}
        if len(lens) > 1:
            raise ValueError(f"columns of different lengths: {sorted(lens)}")
        self.columns = cols
        self.kinds = {k: (kinds or {}).get(k, METRICS.get(k)) for k in cols}

    def __len__(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __contains__(self, name) -> bool:
        return name in self.columns

    def names(self) -> list[str]:
        return list(self.columns)

    def take(self, index) -> "Results":
        """The walkers ``index`` (a slice, an integer array or a boolean mask), as Results."""
        return Results({k: v[index] for k, v in self.columns.items()}, self.kinds)

    def row(self, i: int) -> dict:
        """Walker ``i`` as a plain dict (see :meth:`rows`)."""
        return self.take(slice(i, i + 1)).rows()[0]

    def rows(self) -> list[dict]:
        """One plain dict per walker: Python scalars, NaN floats, None for a time that does not
        apply (and for a NaN in a column that is not a metric)."""
        def plain(k, v):
            vals = v.tolist()
            if self.kinds[k] == "time" or (self.kinds[k] is None and v.dtype.kind == "f"):
                vals = [None if x != x else x for x in vals]
            return vals

        cols = {k: plain(k, v) for k, v in self.columns.items()}
        return [dict(zip(cols, vals)) for vals in zip(*cols.values())]

    def arrow_columns(self, skip=("walker",), nonfinite_null: bool = False):
        """``(fields, arrays)`` of the metric columns for an Arrow table (NaN -> null; with
        ``nonfinite_null`` also +-inf)."""
        import pyarrow as pa

        types = {"bool": pa.bool_(), "int": pa.int64(), "float": pa.float64(), "time": pa.float64(),
                 "str": pa.string()}
        fields, arrays = [], []
        for k, v in self.columns.items():
            if k in skip:
                continue
            typ, floats = types[self.kinds[k]], self.kinds[k] in ("float", "time")
            if floats and nonfinite_null:
                v = np.where(np.isfinite(v), v, np.nan)
            fields.append(pa.field(k, typ))
            arrays.append(pa.array(v, type=typ, from_pandas=floats))
        return fields, arrays

    @classmethod
    def from_rows(cls, rows: list[dict]) -> "Results":
        """Rows (dicts with the same keys) as Results: None is NaN in a float column. For
        hand-made rows (tests, foreign data); a run's metrics come from :func:`summarize`."""
        if not rows:
            raise ValueError("no rows")
        cols, kinds = {}, {}
        for k in rows[0]:
            vals = [r[k] for r in rows]
            kind = METRICS.get(k)
            if kind is None:
                kind = ("bool" if all(isinstance(v, bool) for v in vals)
                        else "int" if all(isinstance(v, int) and not isinstance(v, bool) for v in vals)
                        else "str" if all(isinstance(v, str) for v in vals) else "float")
            if kind in ("float", "time"):
                vals = [np.nan if v is None else float(v) for v in vals]
            cols[k] = np.array(vals, dtype=_DTYPES[kind])
            kinds[k] = kind
        return cls(cols, kinds)

    @classmethod
    def from_arrow(cls, table) -> "Results":
        """A table of rows (a sweep's chunks, a tune's generations) as Results: nulls are NaN in
        float columns and None in the others; the metrics keep their kinds."""
        cols, kinds = {}, {}
        for name in table.column_names:
            c = table.column(name)
            cols[name] = c.to_numpy(zero_copy_only=False)
            kinds[name] = METRICS.get(name)
        return cls(cols, kinds)


def summarize(acc, total_mass: float, dt: float, steady_start=None, t_end: float | None = None
              ) -> Results:
    """Per-walker metrics from (batched) accumulators, on the host, as :class:`Results` columns.

    A metric that cannot be computed is NaN and the row's ``missing`` says why, group by group
    (empty when everything was computed); ``t_fall`` is NaN (None in a row) for a walker that did
    not fall, ``t_diverged`` for one that did not diverge; a diverged walker's float metrics are
    all NaN (``KEPT_WHEN_DIVERGED`` aside). ``steady_start`` (s, per walker or one value) and
    ``t_end`` (s) let the reasons name the steady window. Arithmetic is in the accumulators'
    float32, as a per-walker computation on numpy scalars would do it, then stored as float64.
    """
    a = jax.tree.map(np.asarray, acc)
    n = a.fell.shape[0]
    f32, nan = np.float32, np.nan
    ss = np.broadcast_to(np.asarray(steady_start if steady_start is not None else np.nan, float), (n,))

    def where(ok, x):
        return np.where(ok, np.asarray(x, np.float64), nan)

    def div32(num, den):  # float32 sums over a count, NaN where the count is 0
        den = np.asarray(den)
        with np.errstate(divide="ignore", invalid="ignore"):
            return where(den > 0, num / np.maximum(den, 1).astype(f32))

    def share(num, den):  # counts over a count, float64, NaN where the count is 0
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(den > 0, num / np.maximum(den, 1), nan)

    ns, pt = a.n_steady, a.push_ticks
    npush, nssp = a.pushes.sum(axis=1), a.ssp_ticks.sum(axis=1)
    steady = ns > 0
    lm32 = a.len_sum / np.maximum(ns, 1).astype(f32)
    var32 = a.len_sq / np.maximum(ns, 1).astype(f32) - (lm32.astype(np.float64) ** 2).astype(f32)
    dist32 = a.y - a.y0
    dist = dist32.astype(np.float64)
    cot_ok = dist > 0.05
    denom = (total_mass * G * np.where(cot_ok, dist, 1.0)).astype(f32)
    band, mband = a.v_inst_max > -1e8, a.v_avg_max > -1e8
    cols = {
        "walker": np.arange(n, dtype=np.int64),
        "fell": a.fell.astype(bool),
        "t_fall": where(a.fell, a.t_fall),
        "diverged": a.diverged.astype(bool),
        "t_diverged": where(a.diverged, a.t_div),
        "time": a.t.astype(np.float64),
        "distance": dist,
        "steps": a.steps.astype(np.int64),
        "steady_steps": ns.astype(np.int64),
        "speed_err_mean": div32(a.err_sum, ns),
        "speed_err_rms": where(steady, np.sqrt(a.err_sq / np.maximum(ns, 1).astype(f32))),
        "speed_err_max": where(steady, a.err_max),
        "speed_max": where(steady, a.v_max),
        "speed_min": where(steady, a.v_min),
        "step_length_mean": where(steady, lm32),
        "step_length_std": where(steady, np.sqrt(np.maximum(var32, f32(0.0)))),
        "push_dir_err_mean_deg": where(pt > 0, np.degrees(a.push_err_sum / np.maximum(pt, 1).astype(f32))),
        "push_dir_err_max_deg": where(pt > 0, np.degrees(a.push_err_max)),
        "cap_activations": a.cap_count.astype(np.int64),
        "unload_ticks": a.unload_ticks.astype(np.int64),
        "unload_longest_s": a.unload_max_run * dt,
        "cost_of_transport": where(cot_ok, a.energy / denom),
        "pushes": npush.astype(np.int64),
        "push_end_tar": a.pushes[:, 0].astype(np.int64),
        "push_end_liftoff": a.pushes[:, 1].astype(np.int64),
        "push_end_timer": a.pushes[:, 2].astype(np.int64),
        "push_timer_share": share(a.pushes[:, 2], npush),
        "push_time_mean": div32(a.push_time_sum, npush),
        "push_impulse_ratio": where(a.impulse_cmd > 0, a.impulse / np.where(a.impulse_cmd > 0, a.impulse_cmd, f32(1))),
        "ssp_heel_share": share(a.ssp_ticks[:, 0], nssp),
        "ssp_toe_share": share(a.ssp_ticks[:, 1], nssp),
        "ssp_flat_share": share(a.ssp_ticks[:, 2], nssp),
        "heel_toe_per_step": a.heel_toe / np.maximum(a.steps, 1),
        "leg_gap_min": a.leg_gap_min.astype(np.float64),
        "speed_inst_min": where(band, a.v_inst_min),
        "speed_inst_max": where(band, a.v_inst_max),
        "speed_1s_min": where(mband, a.v_avg_min),
        "speed_1s_max": where(mband, a.v_avg_max),
        "pelvis_yaw_max": where(a.yaw_max >= 0, a.yaw_max),
    }
    div = cols["diverged"]
    for k, kind in METRICS.items():  # a diverged walker's float metrics are withheld
        if kind == "float" and k not in KEPT_WHEN_DIVERGED:
            cols[k] = np.where(div, nan, cols[k])
    res = Results({**cols, "missing": np.empty(n, object)})
    for i in range(n):
        res.columns["missing"][i] = (_withheld(res.columns["t_diverged"][i]) if div[i]
                                     else _missing(res, i, float(ss[i]), t_end))
    return res


KEPT_WHEN_DIVERGED = ("time", "t_fall", "t_diverged")  # the float entries a diverged row keeps


def _withheld(t_diverged: float) -> str:
    """``missing`` of a diverged walker's row (its float metrics are NaN, :func:`summarize`)."""
    return (f"all float metrics: the state diverged at {t_diverged:.3f} s (non-finite or "
            f"past any physical speed; frozen since), so they are withheld")


def _missing(res: Results, i: int, steady_start: float, t_end: float | None) -> str:
    """Why walker ``i``'s empty metrics are empty, as ``"group: reason; ..."`` ("" if none is)."""
    c = res.columns
    def window() -> str:
        if t_end is not None and steady_start == steady_start and steady_start >= t_end - 1e-9:
            return (f"the steady window starts at {steady_start:g} s, at or after the end of the "
                    f"run ({t_end:g} s)")
        if c["fell"][i] and steady_start == steady_start and c["t_fall"][i] < steady_start:
            return f"fell at {c['t_fall'][i]:.2f} s, before the steady window (from {steady_start:g} s)"
        return "no step completed in the steady window"

    nan = lambda k: bool(np.isnan(c[k][i]))
    out = []
    if nan("speed_err_mean"):
        out.append(f"speed_err_*, speed_max/min, step_length_*: {window()}")
    if nan("speed_inst_min") or nan("speed_1s_min"):
        out.append("speed_inst_*, speed_1s_*: " + (window() if nan("speed_inst_min") else
                                                     "less than 1 s of the steady window walked"))
    if nan("pelvis_yaw_max"):
        out.append(f"pelvis_yaw_max: {window()}")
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
