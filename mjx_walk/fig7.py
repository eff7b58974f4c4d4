"""The paper's Fig. 7 for one walker: its signals, derived once from the recorded frames
(:func:`signals`), and the six PNG panels drawn from them (:func:`figure`). The Rerun view logs the
same signals (:func:`mjx_walk.viz.series_values`).

Panels: (a) speed against target, (b) step length, (c) the desired push force f(i), (d) the push
over two steps, (e) both feet's ground reactions from a landing to the lift-off, (f) the push
direction error. Matplotlib is used through ``Figure`` + the Agg canvas only (no pyplot).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from mjx_walk.control.state import DSP, LIP
from mjx_walk.plots import nanmean, new_figure


def _field(frames, name: str, walker: int | None):
    """A recorded field (dotted for ``out.*``) of a Frame or of a mapping of flat names (as
    trajectory.npz holds them), for walker ``walker`` of ``(n_frames, R, ...)`` leaves, or as it
    is for one walker's ``(n_frames, ...)`` leaves (``walker=None``)."""
    if isinstance(frames, Mapping):
        v = frames[name]
    else:
        v = frames
        for part in name.split("."):
            v = getattr(v, part)
    a = np.asarray(v)
    return a[:, walker] if walker is not None else a


def step_starts(step) -> np.ndarray:
    """Indices of the first recorded frame of each step index (frame 0 included)."""
    step = np.asarray(step)
    if step.size == 0:
        return np.zeros(0, int)
    return np.concatenate([[0], np.nonzero(np.diff(step) != 0)[0] + 1])


@dataclasses.dataclass(frozen=True)
class Signals:
    """One walker's Fig. 7 signals: per frame (``(n,)``; ``foot_force`` ``(n, 2, 3)``, N) and per
    step (values at ``starts``, the first frame of each step, or ``touchdowns``, the starts after
    frame 0, where the step's own values are set)."""

    t: np.ndarray  # s
    step: np.ndarray  # step index i
    phase: np.ndarray  # mjx_walk.control.state phase numbers
    stance: np.ndarray  # leading leg: 0 left, 1 right
    v_torso: np.ndarray  # torso mass-centre forward speed, m/s
    v_step: np.ndarray  # per-step average speed v_a(i), m/s (held through the step)
    v_target: np.ndarray  # target speed v_d(t), m/s
    f_des: np.ndarray  # commanded push magnitude, N (0 when not pushing)
    f_push: np.ndarray  # trailing-foot |GRF| while pushing, N
    dir_err_deg: np.ndarray  # angle(GRF, P->O), deg
    push_loaded: np.ndarray  # pushing on a loaded trailing foot (the ticks panel (f) counts)
    foot_force: np.ndarray  # both feet's GRF, N, (n, 2, 3)
    step_length: np.ndarray  # m (held through the step)
    f_step: np.ndarray  # f(i), N (held through the step)
    starts: np.ndarray
    touchdowns: np.ndarray

    @property
    def pushing(self) -> np.ndarray:
        """Frames in double support with a push commanded."""
        return (self.phase == DSP) & (self.f_des > 0)

    @property
    def trailing_grf(self) -> np.ndarray:
        """The trailing (non-stance) foot's GRF, N, (n, 3)."""
        return self.foot_force[np.arange(self.t.size), 1 - self.stance]

    def step_target(self) -> np.ndarray:
        """Mean target speed over the step that each touchdown ends (NaN where unrecorded), m/s."""
        out = []
        for k in self.touchdowns:
            prev = self.step == self.step[k] - 1
            out.append(self.v_target[prev].mean() if prev.any() else np.nan)
        return np.array(out, np.float64)


def signals(frames, walker: int | None = 0) -> Signals:
    """The Fig. 7 signals of one walker of ``frames`` (an ``engine.Frame`` or a mapping of flat
    names; see :func:`_field` for ``walker``)."""
    f = lambda name, dtype=np.float64: _field(frames, name, walker).astype(dtype)  # noqa: E731
    step = f("step", np.int64)
    f_des = f("out.f_des")
    try:
        loaded = f("out.push_loaded", bool)
    except (KeyError, AttributeError):  # older trajectory files: every commanded push
        loaded = f_des > 0
    starts = step_starts(step)
    return Signals(
        t=f("t"), step=step, phase=f("phase", np.int64), stance=f("stance", np.int64),
        v_torso=f("v_torso"), v_step=f("v_step"), v_target=f("v_target"), f_des=f_des,
        f_push=f("out.f_push_actual"), dir_err_deg=np.degrees(f("out.push_dir_err")),
        push_loaded=loaded, foot_force=f("foot_force"), step_length=f("step_length"),
        f_step=f("f_step"), starts=starts, touchdowns=starts[1:])


# --------------------------------------------------------------------------- the PNG


