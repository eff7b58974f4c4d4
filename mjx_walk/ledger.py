"""Energy ledger per step: the push's work against the landing loss (the paper's principle, II).

From a trajectory recorded at every control tick (``mjx-walk run ... --record 1 --set
output.record_hz=1000`` on the 1 kHz control) MuJoCo's own C functions, not the rollout,
recompute frame by frame the potential and kinetic energy (``mj_energyPos``/``mj_energyVel``
through ``mj_forward`` with the energy flag) and the forces that act over each tick: the
actuators', the passive ones (joint damping), the constraint forces (contacts, joint limits) and
a scenario's external push on the torso. Per step (touchdown to the next touchdown) their work is
summed and the balance

    dKE + dPE = W_act + W_passive + W_constraint + W_external

is checked; its residual is the ledger's numerical error (the work of a tick is taken with the
forces at its start and the mean of its end velocities; MuJoCo C's constraint solve is not the
MJX one). Named terms per step:

- ``w_push``: work of the trailing leg's actuators (hip, knee, ankle) while it pushes (f_des > 0);
- ``w_act_pos`` / ``w_act_neg``: positive / negative actuator work summed joint by joint;
- ``w_impact``: constraint work from touchdown to the end of the landing impact (LIP), the
  landing loss; ``w_constraint``: all constraint work of the step;
- ``impulse`` / ``impulse_cmd``: the trailing foot's ground-reaction impulse while pushing and
  the commanded f(i) x push duration;
- ``w_stance_<joint>`` / ``w_other_<joint>``: actuator work of each leg joint (``LEG_JOINTS``),
  of the leg in stance at each tick (the leading leg in double support) and of the other one
  (swing, or trailing while it pushes); ``w_waist``, ``w_arms``: the rest. They sum to ``w_act``.

Host-side numpy and MuJoCo only (an edge module, like ``report``).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from mjx_walk.errors import UserError

LIP_PHASE = 2  # mjx_walk.control.state.LIP
NEEDED = ("t", "qpos", "qvel", "out.ctrl", "out.f_des", "step", "phase", "stance", "foot_force")
LEG_JOINTS = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
SIDES = ("left", "right")


class LedgerError(UserError, ValueError):
    """A trajectory the ledger cannot balance (fields missing, frames too sparse)."""


def _walker(frames, name, w):
    a = np.asarray(frames[name])
    return a[:, w] if a.ndim >= 2 else a


def tick_powers(model, qpos, qvel, ctrl, dt, ext_force=None, ext_body=None):
    """Per tick k >= 1 (state k-1 -> k): energies at every frame and the work of each force over the tick.

    Returns a dict of arrays: ``pe``, ``ke`` (n,) J; ``w_act`` (n, nu) per actuator, ``w_passive``,
    ``w_constraint``, ``w_ext`` (n,) J (entry 0 is 0). ``ctrl[k]`` is the control applied during
    tick k (as the rollout records it); ``ext_force[k]`` (n, 3) N on ``ext_body``'s mass centre.
    """
    import mujoco

    m = model
    flags = m.opt.enableflags
    m.opt.enableflags = flags | int(mujoco.mjtEnableBit.mjENBL_ENERGY)  # restored below
    d = mujoco.MjData(m)
    n = len(qpos)
    pe, ke = np.zeros(n), np.zeros(n)
    w_act = np.zeros((n, m.nu))
    w_pas, w_con, w_ext = np.zeros(n), np.zeros(n), np.zeros(n)
    dof = m.jnt_dofadr[m.actuator_trnid[:, 0]]
    gear = m.actuator_gear[:, 0]
    jac = np.zeros((3, m.nv))
    for k in range(n):
        d.qpos[:], d.qvel[:] = qpos[k], qvel[k]
        d.ctrl[:] = ctrl[min(k + 1, n - 1)]  # the control of the tick that starts here
        mujoco.mj_forward(m, d)
        pe[k], ke[k] = d.energy[0], d.energy[1]
        if k + 1 < n:
            v = 0.5 * (qvel[k] + qvel[k + 1])
            w_act[k + 1] = d.actuator_force * gear * v[dof] * dt
            w_pas[k + 1] = d.qfrc_passive @ v * dt
            w_con[k + 1] = d.qfrc_constraint @ v * dt
            if ext_force is not None and np.any(ext_force[k + 1]):
                mujoco.mj_jac(m, d, jac, None, d.xipos[ext_body], ext_body)
                w_ext[k + 1] = (jac.T @ ext_force[k + 1]) @ v * dt
    m.opt.enableflags = flags
    return {"pe": pe, "ke": ke, "w_act": w_act, "w_passive": w_pas, "w_constraint": w_con, "w_ext": w_ext}


def step_ledger(frames, model, cfg, walker: int = 0) -> list[dict]:
    """Per-step energy ledger of one recorded walker (one dict per complete step, SI units)."""
    import mujoco

    missing = [k for k in NEEDED if k not in frames]
    if missing:
        raise LedgerError(f"the trajectory lacks {', '.join(missing)} (record it with this version's "
                          "`mjx-walk run --record N`)")
    t = _walker(frames, "t", walker).astype(float)
    if t.size < 3:
        raise LedgerError("fewer than 3 frames recorded")
    dt = float(np.median(np.diff(t)))
    ctrl_dt = cfg.sim.control_dt
    if dt > 1.5 * ctrl_dt:
        raise LedgerError(f"frames are {dt * 1e3:.3g} ms apart; the ledger needs every control tick "
                          f"({ctrl_dt * 1e3:g} ms): --set output.record_hz={1 / ctrl_dt:g}")
    qpos = _walker(frames, "qpos", walker).astype(float)
    qvel = _walker(frames, "qvel", walker).astype(float)
    ctrl = _walker(frames, "out.ctrl", walker).astype(float)
    f_des = _walker(frames, "out.f_des", walker).astype(float)
    step = _walker(frames, "step", walker).astype(int)
    phase = _walker(frames, "phase", walker).astype(int)
    stance = _walker(frames, "stance", walker).astype(int)
    foot = _walker(frames, "foot_force", walker).astype(float)  # (n, 2, 3)

    sc = cfg.scenario
    torso = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "torso")
    ext = None
    if "ext_force" in frames:  # the force each tick applied (push and hand), recorded by this version
        ext = _walker(frames, "ext_force", walker).astype(float)
        ext = ext if np.any(ext) else None
    elif sc.push.time >= 0 and (sc.push.force_x or sc.push.force_y):  # older recordings: from the config
        on = (t - dt >= sc.push.time) & (t - dt < sc.push.time + sc.push.duration)  # tick k starts at t - dt
        ext = np.where(on[:, None], np.array([sc.push.force_x, sc.push.force_y, 0.0]), 0.0)
    pw = tick_powers(model, qpos, qvel, ctrl, ctrl_dt, ext, torso)
    act_names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(model.nu)]
    leg_act = np.array([[act_names.index(f"{s}_{j}") for j in LEG_JOINTS] for s in SIDES])
    waist_act = [i for i, n in enumerate(act_names) if n.startswith("waist_")]
    arm_act = sorted(set(range(model.nu)) - set(leg_act.ravel().tolist()) - set(waist_act))

    touch = np.flatnonzero(np.diff(step) > 0) + 1  # frames at which a touchdown was counted
    rows = []
    for a, b in zip(touch[:-1], touch[1:]):
        k = np.arange(a + 1, b + 1)  # ticks of this step
        e0, e1 = pw["pe"][a] + pw["ke"][a], pw["pe"][b] + pw["ke"][b]
        wa = pw["w_act"][k]
        trailing = 1 - stance[k]  # the leg behind the landing one
        pushing = f_des[k] > 0
        w_push = float(np.sum(wa[np.arange(len(k))[:, None], leg_act[trailing]].sum(axis=1) * pushing))
        lip = np.flatnonzero(phase[k] == LIP_PHASE)
        lip_end = k[0] + (lip[-1] + 1 if lip.size else 0)  # ticks up to the end of the landing impact
        w_impact = float(pw["w_constraint"][a + 1:lip_end + 1].sum()) if lip.size else 0.0
        grf = np.linalg.norm(foot[k, :, :], axis=-1)[np.arange(len(k)), trailing]
        rows_k = np.arange(len(k))[:, None]
        w_stance = wa[rows_k, leg_act[stance[k]]].sum(axis=0)  # (6,) per leg joint
        w_other = wa[rows_k, leg_act[trailing]].sum(axis=0)
        w_act = float(wa.sum())
        w_con = float(pw["w_constraint"][k].sum())
        w_pas = float(pw["w_passive"][k].sum())
        w_ext = float(pw["w_ext"][k].sum())
        d_ke = float(pw["ke"][b] - pw["ke"][a])
        d_pe = float(pw["pe"][b] - pw["pe"][a])
        resid = (e1 - e0) - (w_act + w_pas + w_con + w_ext)
        gross = float(np.abs(wa).sum() + np.abs(pw["w_constraint"][k]).sum() + np.abs(pw["w_passive"][k]).sum())
        rows.append({
            "step": int(step[a]), "t_start": float(t[a]), "t_end": float(t[b]), "duration": float(t[b] - t[a]),
            "w_push": w_push, "w_act": w_act, "w_act_pos": float(np.maximum(wa, 0).sum()),
            "w_act_neg": float(np.minimum(wa, 0).sum()), "w_passive": w_pas, "w_constraint": w_con,
            "w_impact": w_impact, "w_external": w_ext, "d_ke": d_ke, "d_pe": d_pe, "residual": float(resid),
            "residual_share": float(abs(resid) / gross) if gross > 0 else math.nan,
            "push_time": float(pushing.sum() * ctrl_dt),
            "impulse": float(np.sum(grf * pushing) * ctrl_dt),
            "impulse_cmd": float(np.sum(f_des[k] * pushing) * ctrl_dt),
            **{f"w_stance_{j}": float(w) for j, w in zip(LEG_JOINTS, w_stance)},
            **{f"w_other_{j}": float(w) for j, w in zip(LEG_JOINTS, w_other)},
            "w_waist": float(wa[:, waist_act].sum()), "w_arms": float(wa[:, arm_act].sum()),
        })
    return rows


def summary(rows: list[dict]) -> dict:
    """Whole-walk sums and the balance's worst and typical residuals."""
    if not rows:
        return {"steps": 0}
    s = lambda k: float(sum(r[k] for r in rows))
    res = np.array([r["residual_share"] for r in rows])
    cmd = s("impulse_cmd")
    return {"steps": len(rows), "w_push": s("w_push"), "w_impact": s("w_impact"), "w_act": s("w_act"),
            "w_act_pos": s("w_act_pos"), "w_act_neg": s("w_act_neg"), "w_constraint": s("w_constraint"),
            "w_passive": s("w_passive"), "w_external": s("w_external"), "d_energy": s("d_ke") + s("d_pe"),
            "residual": s("residual"),
            "residual_share_median": float(np.nanmedian(res)), "residual_share_max": float(np.nanmax(res)),
            "impulse_ratio": s("impulse") / cmd if cmd > 0 else math.nan}


