"""MJX against MuJoCo C: the same controller drives both engines, and the two runs are compared.

One walker of a config is rolled out twice for a few seconds:

- by the engine (MJX, float32), recorded at every control tick;
- by MuJoCo's C engine (``mujoco.MjData`` + ``mujoco.mj_step``, float64) on the very MjModel the
  engine built (same timestep, substeps, solver, iterations, contacts), from the engine's own
  initial state (same seed, same joint noise, same kick), driven tick by tick by the engine's
  :meth:`Engine.control` (sensors + ``control_step``, the scenario's push), jitted once for one
  walker and evaluated on the CPU. The C side's sensors come from the same
  ``sensors.read_sensors`` on an ``mjx.Data`` made from the ``MjData`` (``mjx.put_data``, then
  :func:`slot_map` puts each C contact into the MJX contact slot of its geom pair: ``put_data``
  fills slots by condim only, and the sensors read heel and toe forces by slot).

Both sides record the same quantities at the same moment of a tick (after the control and the
physics substeps: ``xpos`` of the data the sensors of the next tick read, the phase after the
phase update, the torso speed and the heel/toe forces the controller read), stamped with the
tick's start time (the time of its sensors and of its phase decision). The comparison
functions (:func:`window_stats`, :func:`phase_switches`, :func:`compare`) are pure numpy.
"""

from __future__ import annotations

import math
import time

import numpy as np

BODIES = ("pelvis", "torso", "left_foot", "right_foot")
# Time windows of the comparison, s: divergence of two chaotic rollouts grows with time.
WINDOWS = ((0.0, 0.5), (0.5, 1.0), (1.0, 2.0), (2.0, 3.0), (3.0, 5.0), (5.0, math.inf))
N_SWITCHES = 12  # phase switches whose times are compared
MAX_SWITCH_GAP = 0.05  # s: two runs' switches further apart than this are not the same event
FORCE_BIN = 10  # ticks per bin of the binned contact-force comparison
# Tolerances: signal -> {window start: (statistic, limit)}; later windows are reported only.
# 0-0.5 s: the two engines' physics is one to float32 rounding (a model or solver difference shows
# here); 0.5-1 s: the same gait, allowing one discrete event (a phase switch, a touchdown) that
# the rounding moved by a tick. Why these values, and what was measured: docs/check.md.
TOLERANCES = {
    "pelvis_pos": {0.0: ("max", 1e-4), 0.5: ("max", 0.01)},  # m
    "torso_pos": {0.0: ("max", 1e-4), 0.5: ("max", 0.01)},
    "left_foot_pos": {0.0: ("max", 1e-4), 0.5: ("max", 0.01)},
    "right_foot_pos": {0.0: ("max", 1e-4), 0.5: ("max", 0.01)},
    "torso_speed": {0.0: ("max", 1e-3), 0.5: ("max", 0.05)},  # m/s
    "phase": {0.0: ("agree", 0.998), 0.5: ("agree", 0.98)},  # share of ticks in the same phase
    "switch_time": {0.0: ("max", 0.0005), 0.5: ("max", 0.005)},  # s, paired switches in the window
    "heel_force_10ms": {0.0: ("max", 2.0), 0.5: ("rms", 30.0)},  # N, 10 ms means (body weight 294 N)
    "toe_force_10ms": {0.0: ("max", 2.0), 0.5: ("rms", 30.0)},
    # heel_force, toe_force (per tick): reported only, the landing impact chatters at the tick rate
}
SIGNAL_UNITS = {"pelvis_pos": "m", "torso_pos": "m", "left_foot_pos": "m", "right_foot_pos": "m",
                "torso_speed": "m/s", "phase": "share", "heel_force": "N", "toe_force": "N",
                "heel_force_10ms": "N", "toe_force_10ms": "N",
                "switch_time": "s"}


# ----------------------------------------------------------------------------- comparison (numpy)
def window_label(w) -> str:
    """``"0-0.5 s"``, ``"5 s-"``."""
    lo, hi = w
    return f"{lo:g}-{hi:g} s" if math.isfinite(hi) else f"{lo:g} s-"