def _empty(ax, msg: str):
    ax.text(0.5, 0.5, msg, ha="center", va="center", transform=ax.transAxes, color="0.4",
            fontsize=9, wrap=True)


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) index runs where ``mask`` is true."""
    m = np.concatenate([[False], mask.astype(bool), [False]])
    d = np.diff(m.astype(int))
    return list(zip(np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]))


def figure(frames, cfg, path) -> Path:
    """Draw the paper's Fig. 7 panels (a)-(f) for walker 0 of a recorded trajectory to ``path``.

    ``frames``: :class:`mjx_walk.engine.Frame` with leaves shaped (n_frames, n_recorded, ...) (or a
    mapping of flat names such as ``"out.f_des"``, as saved in trajectory.npz). Panels without
    data (no steps, no push) are drawn empty with a note.
    """
    from matplotlib.ticker import MaxNLocator

    path = Path(path)
    fig = new_figure(12, 11)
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
    if frames is None or _field(frames, "t", 0).size == 0:
        for ax in axs:
            _empty(ax, "no trajectory recorded")
        fig.savefig(path)
        return path

    s = signals(frames, 0)
    t, phase, f_des = s.t, s.phase, s.f_des
    inc = s.touchdowns  # frames where a new step was counted
    dt_rec = float(np.median(np.diff(t))) if t.size > 1 else float("nan")

    # (a) speed
    ax = axs[0]
    ax.plot(t, s.v_torso, lw=0.7, color="0.55", label="v_torso (instantaneous)")
    ax.plot(t, s.v_step, drawstyle="steps-post", lw=1.5, label="v_step (per step)")
    ax.plot(t, s.v_target, "--", color="k", lw=1.2, label="v_target")
    ax.set_xlabel("time, s")
    ax.set_ylabel("forward speed, m/s")
    ax.legend(fontsize=8)

    # (b), (c) per step
    nums = s.step[inc]
    for ax, values, ylab in ((axs[1], s.step_length, "step length, m"), (axs[2], s.f_step, "f(i), N")):
        if inc.size == 0:
            _empty(ax, "no steps in this run")
        else:
            ax.plot(nums, values[inc], "o-", ms=3)
        ax.set_xlabel("step i")
        ax.set_ylabel(ylab)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))

    def shade_dsp(ax, lo, hi):
        for a, b in runs(phase[lo:hi] == DSP):
            ax.axvspan(t[lo + a], t[min(lo + b, t.size - 1)], color="C2", alpha=0.12, lw=0)

    # (d) two steps late in the run that end at or before the last push (a fallen walker stops)
    ax = axs[3]
    pushed_idx = np.nonzero(f_des > 0)[0]
    inc_d = inc[inc <= pushed_idx[-1] + 1] if pushed_idx.size else inc
    if inc_d.size >= 2:
        inc = inc_d
    if inc.size >= 2:
        lo, hi = (inc[-3], inc[-1]) if inc.size >= 3 else (inc[0], inc[-1])
        sl = slice(lo, hi + 1)
        ax.plot(t[sl], f_des[sl], drawstyle="steps-post", label="desired f_des")
        ax.plot(t[sl], s.f_push[sl], lw=1.0, label="actual |GRF| of pushing foot")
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
    spells = [r for r in runs((phase == LIP) | (phase == DSP)) if r[1] < t.size]  # complete ones
    pushed = [r for r in spells if (f_des[r[0]:r[1]] > 0).any()]
    pick = (pushed or spells or [None])[-1]
    if pick is None:
        _empty(ax, "no double support recorded")
    else:
        a, b = pick
        b = min(b + 1, t.size)  # include the frame that ends it
        tm = (t[a:b] - t[a]) * 1e3
        lead = s.stance[a]  # the landing leg leads
        ff = np.linalg.norm(s.foot_force[a:b], axis=-1)  # (n, 2)
        ax.plot(tm, f_des[a:b], drawstyle="steps-post", color="k", lw=1.0, label="desired push f_des")
        ax.plot(tm, ff[:, lead], "o-", ms=2.5, label="leading foot |GRF|")
        ax.plot(tm, ff[:, 1 - lead], "s-", ms=2.5, label="trailing foot |GRF|")
        for r0, r1 in runs(phase[a:b] == DSP):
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
    m, dir_err = s.push_loaded, s.dir_err_deg
    if m.any():
        ax.plot(t[m], dir_err[m], ".", ms=3)
        ax.axhline(nanmean(dir_err[m]), color="C1", lw=1, label=f"mean {nanmean(dir_err[m]):.1f} deg")
        ax.legend(fontsize=8)
    else:
        _empty(ax, "no push recorded (f_des = 0 throughout)")
    ax.set_xlabel("time, s")
    ax.set_ylabel("angle(GRF, P->O), deg")
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    fig.savefig(path)
    return path
