"""Figures and tables: sweep reports (heat maps, line plots, ranked settings) and the paper's
Fig. 7 panels from a recorded trajectory.

Matplotlib is used through ``Figure`` + the Agg canvas only (no pyplot, no global backend).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from mjx_walk.errors import UserError, did_you_mean
from mjx_walk.tables import format_table  # noqa: F401  (the ranked table; re-exported)


class ReportError(UserError, ValueError):
    """A report that cannot be drawn (missing directory, unknown axis...)."""


def _figure(w: float, h: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=110)
    FigureCanvasAgg(fig)
    return fig


def _nanmean(x) -> float:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(x.mean()) if x.size else float("nan")


def _nanstd(x) -> float:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(x.std()) if x.size else float("nan")


def _fmt_val(v) -> str:
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if v == 0:
            return "0"
        if abs(v) >= 1e4 or abs(v) < 1e-3:
            return f"{v:.3g}"
        return f"{v:.4g}"
    return str(v)


# --------------------------------------------------------------------------- sweep statistics

# The row columns group_stats reads.
ROW_COLS = ["walker", "fell", "diverged", "t_fall", "speed_err_rms", "speed_err_mean", "time",
            "steady_steps", "steps", "step_length_mean", "distance", "cost_of_transport"]
STAT_COLS = ["walkers", "survival", "speed_err_rms", "speed_err_abs", "time_standing", "t_fall_mean",
             "steady_walkers", "steps_mean", "step_length_mean", "distance_mean", "cost_of_transport"]


def group_stats(cols: dict, idx: np.ndarray) -> dict:
    """Aggregate walker rows ``idx`` (survival = 1 - mean(fell or diverged); errors relative)."""
    fell = np.asarray(cols["fell"], bool)[idx] | np.asarray(cols["diverged"], bool)[idx]
    t_fall = np.asarray(cols["t_fall"], float)[idx]
    return {
        "walkers": int(idx.size),
        "survival": float(1.0 - fell.mean()) if idx.size else float("nan"),
        "speed_err_rms": _nanmean(np.asarray(cols["speed_err_rms"], float)[idx]),
        "speed_err_abs": _nanmean(np.abs(np.asarray(cols["speed_err_mean"], float)[idx])),
        "time_standing": _nanmean(np.asarray(cols["time"], float)[idx]),
        "t_fall_mean": _nanmean(t_fall[fell]) if fell.any() else float("nan"),
        "steady_walkers": int((np.asarray(cols["steady_steps"])[idx] > 0).sum()),
        "steps_mean": _nanmean(np.asarray(cols["steps"], float)[idx]),
        "step_length_mean": _nanmean(np.asarray(cols["step_length_mean"], float)[idx]),
        "distance_mean": _nanmean(np.asarray(cols["distance"], float)[idx]),
        "cost_of_transport": _nanmean(np.asarray(cols["cost_of_transport"], float)[idx]),
        "speed_err_abs_std": _nanstd(np.abs(np.asarray(cols["speed_err_mean"], float)[idx])),
    }


def groups(cols: dict, keys: list[str]) -> list[tuple[tuple, np.ndarray]]:
    """(values, row indices) per distinct combination of ``keys``, sorted by the values."""
    n = len(cols["walker"])
    if not keys:
        return [((), np.arange(n))]
    d: dict[tuple, list[int]] = {}
    for i, k in enumerate(zip(*[cols[k] for k in keys])):
        d.setdefault(tuple(_py(v) for v in k), []).append(i)
    return [(k, np.asarray(d[k])) for k in sorted(d)]


def _py(v):
    return v.item() if isinstance(v, np.generic) else v


def rank_points(cols: dict, axes: list[str]) -> list[dict]:
    """Grid points ranked: survival (high first), steady RMS speed error (low first; none last),
    mean time standing (long first)."""
    out = []
    for key, idx in groups(cols, axes):
        row = dict(zip(axes, key))
        row.update(group_stats(cols, idx))
        out.append(row)

    def order(r):
        e = r["speed_err_rms"]
        return (-r["survival"], e if math.isfinite(e) else math.inf, -r["time_standing"])

    out.sort(key=order)
    for i, r in enumerate(out):
        r["rank"] = i + 1
    return out




# --------------------------------------------------------------------------- plots


def _numeric(vals) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals)


def _ticks(ax, which: str, vals: list):
    n = len(vals)
    step = max(1, math.ceil(n / 12))
    pos = list(range(0, n, step))
    labels = [_fmt_val(vals[i]) for i in pos]
    if which == "x":
        ax.set_xticks(pos, labels, rotation=45 if n > 6 else 0, ha="right" if n > 6 else "center")
    else:
        ax.set_yticks(pos, labels)


def heat_map(path: Path, mat: np.ndarray, xs: list, ys: list, xname: str, yname: str, title: str,
             cmap: str, vmin=None, vmax=None, unit: str = "", note: str = "",
             empty: np.ndarray | None = None, empty_label: str = "n/a") -> Path:
    """One heat map PNG (cells by value index; blank = no data). Cells where ``empty`` is true
    (walkers ran, but the statistic has no value) are labelled ``empty_label`` instead of n/a."""
    import matplotlib

    fig = _figure(max(5.0, 0.45 * len(xs) + 3.0), max(4.0, 0.35 * len(ys) + 2.5))
    ax = fig.add_subplot(111)
    cm = matplotlib.colormaps[cmap].with_extremes(bad="0.85")
    m = np.ma.masked_invalid(mat)
    im = ax.imshow(m, origin="lower", aspect="auto", cmap=cm, vmin=vmin, vmax=vmax,
                   interpolation="nearest")
    _ticks(ax, "x", xs)
    _ticks(ax, "y", ys)
    ax.set_xlabel(xname)
    ax.set_ylabel(yname)
    ax.set_title(title, fontsize=10)
    cb = fig.colorbar(im, ax=ax)
    if unit:
        cb.set_label(unit)
    if mat.size <= 225:
        for (iy, ix), v in np.ndenumerate(mat):
            if not np.isfinite(v):
                lab = empty_label if empty is not None and empty[iy, ix] else "n/a"
                ax.text(ix, iy, lab, ha="center", va="center", fontsize=7, color="0.4")
                continue
            r, g, b, _ = cm(im.norm(v))
            dark = 0.2126 * r + 0.7152 * g + 0.0722 * b < 0.5  # luminance of the cell colour
            ax.text(ix, iy, _fmt_val(float(v)), ha="center", va="center", fontsize=7,
                    color="white" if dark else "black")
    if note:
        fig.text(0.01, 0.01, note, fontsize=7, color="0.3")
    fig.tight_layout(rect=(0, 0.03 if note else 0, 1, 1))
    fig.savefig(path)
    return path


EMPTY_LABELS = {"t_fall_mean": "no fall", "speed_err_abs": "no steady step"}  # a cell that ran, no value
HEATS = [  # key, title, colormap, vmin, vmax, scale, unit
    ("survival", "survival rate (1 - fell mean)", "viridis", 0.0, 1.0, 1.0, "fraction standing"),
    ("speed_err_abs", "mean |steady speed error|", "magma_r", 0.0, None, 100.0, "% of target"),
    ("t_fall_mean", "mean time of fall (fallen walkers)", "cividis", 0.0, None, 1.0, "s"),
]


def line_plot(path: Path, cols: dict, name: str, log: bool, duration: float) -> Path:
    """Survival, speed error and time of fall against one swept parameter."""
    g = groups(cols, [name])
    vals = [k[0] for k, _ in g]
    st = [group_stats(cols, idx) for _, idx in g]
    numeric = _numeric(vals)
    xs = np.asarray(vals, float) if numeric else np.arange(len(vals))
    fig = _figure(6.5, 7.5)
    axs = fig.subplots(3, 1, sharex=True)
    axs[0].plot(xs, [s["survival"] for s in st], "o-")
    axs[0].set_ylim(-0.05, 1.05)
    axs[0].set_ylabel("survival rate")
    e = np.array([s["speed_err_abs"] for s in st]) * 100
    es = np.array([s["speed_err_abs_std"] for s in st]) * 100
    es = np.where(np.isfinite(es), es, 0)
    lo = np.minimum(es, np.where(np.isfinite(e), e, 0))  # |error| >= 0: the lower bar stops at 0
    axs[1].errorbar(xs, e, yerr=np.vstack([lo, es]), fmt="o-", capsize=3)
    axs[1].set_ylabel("mean |speed error|, %")
    if not np.isfinite(e).any():
        axs[1].text(0.5, 0.5, "no steady steps (no speed error measured)", ha="center",
                    va="center", transform=axs[1].transAxes, color="0.4")
    axs[2].plot(xs, [s["t_fall_mean"] for s in st], "o-", label="mean time of fall (fallen)")
    axs[2].plot(xs, [s["time_standing"] for s in st], "s--", label="mean time standing")
    axs[2].axhline(duration, color="0.6", lw=0.8, ls=":")
    axs[2].set_ylabel("s")
    axs[2].legend(fontsize=8)
    axs[2].set_xlabel(name)
    if numeric and log and (xs > 0).all():
        from matplotlib.ticker import NullFormatter, ScalarFormatter

        axs[2].set_xscale("log")
        axs[2].xaxis.set_major_formatter(ScalarFormatter())  # 100, not 10^2
        axs[2].xaxis.set_minor_formatter(NullFormatter())  # minor labels overlap
        ticks = xs if len(xs) <= 8 else xs[::max(1, len(xs) // 6)]
        axs[2].set_xticks(ticks, [f"{v:.3g}" for v in ticks])
    if not numeric:
        axs[2].set_xticks(xs, [str(v) for v in vals], rotation=30, ha="right")
    n = sum(s["walkers"] for s in st)
    axs[0].set_title(f"{name}: {len(vals)} values, {n} walkers (other axes averaged)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    return path


@dataclasses.dataclass
class SweepReport:
    files: list[Path]
    ranked: list[dict]
    table_text: str
    skipped: list = dataclasses.field(default_factory=list)  # (chunk path, reason) left out


def read_manifest(mpath: Path) -> dict:
    """A sweep's manifest.json, checked for what a report reads (ReportError naming the file)."""
    try:
        man = json.loads(mpath.read_text(encoding="utf-8"))
    except OSError as e:
        raise ReportError(f"{mpath}: cannot read: {e.strerror or e}") from None
    except ValueError as e:  # JSON or UTF-8
        raise ReportError(f"{mpath}: not valid JSON ({e}); a sweep's manifest as mjx-walk sweep "
                          "writes it is expected") from None
    if not isinstance(man, dict):
        raise ReportError(f"{mpath}: expected a JSON object, got {type(man).__name__}")
    need = {"axes": "a list of the swept names", "walkers": "the walker count",
            "duration_s": "the simulated seconds", "spec": "the expanded spec"}
    for key, what in need.items():
        if key not in man:
            raise ReportError(f"{mpath}: no {key!r} ({what}); not a manifest written by mjx-walk sweep")
    axes, spec = man["axes"], man["spec"]
    if not (isinstance(axes, list) and all(isinstance(a, str) for a in axes)):
        raise ReportError(f"{mpath}: 'axes' must be a list of swept names, got {axes!r:.80}")
    if not (isinstance(spec, dict) and isinstance(spec.get("axes", []), list)
            and all(isinstance(a, dict) and "name" in a for a in spec.get("axes", []))):
        raise ReportError(f"{mpath}: 'spec.axes' must be a list of axis tables with a 'name'")
    if not isinstance(man["walkers"], int) or isinstance(man["walkers"], bool):
        raise ReportError(f"{mpath}: 'walkers' must be an integer, got {man['walkers']!r:.80}")
    d = man["duration_s"]
    if not isinstance(d, (int, float)) or isinstance(d, bool) or not math.isfinite(d):
        raise ReportError(f"{mpath}: 'duration_s' must be a finite number, got {d!r:.80}")
    return man