def window_stats(t, err, windows=WINDOWS) -> list[dict]:
    """Max and RMS of a per-tick error ``err`` (n,) over each window ``[lo, hi)`` of times ``t``.

    Windows with no tick are left out. ``err`` is already a magnitude (a distance, ``|a - b|``).
    """
    t, err = np.asarray(t, float), np.asarray(err, float)
    out = []
    for lo, hi in windows:
        m = (t >= lo - 1e-9) & (t < hi - 1e-9)
        if not m.any():
            continue
        e = err[m]
        out.append({"window": window_label((lo, hi)), "start": lo, "end": hi if math.isfinite(hi) else None,
                    "ticks": int(m.sum()), "max": float(np.max(e)), "rms": float(np.sqrt(np.mean(e**2)))})
    return out


def agreement_stats(t, same, windows=WINDOWS) -> list[dict]:
    """Share of ticks on which two discrete sequences agree (``same`` (n,) bool), per window."""
    t, same = np.asarray(t, float), np.asarray(same, bool)
    out = []
    for lo, hi in windows:
        m = (t >= lo - 1e-9) & (t < hi - 1e-9)
        if m.any():
            out.append({"window": window_label((lo, hi)), "start": lo, "end": hi if math.isfinite(hi) else None,
                        "ticks": int(m.sum()), "agree": float(np.mean(same[m]))})
    return out


def phase_switches(t, phase, n=None) -> list[tuple[float, int, int]]:
    """The phase switches (the first ``n``; all with ``None``): (time of the first tick in the new phase, from, to)."""
    phase = np.asarray(phase).astype(int)
    k = np.flatnonzero(np.diff(phase) != 0)[:n] + 1
    return [(float(t[i]), int(phase[i - 1]), int(phase[i])) for i in k]


def match_switches(a, b, max_gap: float = MAX_SWITCH_GAP, t_end: float | None = None) -> dict:
    """Pair the switches of two runs: a switch of ``a`` with one of ``b`` naming the same
    transition (from -> to) within ``max_gap`` s, the closest pairs first.

    Returns ``pairs`` (index in a, index in b), ``dt`` (b - a of each pair, s), ``matched``,
    ``unmatched_a`` / ``unmatched_b`` (indices of switches of one run that the other lacks) and
    ``first_mismatch`` (the earliest unmatched switch's time, s, or ``None``). With ``t_end`` (the
    runs' last tick, s) a switch within ``max_gap`` of it may have its partner after the end and
    is not counted as unmatched.
    """
    cand = sorted((abs(tb - ta), i, j) for i, (ta, fa, xa) in enumerate(a) for j, (tb, fb, xb) in enumerate(b)
                  if (fa, xa) == (fb, xb) and abs(tb - ta) <= max_gap)
    used_a, used_b, pairs = set(), set(), []
    for _, i, j in cand:  # the closest pairs first: an extra switch in one run takes no partner's place
        if i not in used_a and j not in used_b:
            used_a.add(i)
            used_b.add(j)
            pairs.append((i, j))
    pairs.sort()
    dt = [b[j][0] - a[i][0] for i, j in pairs]
    ua = [i for i in range(len(a)) if i not in {p[0] for p in pairs}]
    ub = [j for j in range(len(b)) if j not in {p[1] for p in pairs}]
    if t_end is not None:
        ua = [i for i in ua if a[i][0] <= t_end - max_gap]
        ub = [j for j in ub if b[j][0] <= t_end - max_gap]
    times = [a[i][0] for i in ua] + [b[j][0] for j in ub]
    return {"pairs": pairs, "dt": dt, "matched": len(pairs), "unmatched_a": ua, "unmatched_b": ub,
            "first_mismatch": min(times) if times else None}


