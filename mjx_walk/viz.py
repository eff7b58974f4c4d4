"""Rerun logging of recorded walker trajectories and a default blueprint (the MuJoCo PNG strip
of frames is :mod:`mjx_walk.render`).

Entity layout of one recording (``<id>`` is the walker's number: its index in a config run, its
``walker`` column in a sweep)::

    /                                   ViewCoordinates (right-handed, Z up), static
    /floor                              flat box under all walkers, static
    /floor/grid                         0.5 m line grid, static
    /walkers/<id>                       Transform3D: lateral offset of this walker, static
    /walkers/<id>/info                  TextDocument: walker's config values and metrics, static
    /walkers/<id>/bodies/<body>         Transform3D: body pose (world, per frame, <= 60 Hz)
    /walkers/<id>/bodies/<body>/<geom>  Boxes3D / Capsules3D / Ellipsoids3D / Cylinders3D, static
    /walkers/<id>/forces/grf            Arrows3D: each loaded foot's ground reaction at its COP
    /walkers/<id>/forces/cop            Points3D: COP of each loaded foot
    /walkers/<id>/forces/push_cmd       Arrows3D: commanded push f_des * push_dir at the trailing COP (DSP)
    /walkers/<id>/forces/push_dir       Arrows3D: desired push direction P->O (unit, 0.3 m), DSP
    /walkers/<id>/series/...            Scalars (see ``SERIES``)

Timelines: ``sim_time`` (duration, s) and ``step`` (the controller's step index i).

Rerun is imported inside functions only.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from mjx_walk.control.state import DSP

FORCE_SCALE = 1.0 / 500.0  # arrow length per newton (1 m per 500 N)
PUSH_DIR_LENGTH = 0.3  # length of the desired-direction arrow, m
LOADED_N = 1.0  # a foot with less normal force than this draws no GRF arrow, N
MAX_POSE_HZ = 60.0

# Scalar series under walkers/<id>/series/: name -> (what, unit). "per step" series have one row
# per touchdown (first recorded frame of step i) on both timelines; the rest one row per frame.
SERIES = {
    "speed/target": ("target speed v_d(t)", "m/s"),
    "speed/actual": ("torso mass-centre forward speed", "m/s"),
    "speed/step_avg": ("per-step average speed v_a(i) (per step)", "m/s"),
    "speed/step_target": ("mean target speed over step i (per step, from recorded frames)", "m/s"),
    "step_length": ("step length (per step)", "m"),
    "f_step": ("desired push force f(i) (per step)", "N"),
    "push/commanded": ("commanded push magnitude f_des (0 when not pushing)", "N"),
    "push/actual": ("trailing-foot GRF magnitude while pushing", "N"),
    "push/actual_forward": ("trailing-foot GRF, forward (Y) component, while pushing", "N"),
    "push/actual_vertical": ("trailing-foot GRF, vertical (Z) component, while pushing", "N"),
    "push/dir_err_deg": ("angle between actual GRF and P->O while pushing", "deg"),
    "tar_deg": ("TAR over the leading heel", "deg"),
    "phase": ("phase: 0 ssp_heel, 1 ssp_toe, 2 lip, 3 dsp", ""),
    "stance": ("stance / leading leg: 0 left, 1 right", ""),
    "torso_err_deg": ("torso orientation error", "deg"),
    "pelvis_err_deg": ("pelvis orientation error", "deg"),
    "f_lead": ("leading-foot normal force", "N"),
    "swing_s": ("swing phase s", ""),
    "torso_height": ("torso mass-centre height", "m"),
    "torque": ("joint torques (21, actuator order)", "N m"),
}

_COLORS = {
    "speed/target": (40, 40, 40), "speed/actual": (31, 119, 180), "speed/step_avg": (255, 127, 14),
    "speed/step_target": (120, 120, 120), "step_length": (44, 160, 44), "f_step": (214, 39, 40),
    "push/commanded": (214, 39, 40), "push/actual": (31, 119, 180),
    "push/actual_forward": (148, 103, 189), "push/actual_vertical": (140, 86, 75),
    "push/dir_err_deg": (227, 119, 194), "tar_deg": (23, 190, 207), "phase": (127, 127, 127),
    "stance": (188, 189, 34), "torso_err_deg": (31, 119, 180), "pelvis_err_deg": (255, 127, 14),
    "f_lead": (44, 160, 44), "swing_s": (148, 103, 189), "torso_height": (140, 86, 75),
}
_STEPWISE = {"speed/step_avg", "speed/step_target", "step_length", "f_step", "phase", "stance"}


# --------------------------------------------------------------------------- array helpers

def _tree_map(fn: Callable[[Any], Any], tree):
    """Map ``fn`` over the array leaves of a (nested) dataclass such as ``engine.Frame``."""
    if dataclasses.is_dataclass(tree) and not isinstance(tree, type):
        return dataclasses.replace(tree, **{f.name: _tree_map(fn, getattr(tree, f.name))
                                            for f in dataclasses.fields(tree)})
    return fn(tree)


def walker_frames(frames, r: int = 0):
    """One walker's frames (leaves ``(n_frames, ...)``) from a run's ``(n_frames, R, ...)`` frames."""
    return _tree_map(lambda x: np.asarray(x)[:, r], frames)


def wxyz_to_xyzw(q):
    """MuJoCo quaternions (w, x, y, z) -> Rerun's (x, y, z, w), along the last axis."""
    q = np.asarray(q)
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def _quat_rotate(q_wxyz, v):
    w, x, y, z = q_wxyz
    u = np.array([x, y, z])
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def time_ns(t) -> np.ndarray:
    """Simulated times (s, float32 from the engine) -> integer nanoseconds, rounded to 1 us."""
    return np.round(np.asarray(t, np.float64) * 1e6).astype(np.int64) * 1000