def joint_table(rows: list[dict]) -> list[tuple[str, float, float]]:
    """Mean actuator work per step by leg joint, J: (joint, stance leg, other leg), then waist and arms."""
    n = max(len(rows), 1)
    mean = lambda key: float(sum(r[key] for r in rows)) / n
    out = [(j, mean(f"w_stance_{j}"), mean(f"w_other_{j}")) for j in LEG_JOINTS]
    return out + [("waist", mean("w_waist"), math.nan), ("arms", mean("w_arms"), math.nan)]


def write_csv(rows: list[dict], path) -> Path:
    """The per-step rows as CSV (atomic: a temporary file renamed)."""
    path = Path(path)
    tmp = path.with_name("." + path.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else ["step"])
        w.writeheader()
        w.writerows(rows)
    tmp.replace(path)
    return path


def figure(rows: list[dict], path, title: str = "") -> Path:
    """Per step: push work against landing loss and the whole balance; push impulse against f(i) x duration."""
    from mjx_walk.plots import new_figure

    path = Path(path)
    fig = new_figure(12, 4.5)
    ax1, ax2 = fig.subplots(1, 2)
    if not rows:
        for ax in (ax1, ax2):
            ax.text(0.5, 0.5, "no complete step recorded", ha="center", va="center", transform=ax.transAxes)
        fig.savefig(path)
        return path
    i = np.array([r["step"] for r in rows])
    g = lambda k: np.array([r[k] for r in rows])
    ax1.plot(i, g("w_push"), ".-", ms=3, lw=0.8, label="push: trailing-leg actuator work while pushing")
    ax1.plot(i, -g("w_impact"), ".-", ms=3, lw=0.8, label="landing loss: -(constraint work in the LIP)")
    ax1.plot(i, g("w_act"), lw=0.8, label="all actuators, net")
    ax1.plot(i, g("d_ke") + g("d_pe"), lw=0.8, color="k", label="dKE + dPE")
    ax1.plot(i, g("residual"), lw=0.8, color="0.5", ls=":", label="balance residual")
    ax1.axhline(0, color="0.7", lw=0.6)
    ax1.set_xlabel("step i")
    ax1.set_ylabel("work per step, J")
    ax1.set_title("(a) energy per step", fontsize=10, loc="left")
    ax1.legend(fontsize=7)
    cmd, act = g("impulse_cmd"), g("impulse")
    ax2.plot(cmd, act, "o", ms=3)
    hi = max(float(np.nanmax(cmd)) if cmd.size else 1.0, 1e-3) * 1.1
    ax2.plot([0, hi], [0, hi], color="0.6", lw=0.8, ls="--", label="actual = commanded")
    ratio = act.sum() / cmd.sum() if cmd.sum() > 0 else math.nan
    ax2.set_xlabel("commanded f(i) x push duration, N s")
    ax2.set_ylabel("trailing foot's ground-reaction impulse while pushing, N s")
    ax2.set_title(f"(b) push impulse per step (all steps: {ratio:.0%} of commanded)", fontsize=10, loc="left")
    ax2.legend(fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.savefig(path)
    return path