def signal_errors(fa: dict, fb: dict) -> dict:
    """Per-tick error magnitudes of every compared signal, from two frame dicts of one walker.

    Each dict holds ``t`` (n,), ``xpos`` (n, nbody, 3) or ``bodies`` (n, 4, 3) in ``BODIES``
    order, ``v_torso`` (n,), ``heel_force`` / ``toe_force`` (n, 2), ``phase`` (n,). The error of
    a body is the distance between its two positions; of a force the larger of the two feet's
    absolute differences.
    """
    n = min(len(fa["t"]), len(fb["t"]))
    g = lambda f, k: np.asarray(f[k], float)[:n]
    out = {}
    pa, pb = g(fa, "bodies"), g(fb, "bodies")
    for j, name in enumerate(BODIES):
        out[f"{name}_pos"] = np.linalg.norm(pa[:, j] - pb[:, j], axis=-1)
    out["torso_speed"] = np.abs(g(fa, "v_torso") - g(fb, "v_torso"))
    for k in ("heel_force", "toe_force"):
        diff = g(fa, k) - g(fb, k)
        out[k] = np.max(np.abs(diff), axis=-1)
        # The mean force over 10 ms bins (the impulse per 10 ms): the touchdown impact chatters at
        # the tick rate (docs/check.md), and a chatter one tick out of step is not a model difference.
        nb = n // FORCE_BIN
        binned = diff[:nb * FORCE_BIN].reshape(nb, FORCE_BIN, -1).mean(axis=1)
        out[k + "_10ms"] = np.repeat(np.max(np.abs(binned), axis=-1), FORCE_BIN)
    return out


def compare(fa: dict, fb: dict, windows=WINDOWS, tolerances=None) -> dict:
    """Per signal and window, max and RMS of the difference between two runs; pass/fail per tolerance.

    ``fa`` is the reference (MJX), ``fb`` the other engine (C); both as in :func:`signal_errors`.
    Returns ``{"signals": {name: {"unit", "windows": [...], "pass"}}, "switches": {...}, "pass": bool}``;
    a window carries ``stat``, ``limit`` and ``pass`` where a tolerance names it.
    """
    tol = TOLERANCES if tolerances is None else tolerances
    n = min(len(fa["t"]), len(fb["t"]))
    t = np.asarray(fa["t"], float)[:n]
    sig = {}
    for name, err in signal_errors(fa, fb).items():
        sig[name] = {"unit": SIGNAL_UNITS.get(name, ""), "windows": window_stats(t[:len(err)], err, windows)}
    same = np.asarray(fa["phase"])[:n].astype(int) == np.asarray(fb["phase"])[:n].astype(int)
    sig["phase"] = {"unit": "share", "windows": agreement_stats(t, same, windows)}
    sa = phase_switches(t, np.asarray(fa["phase"])[:n])
    sb = phase_switches(t, np.asarray(fb["phase"])[:n])
    m = match_switches(sa, sb, t_end=float(t[-1]) if n else None)
    ts = np.array([sa[i][0] for i, _ in m["pairs"]])
    sig["switch_time"] = {"unit": "s", "windows": window_stats(ts, np.abs(m["dt"]), windows) if len(ts) else []}
    ok_all = True
    for name, s in sig.items():
        limits = tol.get(name, {})
        ok = True
        for w in s["windows"]:
            if w["start"] in limits:
                stat, lim = limits[w["start"]]
                w["stat"], w["limit"] = stat, lim
                w["pass"] = bool(w[stat] >= lim) if stat == "agree" else bool(w[stat] <= lim)
                ok &= w["pass"]
        if name == "switch_time" and limits:
            # a switch that one run has and the other lacks, inside the checked windows, fails too
            hi = max((w[1] for w in windows if w[0] in limits), default=-math.inf)
            if m["first_mismatch"] is not None and m["first_mismatch"] < hi:
                ok = False
        s["pass"] = bool(ok)
        ok_all &= ok
    switches = {"mjx": [list(x) for x in sa], "c": [list(x) for x in sb], **m}
    return {"signals": sig, "switches": switches, "pass": bool(ok_all), "ticks": int(n)}


def _fmt(v, unit) -> str:
    if v is None:
        return "-"
    if unit == "m":
        return f"{v * 1e3:.3g}mm"
    if unit == "s":
        return f"{v * 1e3:.3g}ms"
    if unit == "share":
        return f"{v:.1%}"
    return f"{v:.3g}"