def pose_stride(t, max_hz: float = MAX_POSE_HZ) -> int:
    """Frame stride that keeps logged poses at or below ``max_hz``."""
    t = np.asarray(t, np.float64)
    if t.size < 2:
        return 1
    dt = float(np.median(np.diff(t)))
    if dt <= 0:
        return 1
    return max(1, math.ceil((1.0 / dt) / max_hz - 1e-6))


def _names(m, obj, n) -> list[str]:
    import mujoco

    out = []
    for i in range(n):
        name = mujoco.mj_id2name(m, obj, i)
        out.append(name if name else f"{obj.name.split('_')[-1].lower()}{i}")
    return out


def body_names(mj_model) -> list[str]:
    """Body names (``world`` first), unnamed bodies as ``body<i>``."""
    import mujoco

    return _names(mj_model, mujoco.mjtObj.mjOBJ_BODY, mj_model.nbody)


def geom_primitives(mj_model) -> list[dict]:
    """Every geom as a Rerun-ready primitive description (body-local frame, numpy only).

    Each dict: ``name``, ``body`` (id), ``kind`` ('box' | 'capsule' | 'sphere' | 'ellipsoid' |
    'cylinder' | 'plane'), ``rgba`` (0-255 uint8) and kind-specific fields: ``center``,
    ``quat_xyzw``, ``half_sizes`` (box, ellipsoid), ``radius`` and ``length`` (capsule, cylinder;
    a capsule's ``base`` is the centre of its bottom cap), ``size`` (plane). Geoms of other types
    (mesh, hfield, sdf) are left out.
    """
    import mujoco

    G = mujoco.mjtGeom
    names = _names(mj_model, mujoco.mjtObj.mjOBJ_GEOM, mj_model.ngeom)
    out = []
    for g in range(mj_model.ngeom):
        gtype = int(mj_model.geom_type[g])
        size = np.asarray(mj_model.geom_size[g], float)
        pos = np.asarray(mj_model.geom_pos[g], float)
        quat = np.asarray(mj_model.geom_quat[g], float)
        rgba = np.asarray(mj_model.geom_rgba[g], float)
        mat = int(mj_model.geom_matid[g])
        if mat >= 0:
            rgba = np.asarray(mj_model.mat_rgba[mat], float)
        d = dict(name=names[g], body=int(mj_model.geom_bodyid[g]), center=pos,
                 quat_xyzw=wxyz_to_xyzw(quat), rgba=np.clip(np.round(rgba * 255), 0, 255).astype(np.uint8))
        if gtype == G.mjGEOM_BOX:
            d.update(kind="box", half_sizes=size.copy())
        elif gtype == G.mjGEOM_CAPSULE:
            d.update(kind="capsule", radius=size[0], length=2 * size[1],
                     base=pos + _quat_rotate(quat, np.array([0.0, 0.0, -size[1]])))
        elif gtype == G.mjGEOM_SPHERE:
            d.update(kind="sphere", half_sizes=np.full(3, size[0]))
        elif gtype == G.mjGEOM_ELLIPSOID:
            d.update(kind="ellipsoid", half_sizes=size.copy())
        elif gtype == G.mjGEOM_CYLINDER:
            d.update(kind="cylinder", radius=size[0], length=2 * size[1])
        elif gtype == G.mjGEOM_PLANE:
            d.update(kind="plane", size=size.copy())
        else:
            continue
        out.append(d)
    return out


