"""Rerun logging (mjx_walk.viz) and ``mjx-walk view`` (mjx_walk.view_cli), CPU-sized.

One walker, 1 s simulated: the .rrd is read back with Rerun's own reader
(``rerun.chunk.RrdReader(path).store()``) and checked against the engine's trajectory.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from mjx_walk import fig7

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PAPER = os.path.join(ROOT, "configs", "paper.toml")
DUR = 1.0  # keep in step with the sweep fixture below (same batch shape -> one compile)


# --------------------------------------------------------------------------- helpers

def _read(path):
    """{entity_path: {"static": {col: value}, "rows": {col: [values in sim_time order]}}}."""
    from rerun.chunk import RrdReader

    out: dict = {}
    for chunk in RrdReader(str(path)).store().stream().to_chunks():
        ent = out.setdefault(chunk.entity_path, {"static": {}, "rows": {}})
        d = chunk.to_record_batch().to_pydict()
        d.pop("rerun.controls.RowId", None)
        if chunk.is_static:
            ent["static"].update({k: v[0] for k, v in d.items()})
        else:
            for k, v in d.items():
                ent["rows"].setdefault(k, []).extend(v)
    for ent in out.values():
        rows = ent["rows"]
        if "sim_time" in rows:
            order = np.argsort([t.total_seconds() for t in rows["sim_time"]], kind="stable")
            ent["rows"] = {k: [v[i] for i in order] for k, v in rows.items()}
    return out


def _seconds(col):
    return np.array([t.total_seconds() for t in col])


def _vals(col):
    """Per-row component lists -> array (rows, instances, ...)."""
    return np.array(col, dtype=np.float64)


# --------------------------------------------------------------------------- fixtures

@pytest.fixture(scope="module")
def run():
    from mjx_walk import config, engine

    engine.enable_compilation_cache()
    cfg = config.load(PAPER, [f"scenario.duration={DUR}", "scenario.walkers=1"])
    eng = engine.Engine(cfg)
    res = eng.run(eng.batch_params(cfg, 1), DUR, record=1, record_hz=60)
    return cfg, eng, res


@pytest.fixture(scope="module")
def rrd(run, tmp_path_factory):
    from mjx_walk import robot, viz

    _, eng, res = run
    path = tmp_path_factory.mktemp("viz") / "walk.rrd"
    fr = viz.walker_frames(res.frames, 0)
    viz.save_rrd(str(path), eng.mj_model, [(0, fr)], joint_names=robot.joint_names(),
                 infos={0: {"seed": 0}})
    return path, fr, _read(path)


# --------------------------------------------------------------------------- pure helpers

def test_quaternion_and_stride_helpers():
    from mjx_walk import viz

    q = np.array([[1.0, 0.0, 0.0, 0.0], [0.5, 0.1, 0.2, 0.3]])
    np.testing.assert_array_equal(viz.wxyz_to_xyzw(q), [[0, 0, 0, 1], [0.1, 0.2, 0.3, 0.5]])
    assert viz.pose_stride(np.arange(100) * 0.001) == 17  # 1 kHz -> <= 60 Hz
    assert viz.pose_stride(np.arange(100) * 0.017) == 1
    np.testing.assert_array_equal(fig7.step_starts([0, 0, 1, 1, 1, 2]), [0, 2, 5])


def test_geom_primitives_match_mujoco():
    """Boxes/spheres centred and capsules placed where MuJoCo puts the geoms (standing pose)."""
    import mujoco

    from mjx_walk import robot, viz

    m = robot.build_model()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    prims = viz.geom_primitives(m)
    assert {p["kind"] for p in prims} == {"plane", "box", "capsule", "sphere"}
    assert len(prims) == m.ngeom
    for g, p in enumerate(prims):
        R = d.xmat[p["body"]].reshape(3, 3)
        centre = d.xpos[p["body"]] + R @ p["center"]
        np.testing.assert_allclose(centre, d.geom_xpos[g], atol=1e-9)
        if p["kind"] == "capsule":
            axis = d.geom_xmat[g].reshape(3, 3)[:, 2]
            base = d.xpos[p["body"]] + R @ p["base"]
            np.testing.assert_allclose(base, d.geom_xpos[g] - axis * m.geom_size[g][1], atol=1e-9)
            np.testing.assert_allclose(p["length"], 2 * m.geom_size[g][1])


def test_rerun_not_imported_by_engine_or_cli():
    code = ("import sys, mjx_walk.engine, mjx_walk.viz, mjx_walk.view_cli\n"
            "from mjx_walk import cli\ncli.build_parser()\n"
            "assert 'rerun' not in sys.modules, 'rerun imported'\n")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


# --------------------------------------------------------------------------- the .rrd

def test_entity_paths(rrd, run):
    from rerun.chunk import RrdReader

    from mjx_walk import viz

    path, _, data = rrd
    store = RrdReader(str(path)).store()
    summary = store.summary()
    schema = store.schema()
    assert {c.name for c in schema.index_columns()} == {"sim_time", "step"}
    ents = set(schema.entity_paths())
    m = run[1].mj_model
    names = viz.body_names(m)
    for b in names[1:]:
        assert f"/walkers/0/bodies/{b}" in ents
        assert schema.column_for(f"/walkers/0/bodies/{b}", "Transform3D:translation") is not None
    hidden = 0
    for p in viz.geom_primitives(m):
        if p["body"]:
            logged = f"/walkers/0/bodies/{names[p['body']]}/{p['name']}" in ents
            assert logged == (p["rgba"][3] > 0), p["name"]  # transparent geoms are not drawn
            hidden += p["rgba"][3] == 0
    # with self-collision the feet are drawn as what collides (the mass boxes are hidden)
    assert hidden == 2 and "/walkers/0/bodies/left_foot/left_foot_col" in ents
    assert "/walkers/0/bodies/torso/head" in ents and "/floor" in ents
    lines = summary.splitlines()
    assert any(ln.startswith("/walkers/0/bodies/pelvis/pelvis ") and "static=True" in ln
               and "Boxes3D:half_sizes" in ln for ln in lines)
    assert any(ln.startswith("/walkers/0/bodies/pelvis ") and "static=False" in ln
               and "Transform3D:translation" in ln for ln in lines)
    for f in ("grf", "cop", "push_cmd", "push_dir"):
        assert f"/walkers/0/forces/{f}" in ents
    for s in viz.SERIES:
        assert f"/walkers/0/series/{s}" in ents, s
    # Static geometry really is static; the capsule data came through.
    cap = data["/walkers/0/bodies/left_thigh/left_thigh"]["static"]
    assert cap["Capsules3D:radii"] == [pytest.approx(0.04)]
    assert len(RrdReader(str(path)).blueprints()) == 1


def test_frame_count_and_times(rrd):
    _, fr, data = rrd
    n = fr.t.shape[0]
    assert n == int(DUR * 1000) // 17  # 60 Hz capture of 1 kHz control ticks
    pel = data["/walkers/0/bodies/pelvis"]["rows"]
    assert len(pel["sim_time"]) == n
    np.testing.assert_allclose(_seconds(pel["sim_time"]), fr.t, atol=1e-6)
    np.testing.assert_array_equal(pel["step"], fr.step)
    assert np.all(np.diff(_seconds(pel["sim_time"])) >= 1 / 60 - 1e-9)  # <= 60 Hz


def test_body_poses_equal_trajectory(rrd, run):
    from mjx_walk import viz

    _, fr, data = rrd
    names = viz.body_names(run[1].mj_model)
    for b in (1, names.index("right_foot"), names.index("torso")):
        rows = data[f"/walkers/0/bodies/{names[b]}"]["rows"]
        tr = _vals(rows["Transform3D:translation"])[:, 0]
        q = _vals(rows["Transform3D:quaternion"])[:, 0]
        for k in (0, len(tr) // 2, len(tr) - 1):
            np.testing.assert_allclose(tr[k], fr.xpos[k, b], rtol=0, atol=1e-6)
            np.testing.assert_allclose(q[k], np.r_[fr.xquat[k, b, 1:], fr.xquat[k, b, 0]], atol=1e-6)
    # The walker's root carries the lateral offset (0 for the first walker).
    assert data["/walkers/0"]["static"]["Transform3D:translation"] == [[0.0, 0.0, 0.0]]


def test_series_equal_trajectory(rrd):
    _, fr, data = rrd

    def series(name):
        rows = data[f"/walkers/0/series/{name}"]["rows"]
        return _seconds(rows["sim_time"]), _vals(rows["Scalars:scalars"])

    t, v = series("speed/actual")
    np.testing.assert_allclose(t, fr.t, atol=1e-6)
    np.testing.assert_allclose(v[:, 0], fr.v_torso, atol=1e-6)
    _, v = series("speed/target")
    np.testing.assert_allclose(v[:, 0], fr.v_target, atol=1e-6)
    _, v = series("push/commanded")
    np.testing.assert_allclose(v[:, 0], fr.out.f_des, atol=1e-3)
    _, v = series("push/dir_err_deg")
    np.testing.assert_allclose(v[:, 0], np.degrees(fr.out.push_dir_err), atol=1e-4)
    _, v = series("torque")
    assert v.shape == (fr.t.shape[0], 21)
    np.testing.assert_allclose(v, fr.out.ctrl, atol=1e-4)
    # Per-step series: one row per step index seen, at that step's first frame.
    starts = fig7.step_starts(fr.step)
    rows = data["/walkers/0/series/f_step"]["rows"]
    np.testing.assert_array_equal(rows["step"], fr.step[starts])
    np.testing.assert_allclose(_vals(rows["Scalars:scalars"])[:, 0], fr.f_step[starts], atol=1e-3)
    if len(starts) > 1:
        rows = data["/walkers/0/series/speed/step_avg"]["rows"]
        np.testing.assert_allclose(_vals(rows["Scalars:scalars"])[:, 0], fr.v_step[starts[1:]], atol=1e-6)
    names = data["/walkers/0/series/torque"]["static"]["SeriesLines:names"]
    assert names[0] == "w0 waist_yaw" and len(names) == 21


def test_forces_logged_at_cop(rrd):
    from mjx_walk import viz

    _, fr, data = rrd
    grf = data["/walkers/0/forces/grf"]["rows"]
    k = int(np.argmax(fr.foot_force[:, :, 2].sum(1)))  # a loaded frame
    loaded = fr.foot_force[k, :, 2] > viz.LOADED_N
    np.testing.assert_allclose(np.array(grf["Arrows3D:origins"][k]), fr.cop[k][loaded], atol=1e-6)
    np.testing.assert_allclose(np.array(grf["Arrows3D:vectors"][k]),
                               fr.foot_force[k][loaded] * viz.FORCE_SCALE, atol=1e-5)
    push = data["/walkers/0/forces/push_cmd"]["rows"]
    pushing = (fr.phase == 3) & (fr.out.f_des > 0)
    assert [len(x or []) for x in push["Arrows3D:vectors"]] == [int(p) for p in pushing]


# --------------------------------------------------------------------------- view: sweeps



def _write_sweep(d, rows, base_cfg):
    import pyarrow as pa
    import pyarrow.parquet as pq

    from mjx_walk import configio

    # The layout mjx_walk.sweep writes: manifest keys "base_config", "axes", "duration_s" and
    # "chunks" (a count), rows under chunks/chunk-NNNNN.parquet.
    os.makedirs(d / "chunks", exist_ok=True)
    axes = [k for k in rows[0] if "." in k]
    with open(d / "manifest.json", "w") as f:
        json.dump({"format": "mjx_walk.sweep/1", "base_config": configio.to_dict(base_cfg),
                   "axes": axes, "duration_s": DUR, "chunks": 2, "walkers": len(rows)}, f)
    pq.write_table(pa.Table.from_pylist(rows[:2]), d / "chunks" / "chunk-00000.parquet")
    pq.write_table(pa.Table.from_pylist(rows[2:]), d / "chunks" / "chunk-00001.parquet")


def test_sweep_manifest_and_row_config(tmp_path, run, sweep_rows):
    from mjx_walk.sweep.select import row_config
    from mjx_walk.view_cli import ViewError, load_sweep

    with pytest.raises(ViewError, match="no manifest.json"):
        load_sweep(str(tmp_path))
    cfg = run[0]
    _write_sweep(tmp_path, sweep_rows, cfg)
    manifest, rows = load_sweep(str(tmp_path))
    assert [r["walker"] for r in rows] == [0, 1, 2, 3]
    c = row_config(manifest, rows[2], ["sim.planar=true"])
    assert c.controller.k1 == 30.0 and c.scenario.seed == 12 and c.sim.planar
    assert c.controller.k2 == cfg.controller.k2 and c.scenario.speed_profile == cfg.scenario.speed_profile


def test_view_names_and_skips_a_truncated_or_duplicate_chunk(tmp_path, run, sweep_rows, capsys):
    import shutil

    from mjx_walk.view_cli import load_sweep

    _write_sweep(tmp_path, sweep_rows, run[0])
    c = tmp_path / "chunks"
    shutil.copy(c / "chunk-00000.parquet", c / "copy.parquet")  # a stray duplicate
    (c / "chunk-00002.parquet").write_bytes((c / "chunk-00001.parquet").read_bytes()[:40])
    _, rows = load_sweep(str(tmp_path))
    assert [r["walker"] for r in rows] == [0, 1, 2, 3]  # each once, the finished rows all there
    err = capsys.readouterr().err
    assert f"skipped {c / 'chunk-00002.parquet'}: unreadable" in err
    assert f"skipped {c / 'copy.parquet'}: duplicate: walkers 0-1 (2) already read from chunk-00000.parquet" in err


def test_view_needs_a_sink_without_display(monkeypatch, capsys):
    from mjx_walk import cli

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert cli.main(["view", PAPER, "--duration", "1"]) == 2
    assert "--save" in capsys.readouterr().err


def test_view_sweep_walker_end_to_end(tmp_path, run, rrd, sweep_rows):
    """``mjx-walk view DIR --walker ID --save --png`` re-simulates that walker deterministically."""
    from mjx_walk import cli

    cfg = run[0]
    rows = sweep_rows
    rows[1].update({"seed": cfg.scenario.seed, "controller.k1": cfg.controller.k1})  # = the fixture
    _write_sweep(tmp_path, rows, cfg)
    out, png = tmp_path / "sweep.rrd", tmp_path / "strip.png"
    assert cli.main(["view", str(tmp_path), "--walker", "1", "--save", str(out), "--png", str(png),
                     "--png-every", "20"]) == 0
    data = _read(out)
    assert "/walkers/1/bodies/pelvis" in data and "/walkers/0" not in data
    _, fr, ref = rrd
    np.testing.assert_allclose(_vals(data["/walkers/1/bodies/pelvis"]["rows"]["Transform3D:translation"]),
                               _vals(ref["/walkers/0/bodies/pelvis"]["rows"]["Transform3D:translation"]),
                               atol=1e-5)
    assert "controller.k1" in str(data["/walkers/1/info"]["static"]["TextDocument:text"])
    assert png.stat().st_size > 1000