def table(rep: dict) -> str:
    """The comparison as a plain-text table: per signal, per window ``max/rms`` (or agreement), and the verdict."""
    wins = []
    for s in rep["signals"].values():
        for w in s["windows"]:
            if w["window"] not in wins:
                wins.append(w["window"])
    head = ["signal", "stat"] + wins + ["tolerance", "result"]
    rows = []
    for name, s in rep["signals"].items():
        unit = s["unit"]
        by = {w["window"]: w for w in s["windows"]}
        cells = [name, "agree" if unit == "share" else "max/rms"]
        for wl in wins:
            w = by.get(wl)
            if w is None:
                cells.append("-")
            elif unit == "share":
                cells.append(_fmt(w["agree"], unit) + ("*" if w.get("pass") is False else ""))
            else:
                cells.append(f"{_fmt(w['max'], unit)}/{_fmt(w['rms'], unit)}" + ("*" if w.get("pass") is False else ""))
        lim = [f"{w['window']}: {w['stat']} {'>=' if w['stat'] == 'agree' else '<='} {_fmt(w['limit'], unit)}"
               for w in s["windows"] if "limit" in w]
        cells += ["; ".join(lim) or "-", ("pass" if s["pass"] else "FAIL") if lim else "-"]
        rows.append(cells)
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    line = lambda cs: "  ".join(c.ljust(w) if i in (0, 1, len(head) - 2) else c.rjust(w)
                                for i, (c, w) in enumerate(zip(cs, widths)))
    out = [line(head), "-" * len(line(head))] + [line(r) for r in rows]
    return "\n".join(out)


# ----------------------------------------------------------------------------- MJX data from MjData
def slot_map(m, d, slot_geoms: np.ndarray, dim: np.ndarray) -> np.ndarray:
    """For each MJX contact slot, the slot where ``mjx.put_data`` put the C contact of its geom pair.

    ``put_data`` places C contact ``i`` into the first free slot of its condim; MJX lays its slots
    out by geom pair (``sensors.contact_slot_geoms``). Returns ``src`` (nslot,): the put slot to
    read for each MJX slot, ``nslot`` (an empty contact) where no C contact has that pair.
    """
    nslot = len(dim)
    used = np.zeros(nslot, bool)
    src = np.full(nslot, nslot, np.int64)
    for i in range(d.ncon):
        c = d.contact[i]
        cands = [j for j in range(nslot) if dim[j] == c.dim and not used[j]]
        put = cands[0]  # put_data's first fit
        used[put] = True
        pair = {int(c.geom[0]), int(c.geom[1])}
        for j in range(nslot):
            if src[j] == nslot and {int(slot_geoms[j, 0]), int(slot_geoms[j, 1])} == pair:
                src[j] = put
                break
        else:
            raise ValueError(f"C contact {i} between geoms {sorted(pair)} has no MJX slot")
    return src


def efc_rows(src: np.ndarray, dim: np.ndarray, efc_address: np.ndarray, nefc: int, pyramidal: bool) -> np.ndarray:
    """Row map of the efc arrays that goes with :func:`slot_map` (``nefc``: a zero row)."""
    rows = np.arange(nefc)
    nslot = len(dim)
    for j in range(nslot):
        k = int(dim[j])
        nr = 2 * (k - 1) if (k > 1 and pyramidal) else k
        a = int(efc_address[j])
        if a < 0:
            continue
        rows[a:a + nr] = nefc if src[j] == nslot else int(efc_address[src[j]]) + np.arange(nr)
    return rows