# --------------------------------------------------------------------------- rerun logging

def walker_path(walker_id) -> str:
    """Entity path of one walker."""
    return f"walkers/{walker_id}"


def new_recording(application_id: str = "mjx_walk", recording_id: str | None = None):
    """A fresh ``rerun.RecordingStream`` (no sink yet; call ``.save`` / ``.connect_grpc`` / ...)."""
    import rerun as rr

    return rr.RecordingStream(application_id, recording_id=recording_id)


def _log_primitive(rec, path: str, p: dict) -> None:
    import rerun as rr

    color = [p["rgba"]]
    solid = "solid"
    if p["kind"] == "box":
        rec.log(path, rr.Boxes3D(half_sizes=[p["half_sizes"]], centers=[p["center"]],
                                 quaternions=[p["quat_xyzw"]], colors=color, fill_mode=solid),
                static=True)
    elif p["kind"] == "capsule":
        rec.log(path, rr.Capsules3D(lengths=[p["length"]], radii=[p["radius"]],
                                    translations=[p["base"]], quaternions=[p["quat_xyzw"]],
                                    colors=color, fill_mode=solid), static=True)
    elif p["kind"] in ("sphere", "ellipsoid"):
        rec.log(path, rr.Ellipsoids3D(half_sizes=[p["half_sizes"]], centers=[p["center"]],
                                      quaternions=[p["quat_xyzw"]], colors=color, fill_mode=solid),
                static=True)
    elif p["kind"] == "cylinder":
        rec.log(path, rr.Cylinders3D(lengths=[p["length"]], radii=[p["radius"]],
                                     centers=[p["center"]], quaternions=[p["quat_xyzw"]],
                                     colors=color, fill_mode=solid), static=True)


def log_scene(rec, xy_min, xy_max, grid: float = 0.5) -> None:
    """World axes convention and the floor (flat box + line grid) covering ``xy_min..xy_max``."""
    import rerun as rr

    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    lo = np.floor(np.asarray(xy_min, float) / grid) * grid
    hi = np.ceil(np.asarray(xy_max, float) / grid) * grid
    centre = (lo + hi) / 2
    half = (hi - lo) / 2
    rec.log("floor", rr.Boxes3D(half_sizes=[[half[0], half[1], 0.002]],
                                centers=[[centre[0], centre[1], -0.002]],
                                colors=[[90, 100, 110, 255]], fill_mode="solid"), static=True)
    strips = [[[x, lo[1], 0.001], [x, hi[1], 0.001]] for x in np.arange(lo[0], hi[0] + 1e-9, grid)]
    strips += [[[lo[0], y, 0.001], [hi[0], y, 0.001]] for y in np.arange(lo[1], hi[1] + 1e-9, grid)]
    rec.log("floor/grid", rr.LineStrips3D(strips, radii=0.002, colors=[[160, 170, 180, 255]]),
            static=True)


def log_robot(rec, mj_model, root: str) -> list[str]:
    """The robot's geoms as static primitives under ``root/bodies/<body>/<geom>``; returns body paths.

    The world body (id 0), planes (the floor is logged once by :func:`log_scene`) and fully
    transparent geoms (rgba alpha 0: hidden, as MuJoCo's renderer hides them) are left out.
    """
    names = body_names(mj_model)
    for p in geom_primitives(mj_model):
        if p["body"] == 0 or p["kind"] == "plane" or p["rgba"][3] == 0:
            continue
        _log_primitive(rec, f"{root}/bodies/{names[p['body']]}/{p['name']}", p)
    return [f"{root}/bodies/{n}" for n in names[1:]]


def _indexes(t, step):
    import rerun as rr

    return [rr.TimeColumn("sim_time", duration=time_ns(t).astype("timedelta64[ns]")),
            rr.TimeColumn("step", sequence=np.asarray(step, np.int64))]


def _send_scalars(rec, path, t, step, values) -> None:
    import rerun as rr

    values = np.asarray(values, np.float64)
    if values.shape[0] == 0:
        return
    if values.ndim == 1:
        cols = rr.Scalars.columns(scalars=values)
    else:
        cols = rr.Scalars.columns(scalars=values.reshape(-1)).partition([values.shape[1]] * values.shape[0])
    rec.send_columns(path, indexes=_indexes(t, step), columns=cols)


