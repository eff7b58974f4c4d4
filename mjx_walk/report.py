"""Sweep reports: heat maps, line plots and ranked settings of a sweep directory's rows (the
paper's Fig. 7 of one walker is :mod:`mjx_walk.fig7`).

Matplotlib is used through ``Figure`` + the Agg canvas only (no pyplot, no global backend).
"""

from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path

import numpy as np

from mjx_walk.errors import UserError, did_you_mean
from mjx_walk.plots import nanmean, nanstd, new_figure
from mjx_walk.tables import format_table  # noqa: F401  (the ranked table; re-exported)


class ReportError(UserError, ValueError):
    """A report that cannot be drawn (missing directory, unknown axis...)."""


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
        "speed_err_rms": nanmean(np.asarray(cols["speed_err_rms"], float)[idx]),
        "speed_err_abs": nanmean(np.abs(np.asarray(cols["speed_err_mean"], float)[idx])),
        "time_standing": nanmean(np.asarray(cols["time"], float)[idx]),
        "t_fall_mean": nanmean(t_fall[fell]) if fell.any() else float("nan"),
        "steady_walkers": int((np.asarray(cols["steady_steps"])[idx] > 0).sum()),
        "steps_mean": nanmean(np.asarray(cols["steps"], float)[idx]),
        "step_length_mean": nanmean(np.asarray(cols["step_length_mean"], float)[idx]),
        "distance_mean": nanmean(np.asarray(cols["distance"], float)[idx]),
        "cost_of_transport": nanmean(np.asarray(cols["cost_of_transport"], float)[idx]),
        "speed_err_abs_std": nanstd(np.abs(np.asarray(cols["speed_err_mean"], float)[idx])),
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


def sweep_rows(out_dir) -> tuple[dict, dict]:
    """``(manifest, rows as {column: list})`` of a sweep directory, for the scripts that compare
    sweeps (scripts/compare_sweeps.py, push_curves.py); a ReportError when DIR is not one."""
    from mjx_walk.sweep.store import NEEDS_REPORT, SweepError, SweepStore

    store = SweepStore(out_dir)
    try:
        return store.manifest(NEEDS_REPORT), store.read_rows().to_pydict()
    except SweepError as e:
        raise ReportError(str(e)) from None


def labelled_dirs(specs: list[str]) -> list[tuple[str, str]]:
    """``LABEL=DIR`` arguments as ``(label, dir)`` pairs; a ReportError names one without a DIR."""
    out = []
    for spec in specs:
        label, _, d = spec.partition("=")
        if not d:
            raise ReportError(f"{spec!r}: give LABEL=DIR")
        out.append((label, d))
    return out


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

    fig = new_figure(max(5.0, 0.45 * len(xs) + 3.0), max(4.0, 0.35 * len(ys) + 2.5))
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
                lab = lab.replace(" ", "\n") if len(xs) > 6 else lab  # narrow cells: a word a line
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
    fig = new_figure(6.5, 7.5)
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


def _check_axis(name: str, axes: list[str], flag: str) -> str:
    if name in axes:
        return name
    raise ReportError(f"{flag} {name!r} is not a swept axis of this sweep{did_you_mean(name, axes)}; axes: "
                      + (", ".join(axes) or "none"))


def sweep_report(out_dir, x: str | None = None, y: str | None = None, top: int = 10) -> SweepReport:
    """Write ``DIR/report/``: heat maps over (x, y), line plots per axis, ``best.csv``."""
    from mjx_walk.sweep.store import NEEDS_REPORT, SweepError, SweepStore

    store = SweepStore(out_dir)
    out, mpath = store.path, store.manifest_path
    skipped: list = []
    try:
        man, results = store.read(NEEDS_REPORT, skipped)
    except SweepError as e:
        raise ReportError(str(e)) from None
    cols = results.columns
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