class CReference:
    """MuJoCo C driven by the engine's controller, one walker (the engine's MjModel, float64)."""

    def __init__(self, eng):
        import jax
        import jax.numpy as jnp
        import mujoco
        from mujoco.mjx._src import collision_driver, constraint, types

        from mjx_walk.sensors import contact_slot_geoms

        self.eng = eng
        self.m = eng.mj_model
        m = self.m
        self.dim = np.asarray(collision_driver.make_condim(m, impl=types.Impl.JAX))
        efc_type = constraint.make_efc_type(m, self.dim)
        self.efc_address = np.asarray(constraint.make_efc_address(m, self.dim, efc_type))
        self.nefc = int(sum(constraint.counts(efc_type)))
        self.slot_geoms = contact_slot_geoms(m)
        self.pyramidal = m.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
        self.leg_pairs = [(int(self.slot_geoms[j, 0]), int(self.slot_geoms[j, 1])) for j in eng.idx.leg_slots]
        prec = eng.cfg.sim.matmul_precision

        def reslot(dx, src, rows, leg_dist):
            c = dx._impl.contact
            pad = lambda x: jnp.concatenate([x, jnp.zeros((1,) + x.shape[1:], x.dtype)])
            moved = {f: pad(getattr(c, f))[src] for f in ("dist", "pos", "frame", "includemargin", "friction",
                                                           "solref", "solreffriction", "solimp", "geom1",
                                                           "geom2", "geom")}
            empty = src == len(src)
            moved["dist"] = jnp.where(empty, 1e10, moved["dist"])
            if len(eng.idx.leg_slots):
                ls = jnp.asarray(eng.idx.leg_slots)
                moved["dist"] = moved["dist"].at[ls].set(jnp.where(empty[ls], leg_dist, moved["dist"][ls]))
            impl = dx._impl.replace(contact=c.replace(**moved), **{
                f: pad(getattr(dx._impl, f))[rows] for f in ("efc_J", "efc_pos", "efc_margin", "efc_frictionloss",
                                                              "efc_D", "efc_aref", "efc_force")})
            return dx.replace(_impl=impl)

        def control(p, cst, dx, tick, alive, src, rows, leg_dist):
            t = tick.astype(jnp.float32) * eng.ctrl_dt  # as the engine's tick computes it, to the bit
            with jax.default_matmul_precision(prec):
                dx = reslot(dx, src, rows, leg_dist)
                s, out, cst, v_t, ctrl, xfrc = eng.control(p, cst, dx, t, alive)
                return s, out, cst, ctrl, xfrc, eng.fallen(s)

        self._control = jax.jit(control)
        self._reslot = jax.jit(reslot)

    def to_mjx(self, d):
        """``mjx.Data`` of an ``MjData`` with each contact in its MJX slot: (dx, src, rows, leg_dist)."""
        import mujoco
        from mujoco import mjx

        dx = mjx.put_data(self.m, d, impl="jax")
        src = slot_map(self.m, d, self.slot_geoms, self.dim)
        rows = efc_rows(src, self.dim, self.efc_address, self.nefc, self.pyramidal)
        leg = np.array([mujoco.mj_geomDistance(self.m, d, g1, g2, 1.0, None) for g1, g2 in self.leg_pairs],
                       np.float32)
        return dx, src, rows, leg

    def sensors(self, d):
        """The engine's ``Sensors`` read from an ``MjData`` (the C side of a comparison)."""
        from mjx_walk.sensors import read_sensors

        dx, src, rows, leg = self.to_mjx(d)
        return read_sensors(self.eng.idx, self.eng.mx, self._reslot(dx, src, rows, leg))

    def run(self, p1, ws0, duration: float, progress=None) -> dict:
        """Roll one walker out for ``duration`` s from the engine's initial state ``ws0`` (unbatched).

        ``p1``: that walker's ``WalkerParams`` (unbatched). Returns frames as numpy arrays.
        """
        import jax
        import mujoco

        eng = self.eng
        m = self.m
        d = _initial_mjdata(eng, ws0)
        cst = ws0.ctrl
        fell = False
        n = eng.cfg.sim.ticks(duration)
        bodies = np.array([eng.idx.pelvis, eng.idx.torso, eng.idx.foot[0], eng.idx.foot[1]])
        rec = {k: [] for k in ("t", "bodies", "phase", "v_torso", "heel_force", "toe_force", "qpos")}
        t0 = time.perf_counter()
        for k in range(n):
            dx, src, rows, leg = self.to_mjx(d)
            s, out, cst, ctrl, xfrc, fallen = self._control(p1, cst, dx, np.int32(k), not fell, src, rows, leg)
            d.ctrl[:] = np.asarray(ctrl, float)
            d.xfrc_applied[:] = np.asarray(xfrc, float)
            for _ in range(eng.substeps):
                mujoco.mj_step(m, d)
            fell = fell or bool(fallen)
            rec["t"].append(k * eng.ctrl_dt)
            rec["bodies"].append(d.xpos[bodies].copy())
            rec["qpos"].append(d.qpos.copy())
            rec["phase"].append(int(cst.phase))
            rec["v_torso"].append(float(s.torso_com_vel[1]))
            rec["heel_force"].append(np.asarray(s.heel_force, float))
            rec["toe_force"].append(np.asarray(s.toe_force, float))
            if not np.all(np.isfinite(d.qpos)):
                break
            if progress is not None and (k + 1) % 100 == 0:
                progress((k + 1) * eng.ctrl_dt, n * eng.ctrl_dt, time.perf_counter() - t0)
        jax.block_until_ready(cst.phase)
        return {k: np.asarray(v) for k, v in rec.items()}