def _send_arrows(rec, path, t, step, origins: list, vectors: list) -> None:
    import rerun as rr

    lengths = [len(o) for o in origins]
    o = np.concatenate([np.reshape(x, (-1, 3)) for x in origins]) if origins else np.zeros((0, 3))
    v = np.concatenate([np.reshape(x, (-1, 3)) for x in vectors]) if vectors else np.zeros((0, 3))
    cols = rr.Arrows3D.columns(origins=o, vectors=v).partition(lengths)
    rec.send_columns(path, indexes=_indexes(t, step), columns=cols)


def _send_points(rec, path, t, step, points: list) -> None:
    import rerun as rr

    lengths = [len(p) for p in points]
    pts = np.concatenate([np.reshape(x, (-1, 3)) for x in points]) if points else np.zeros((0, 3))
    rec.send_columns(path, indexes=_indexes(t, step),
                     columns=rr.Points3D.columns(positions=pts).partition(lengths))


def series_values(fr) -> tuple[dict, dict]:
    """The scalar series of one walker's frames: (per-frame dict, per-step dict of ``(frame
    indices, values)``); the Fig. 7 ones from :func:`mjx_walk.fig7.signals`."""
    from mjx_walk import fig7

    s = fig7.signals(fr, walker=None)
    o = fr.out
    grf_trail = s.trailing_grf
    per_frame = {
        "speed/target": s.v_target, "speed/actual": s.v_torso,
        "push/commanded": s.f_des, "push/actual": s.f_push,
        "push/actual_forward": np.where(s.pushing, grf_trail[:, 1], 0.0),
        "push/actual_vertical": np.where(s.pushing, grf_trail[:, 2], 0.0),
        "push/dir_err_deg": s.dir_err_deg, "tar_deg": np.degrees(o.tar),
        "phase": s.phase, "stance": s.stance,
        "torso_err_deg": np.degrees(o.torso_err), "pelvis_err_deg": np.degrees(o.pelvis_err),
        "f_lead": o.f_lead, "swing_s": o.swing_s, "torso_height": np.asarray(fr.torso_com)[:, 2],
        "torque": o.ctrl,
    }
    per_frame = {k: np.asarray(v, np.float64) for k, v in per_frame.items()}
    later = s.touchdowns  # touchdowns seen in the recording (step >= 1 values are meaningful)
    per_step = {
        "f_step": (s.starts, s.f_step[s.starts]),
        "step_length": (later, s.step_length[later]),
        "speed/step_avg": (later, s.v_step[later]),
        "speed/step_target": (later, s.step_target()),
    }
    return per_frame, per_step