def _columns(table) -> dict:
    return {name: table.column(name).to_numpy(zero_copy_only=False) for name in table.column_names}


def _check_axis(name: str, axes: list[str], flag: str) -> str:
    if name in axes:
        return name
    raise ReportError(f"{flag} {name!r} is not a swept axis of this sweep{did_you_mean(name, axes)}; axes: "
                      + (", ".join(axes) or "none"))


def sweep_report(out_dir, x: str | None = None, y: str | None = None, top: int = 10) -> SweepReport:
    """Write ``DIR/report/``: heat maps over (x, y), line plots per axis, ``best.csv``."""
    from mjx_walk import sweep

    out = Path(out_dir)
    mpath = out / "manifest.json"
    if not mpath.exists():
        raise ReportError(f"{out}: no manifest.json (not a sweep output directory)")
    man = read_manifest(mpath)
    skipped: list = []
    try:
        table = sweep.read_rows(out, skipped=skipped)
    except sweep.SweepError as e:
        raise ReportError(str(e)) from None
    cols = _columns(table)
    axes = list(man["axes"])
    missing = [a for a in axes + ROW_COLS if a not in cols]
    if missing:
        raise ReportError(f"{out}: the chunks have no column {missing[0]!r} (a swept name of "
                          f"{mpath.name}, or a metric); not rows of this sweep")
    kinds = {a["name"]: a.get("kind") for a in man["spec"].get("axes", [])}
    if x is not None:
        _check_axis(x, axes, "--x")
    if y is not None:
        _check_axis(y, axes, "--y")
    if x is None:
        x = next((a for a in axes if a != y), None)
    if y is None and len(axes) >= 2:
        y = next(a for a in axes if a != x)
    if x is not None and x == y:
        raise ReportError(f"--x and --y are the same axis {x!r}")
    rdir = out / "report"
    rdir.mkdir(exist_ok=True)
    n_rows, n_all = len(cols["walker"]), man["walkers"]
    partial = f" (partial: {n_rows} of {n_all} walkers finished)" if n_rows < n_all else ""
    files: list[Path] = []
    dur = float(man["duration_s"])

    if x is not None and y is not None:
        xs = sorted({_py(v) for v in cols[x]})
        ys = sorted({_py(v) for v in cols[y]})
        cell = {k: group_stats(cols, idx) for k, idx in groups(cols, [x, y])}
        per = [c["walkers"] for c in cell.values()]
        others = [a for a in axes if a not in (x, y)]
        per_txt = f"{min(per)}" if min(per) == max(per) else f"{min(per)}-{max(per)}"
        note = (f"{man['spec'].get('name', '')}: {per_txt} walkers per cell"
                + (f", averaged over {', '.join(others)}" if others else "")
                + f"; {dur:g} s simulated{partial}")
        for key, title, cmap, vmin, vmax, scale, unit in HEATS:
            mat = np.full((len(ys), len(xs)), np.nan)
            ran = np.zeros(mat.shape, bool)
            for (vx, vy), st in cell.items():
                mat[ys.index(vy), xs.index(vx)] = st[key] * scale
                ran[ys.index(vy), xs.index(vx)] = st["walkers"] > 0
            p = rdir / f"heat_{key}__{x}__{y}.png"
            title_k = title
            if key == "t_fall_mean" and not np.isfinite(mat).any() and ran.any():
                title_k = f"{title}: no walker fell"
            files.append(heat_map(p, mat, xs, ys, x, y, title_k, cmap, vmin, vmax, unit, note,
                                  empty=ran, empty_label=EMPTY_LABELS.get(key, "n/a")))
    for name in ([x] if y is None and x is not None else axes):
        p = rdir / f"line__{name}.png"
        files.append(line_plot(p, cols, name, kinds.get(name) in ("logspace", "loguniform"), dur))

    ranked = rank_points(cols, axes)
    csv_cols = ["rank", *axes, *STAT_COLS]
    with open(rdir / "best.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(csv_cols)
        for r in ranked:
            w.writerow(["" if isinstance(r[c], float) and math.isnan(r[c]) else r[c] for c in csv_cols])
    files.append(rdir / "best.csv")
    show = ["rank", *axes, "walkers", "survival", "speed_err_rms", "time_standing", "t_fall_mean",
            "steps_mean"]
    head = (f"best settings of {man['spec'].get('name', out.name)} ({len(ranked)} points, "
            f"{n_rows} walkers, {dur:g} s){partial}: survival, then steady RMS speed error "
            f"(relative), then mean time standing (s)")
    text = head + "\n" + format_table(ranked[:max(top, 0)], show)
    return SweepReport(files=files, ranked=ranked, table_text=text, skipped=skipped)


# --------------------------------------------------------------------------- Fig. 7

LIP_PHASE, DSP_PHASE = 2, 3  # mjx_walk.control.state


def _series(frames, name: str):
    """Walker 0's series of a Frame field (dotted for ``out.*``); also takes a flat mapping."""
    if isinstance(frames, Mapping):
        v = frames[name]
    else:
        v = frames
        for part in name.split("."):
            v = getattr(v, part)
    a = np.asarray(v)
    return a[:, 0] if a.ndim >= 2 else a


def _frame_field(frames, name: str):
    """All recorded walkers' series of a Frame field, shaped (n_frames, n_recorded, ...)."""
    return frames[name] if isinstance(frames, Mapping) else getattr(frames, name)


def _empty(ax, msg: str):
    ax.text(0.5, 0.5, msg, ha="center", va="center", transform=ax.transAxes, color="0.4",
            fontsize=9, wrap=True)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) index runs where ``mask`` is true."""
    m = np.concatenate([[False], mask.astype(bool), [False]])
    d = np.diff(m.astype(int))
    return list(zip(np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]))


def fig7(frames, cfg, path) -> Path:
    """Draw the paper's Fig. 7 panels (a)-(f) for walker 0 of a recorded trajectory to ``path``.

    ``frames``: :class:`mjx_walk.engine.Frame` with leaves shaped (n_frames, n_recorded, ...) (or a
    mapping of flat names such as ``"out.f_des"``, as saved in trajectory.npz). Panels without
    data (no steps, no push) are drawn empty with a note.
    """
    from matplotlib.ticker import MaxNLocator

    path = Path(path)
    fig = _figure(12, 11)
    axs = fig.subplots(3, 2).ravel()
    titles = ["(a) speed vs target", "(b) step length", "(c) desired push force f(i)",
              "(d) push force over two steps", "(e) both feet from landing to lift-off",
              "(f) push direction error"]
    for ax, t in zip(axs, titles):
        ax.set_title(t, fontsize=10, loc="left")
    if cfg is not None:
        c, sc = cfg.controller, cfg.scenario
        prof = ", ".join(f"{v:g}@{t:g}s" for t, v in sc.speed_profile)
        fig.suptitle(f"walker 0: k1={c.k1:g}, k2={c.k2:g}, k_vf={c.k_vf:g}; target {prof}; "
                     f"{sc.duration:g} s simulated", fontsize=11)
    if frames is None or _series(frames, "t").size == 0:
        for ax in axs:
            _empty(ax, "no trajectory recorded")
        fig.savefig(path)
        return path

    t = _series(frames, "t").astype(float)
    step = _series(frames, "step").astype(int)
    phase = _series(frames, "phase").astype(int)
    f_des = _series(frames, "out.f_des").astype(float)
    f_act = _series(frames, "out.f_push_actual").astype(float)
    dir_err = np.degrees(_series(frames, "out.push_dir_err").astype(float))
    inc = np.nonzero(np.diff(step) > 0)[0] + 1  # frames where a new step was counted
    dt_rec = float(np.median(np.diff(t))) if t.size > 1 else float("nan")

    # (a) speed
    ax = axs[0]
    ax.plot(t, _series(frames, "v_torso"), lw=0.7, color="0.55", label="v_torso (instantaneous)")
    ax.plot(t, _series(frames, "v_step"), drawstyle="steps-post", lw=1.5, label="v_step (per step)")
    ax.plot(t, _series(frames, "v_target"), "--", color="k", lw=1.2, label="v_target")
    ax.set_xlabel("time, s")
    ax.set_ylabel("forward speed, m/s")
    ax.legend(fontsize=8)

    # (b), (c) per step
    nums = step[inc]
    for ax, field, ylab in ((axs[1], "step_length", "step length, m"),
                            (axs[2], "f_step", "f(i), N")):
        if inc.size == 0:
            _empty(ax, "no steps in this run")
        else:
            ax.plot(nums, _series(frames, field)[inc], "o-", ms=3)
        ax.set_xlabel("step i")
        ax.set_ylabel(ylab)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))

    def shade_dsp(ax, lo, hi):
        for a, b in _runs(phase[lo:hi] == DSP_PHASE):
            ax.axvspan(t[lo + a], t[min(lo + b, t.size - 1)], color="C2", alpha=0.12, lw=0)

    # (d) two steps late in the run
    ax = axs[3]
    # Two steps that end at or before the last push (a walker that fell stops pushing).
    pushed_idx = np.nonzero(f_des > 0)[0]
    inc_d = inc[inc <= pushed_idx[-1] + 1] if pushed_idx.size else inc
    if inc_d.size >= 2:
        inc = inc_d
    if inc.size >= 2:
        lo, hi = (inc[-3], inc[-1]) if inc.size >= 3 else (inc[0], inc[-1])
        sl = slice(lo, hi + 1)
        ax.plot(t[sl], f_des[sl], drawstyle="steps-post", label="desired f_des")
        ax.plot(t[sl], f_act[sl], lw=1.0, label="actual |GRF| of pushing foot")
        shade_dsp(ax, lo, hi + 1)
        ax.legend(fontsize=8)
        if inc.size < 3:
            ax.text(0.02, 0.95, "only one complete step", transform=ax.transAxes, fontsize=8,
                    va="top", color="0.4")
    else:
        _empty(ax, "fewer than two steps: no two-step window")
    ax.set_xlabel("time, s")
    ax.set_ylabel("push force, N")

    # (e) one landing + double support (LIP, DSP): both legs' ground reactions, the paper's Fig. 7e
    ax = axs[4]
    runs = [r for r in _runs((phase == LIP_PHASE) | (phase == DSP_PHASE)) if r[1] < t.size]  # complete ones
    pushed = [r for r in runs if (f_des[r[0]:r[1]] > 0).any()]
    pick = (pushed or runs or [None])[-1]
    if pick is None:
        _empty(ax, "no double support recorded")
    else:
        a, b = pick
        b = min(b + 1, t.size)  # include the frame that ends it
        tm = (t[a:b] - t[a]) * 1e3
        lead = _series(frames, "stance").astype(int)[a]  # the landing leg leads
        ff = np.linalg.norm(np.asarray(_frame_field(frames, "foot_force"))[a:b, 0], axis=-1)  # (n, 2)
        ax.plot(tm, f_des[a:b], drawstyle="steps-post", color="k", lw=1.0, label="desired push f_des")
        ax.plot(tm, ff[:, lead], "o-", ms=2.5, label="leading foot |GRF|")
        ax.plot(tm, ff[:, 1 - lead], "s-", ms=2.5, label="trailing foot |GRF|")
        for r0, r1 in _runs(phase[a:b] == DSP_PHASE):
            ax.axvspan(tm[r0], tm[min(r1, len(tm) - 1)], color="C2", alpha=0.12, lw=0)
        ax.legend(fontsize=8)
        ax.set_xlabel(f"time from the landing at t = {t[a]:.2f} s, ms (DSP shaded)")
        if b - a < 6:
            ax.text(0.02, 0.95, f"only {b - a} frames in this DSP (recorded every "
                    f"{dt_rec * 1e3:.0f} ms): raise output.record_hz", transform=ax.transAxes,
                    fontsize=8, va="top", color="0.3")
    ax.set_ylabel("force, N")

    # (f) push direction error while pushing on a loaded foot
    ax = axs[5]
    try:
        m = _series(frames, "out.push_loaded").astype(bool)
    except (KeyError, AttributeError):
        m = f_des > 0
    if m.any():
        ax.plot(t[m], dir_err[m], ".", ms=3)
        ax.axhline(_nanmean(dir_err[m]), color="C1", lw=1, label=f"mean {_nanmean(dir_err[m]):.1f} deg")
        ax.legend(fontsize=8)
    else:
        _empty(ax, "no push recorded (f_des = 0 throughout)")
    ax.set_xlabel("time, s")
    ax.set_ylabel("angle(GRF, P->O), deg")
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    fig.savefig(path)
    return path