def mjx_frames(res, eng) -> dict:
    """The compared signals of recorded walker 0 of an engine ``RunResult`` (recorded at every tick)."""
    fr = res.frames
    bodies = np.array([eng.idx.pelvis, eng.idx.torso, eng.idx.foot[0], eng.idx.foot[1]])
    t = np.arange(fr.t.shape[0]) * eng.ctrl_dt  # the tick's start (its sensors' time); fr.t is its end
    return {"t": t, "bodies": np.asarray(fr.xpos[:, 0][:, bodies], float),
            "phase": np.asarray(fr.phase[:, 0]), "v_torso": np.asarray(fr.v_torso[:, 0], float),
            "heel_force": np.asarray(fr.heel_force[:, 0], float), "toe_force": np.asarray(fr.toe_force[:, 0], float),
            "qpos": np.asarray(fr.qpos[:, 0], float)}


def run_check(cfg, duration: float, stage=None, progress=None) -> dict:
    """Both rollouts of walker 0 of ``cfg`` (seed ``cfg.scenario.seed``) and their comparison.

    Returns ``{"report": compare(...), "mjx": frames, "c": frames, "wall": {...}}``.
    """
    import contextlib

    import jax

    from mjx_walk import engine as engine_mod

    st = stage or (lambda _label: contextlib.nullcontext())
    with st("building the model"):
        eng = engine_mod.Engine(cfg)
        params = eng.batch_params(cfg, 1)
    t0 = time.perf_counter()
    res = eng.run(params, duration, record=1, record_hz=1.0 / eng.ctrl_dt, stage=stage)
    wall_mjx = time.perf_counter() - t0
    fa = mjx_frames(res, eng)
    one = lambda tree: jax.tree.map(lambda x: x[0], tree)
    ref = CReference(eng)
    ws0 = one(eng.init(params))
    p1 = one(params)
    with st("compiling the controller for one walker (the MuJoCo C side)"):
        dx, src, rows, leg = ref.to_mjx(_initial_mjdata(eng, ws0))
        jax.block_until_ready(ref._control(p1, ws0.ctrl, dx, np.int32(0), True, src, rows, leg))
    t0 = time.perf_counter()
    fb = ref.run(p1, ws0, duration, progress=progress)
    wall_c = time.perf_counter() - t0
    rep = compare(fa, fb)
    rep["wall_s"] = {"mjx": wall_mjx - res.compile_s, "mjx_compile": res.compile_s, "c": wall_c}
    rep["mjx_row"] = res.rows[0]
    return {"report": rep, "mjx": fa, "c": fb, "engine": eng}


def _initial_mjdata(eng, ws0):
    import mujoco

    d = mujoco.MjData(eng.mj_model)
    d.qpos[:] = np.asarray(ws0.data.qpos, float)
    d.qvel[:] = np.asarray(ws0.data.qvel, float)
    mujoco.mj_forward(eng.mj_model, d)
    return d