def log_walker(rec, mj_model, fr, walker_id, offset=(0.0, 0.0, 0.0), *,
               info: str | None = None, joint_names: Sequence[str] | None = None,
               max_hz: float = MAX_POSE_HZ, force_scale: float = FORCE_SCALE) -> dict:
    """Log one walker's frames (leaves ``(n_frames, ...)``) under ``walkers/<walker_id>``.

    Returns ``{"root", "bodies", "pose_frames", "frames"}`` (paths and row counts).
    """
    import rerun as rr

    root = walker_path(walker_id)
    label = f"w{walker_id}"
    rec.log(root, rr.Transform3D(translation=list(map(float, offset))), static=True)
    if info:
        rec.log(f"{root}/info", rr.TextDocument(info, media_type="text/markdown"), static=True)
    body_paths = log_robot(rec, mj_model, root)

    t = np.asarray(fr.t, np.float64)
    step = np.asarray(fr.step, np.int64)
    n = t.shape[0]
    # --- 3D: poses and forces, decimated to <= max_hz.
    k = np.arange(0, n, pose_stride(t, max_hz))
    tk, sk = t[k], step[k]
    xpos = np.asarray(fr.xpos, np.float64)[k]
    xquat = wxyz_to_xyzw(np.asarray(fr.xquat, np.float64)[k])
    for b, path in enumerate(body_paths, start=1):
        rec.send_columns(path, indexes=_indexes(tk, sk),
                         columns=rr.Transform3D.columns(translation=xpos[:, b], quaternion=xquat[:, b]))

    ff = np.asarray(fr.foot_force, np.float64)[k]
    cop = np.asarray(fr.cop, np.float64)[k]
    loaded = ff[:, :, 2] > LOADED_N
    _send_arrows(rec, f"{root}/forces/grf", tk, sk, [cop[i][loaded[i]] for i in range(len(k))],
                 [ff[i][loaded[i]] * force_scale for i in range(len(k))])
    _send_points(rec, f"{root}/forces/cop", tk, sk, [cop[i][loaded[i]] for i in range(len(k))])
    phase = np.asarray(fr.phase)[k]
    stance = np.asarray(fr.stance)[k]
    f_des = np.asarray(fr.out.f_des, np.float64)[k]
    pdir = np.asarray(fr.out.push_dir, np.float64)[k]
    in_dsp = phase == DSP
    trail_cop = cop[np.arange(len(k)), 1 - stance]
    pushing = in_dsp & (f_des > 0)
    _send_arrows(rec, f"{root}/forces/push_cmd", tk, sk,
                 [trail_cop[i:i + 1] if pushing[i] else np.zeros((0, 3)) for i in range(len(k))],
                 [(pdir[i] * f_des[i] * force_scale)[None] if pushing[i] else np.zeros((0, 3))
                  for i in range(len(k))])
    _send_arrows(rec, f"{root}/forces/push_dir", tk, sk,
                 [trail_cop[i:i + 1] if in_dsp[i] else np.zeros((0, 3)) for i in range(len(k))],
                 [(pdir[i] * PUSH_DIR_LENGTH)[None] if in_dsp[i] else np.zeros((0, 3))
                  for i in range(len(k))])
    rec.log(f"{root}/forces/grf", rr.Arrows3D.from_fields(colors=[[40, 200, 80, 255]], radii=0.008),
            static=True)
    rec.log(f"{root}/forces/cop", rr.Points3D.from_fields(colors=[[250, 220, 40, 255]], radii=0.012),
            static=True)
    rec.log(f"{root}/forces/push_cmd", rr.Arrows3D.from_fields(colors=[[230, 40, 40, 255]], radii=0.012),
            static=True)
    rec.log(f"{root}/forces/push_dir", rr.Arrows3D.from_fields(colors=[[250, 150, 30, 255]], radii=0.004),
            static=True)

    # --- Scalar series (every recorded frame; per-step ones at each step's first frame).
    per_frame, per_step = series_values(fr)
    for name, v in per_frame.items():
        path = f"{root}/series/{name}"
        _send_scalars(rec, path, t, step, v)
        if name == "torque":
            jn = list(joint_names) if joint_names is not None else [f"u{i}" for i in range(v.shape[1])]
            rec.log(path, rr.SeriesLines(names=[f"{label} {j}" for j in jn]), static=True)
        else:
            rec.log(path, _series_style(name, label), static=True)
    for name, (idx, v) in per_step.items():
        path = f"{root}/series/{name}"
        _send_scalars(rec, path, t[idx], step[idx], v)
        rec.log(path, _series_style(name, label), static=True)
    return {"root": root, "bodies": body_paths, "pose_frames": len(k), "frames": n}


def _series_style(name: str, label: str):
    import rerun as rr

    return rr.SeriesLines(names=f"{label} {name}", colors=[_COLORS.get(name, (100, 100, 100))],
                          widths=2.0 if name.startswith("speed/step") else 1.5,
                          interpolation_mode="StepAfter" if name in _STEPWISE else "Linear")


def _fmt_info(d: dict) -> str:
    lines = []
    for k, v in d.items():
        if isinstance(v, float):
            v = f"{v:.4g}"
        lines.append(f"| {k} | {v} |")
    return "| key | value |\n|---|---|\n" + "\n".join(lines)


# --------------------------------------------------------------------------- blueprint

FIG7_PANELS = (
    ("(a) speed: target / actual / per-step", ("speed/target", "speed/actual", "speed/step_avg",
                                                  "speed/step_target")),
    ("(b) step length", ("step_length",)),
    ("(c) desired push force f(i)", ("f_step",)),
    ("(d) actual push force (trailing-foot GRF)", ("push/actual_forward", "push/actual_vertical")),
    ("(e) push magnitude in DSP: commanded / actual", ("push/commanded", "push/actual")),
    ("(f) push direction error", ("push/dir_err_deg",)),
)
CONTROLLER_PANELS = (
    ("phase and stance", ("phase", "stance")),
    ("TAR", ("tar_deg",)),
    ("torso / pelvis orientation error", ("torso_err_deg", "pelvis_err_deg")),
    ("leading-foot force", ("f_lead",)),
    ("swing phase / torso height", ("swing_s", "torso_height")),
    ("joint torques", ("torque",)),
)


def _series_view(title, names, walker_ids):
    import rerun.blueprint as rrb

    contents = [f"+ /{walker_path(w)}/series/{n}" for w in walker_ids for n in names]
    return rrb.TimeSeriesView(origin="/walkers", contents=contents, name=title)


def default_blueprint(walker_ids: Iterable, spacing: float = 1.0):
    """The 3D view beside the six panels of the paper's Fig. 7 (plus a controller tab)."""
    import rerun.blueprint as rrb

    ids = list(walker_ids)
    spatial = ["+ /floor/**"]
    for w in ids:
        spatial += [f"+ /{walker_path(w)}/bodies/**", f"+ /{walker_path(w)}/forces/**"]
    # Side view from the robots' right (+X), like MuJoCo's "side" camera, following the first
    # walker's pelvis (eye and target are relative to the tracked entity).
    mid = (len(ids) - 1) * spacing / 2
    eye = rrb.EyeControls3D(position=(mid + 3.0 + 0.6 * len(ids) * spacing, 0.0, 0.9),
                            look_target=(mid, 0.0, 0.8), eye_up=(0.0, 0.0, 1.0),
                            tracking_entity=f"/{walker_path(ids[0])}/bodies/pelvis" if ids else None)
    view3d = rrb.Spatial3DView(origin="/", contents=spatial, name="3D", eye_controls=eye)
    fig7 = rrb.Grid(*[_series_view(title, names, ids) for title, names in FIG7_PANELS],
                    grid_columns=2, name="Fig. 7")
    ctrl = rrb.Grid(*[_series_view(title, names, ids) for title, names in CONTROLLER_PANELS],
                    grid_columns=2, name="controller")
    return rrb.Blueprint(
        rrb.Horizontal(view3d, rrb.Tabs(fig7, ctrl), column_shares=[2, 3]),
        rrb.TimePanel(timeline="sim_time"),
        rrb.SelectionPanel(state="collapsed"),
        collapse_panels=False,
    )


# --------------------------------------------------------------------------- whole runs

def scene_extent(walkers: Sequence[tuple[Any, Any]], spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """(xy_min, xy_max) of the floor under all walkers (their frames, with lateral offsets)."""
    lo = np.array([np.inf, np.inf])
    hi = -lo
    for i, (_, fr) in enumerate(walkers):
        xy = np.asarray(fr.xpos, np.float64)[..., :2].reshape(-1, 2) + [i * spacing, 0.0]
        xy = xy[np.all(np.isfinite(xy), axis=1)]
        if len(xy):
            lo = np.minimum(lo, xy.min(0))
            hi = np.maximum(hi, xy.max(0))
    if not np.all(np.isfinite(lo)):
        lo, hi = np.zeros(2), np.zeros(2)
    return lo - 1.0, hi + 1.0


def log_run(rec, mj_model, walkers: Sequence[tuple[Any, Any]], *, spacing: float = 1.0,
            infos: dict | None = None, joint_names: Sequence[str] | None = None,
            max_hz: float = MAX_POSE_HZ) -> list[dict]:
    """Log several walkers side by side: ``walkers`` is ``[(walker_id, frames_of_one_walker), ...]``.

    Walker ``k`` in the list is offset by ``k * spacing`` metres along world X (lateral).
    ``mj_model`` may be one model or a list (one per walker). Returns :func:`log_walker`'s dicts.
    """
    lo, hi = scene_extent(walkers, spacing)
    log_scene(rec, lo, hi)
    out = []
    for i, (wid, fr) in enumerate(walkers):
        m = mj_model[i] if isinstance(mj_model, (list, tuple)) else mj_model
        info = None
        if infos and wid in infos:
            info = _fmt_info(infos[wid]) if isinstance(infos[wid], dict) else str(infos[wid])
        out.append(log_walker(rec, m, fr, wid, (i * spacing, 0.0, 0.0), info=info,
                              joint_names=joint_names, max_hz=max_hz))
    return out


def save_rrd(path: str, mj_model, walkers, **kw) -> list[dict]:
    """Log ``walkers`` (see :func:`log_run`) with the default blueprint into an .rrd file."""
    rec = new_recording()
    rec.save(path, default_blueprint=default_blueprint([w for w, _ in walkers],
                                                       kw.get("spacing", 1.0)))
    out = log_run(rec, mj_model, walkers, **kw)
    rec.flush()
    rec.disconnect()
    return out
