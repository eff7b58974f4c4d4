"""Sweeps: spec expansion and refusals, rows = single-walker runs, one compilation with a padded
last chunk, atomic chunks that survive SIGKILL and resume."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.dataset as ds
import pyarrow.parquet as pq
import pytest

from mjx_walk import cli, config, sweep
from mjx_walk import engine as engine_mod
from mjx_walk.sweep import SpecError, parse_spec

engine_mod.enable_compilation_cache()

ROOT = Path(__file__).resolve().parents[1]
# Same robot/sim as the other test modules (built-in defaults) and 0.3 s: the persistent cache
# holds the (3 walkers, 0.3 s) rollout once for all of them.
TINY = '''
seed = 4
settings = { "scenario.duration" = 0.3, "scenario.init_noise" = 0.02, "scenario.start" = "kick" }
'''
B = 4  # the chunk size: the conftest engine's batch bucket (one compiled program for both)


def spec_of(text: str, base_dir=ROOT):
    return parse_spec(TINY + text, base_dir=base_dir)


# --------------------------------------------------------------------------- expansion


def test_grid_is_the_product_with_replicas_and_seeds():
    s = parse_spec('''
replicas = 2
[settings.scenario]
duration = 0.3
seed = 100
[[axis]]
name = "controller.k1"
values = [50, 100]
[[axis]]
name = "scenario.init_speed"
values = [0.2, 0.3, 0.4]
''')
    assert s.n_walkers == 2 * 3 * 2 and len(s.points) == 6
    assert s.points == [(50.0, 0.2), (50.0, 0.3), (50.0, 0.4), (100.0, 0.2), (100.0, 0.3), (100.0, 0.4)]
    ws = s.walkers()
    assert [w.index for w in ws] == list(range(12))
    assert [(w.point, w.replica) for w in ws[:4]] == [(0, 0), (0, 1), (1, 0), (1, 1)]
    assert [w.seed for w in ws] == [100 + i for i in range(12)]  # seed = base seed + walker index
    c = s.walker_config(9)  # point 4 = (100, 0.3), replica 1
    assert (c.controller.k1, c.scenario.init_speed) == (100.0, 0.3)
    assert isinstance(c.controller.k1, float)  # int 100 coerced by the schema
    assert s.walker_values(9) == {"controller.k1": 100.0, "scenario.init_speed": 0.3}
    assert (s.walker(9).point, s.walker(9).replica, s.walker(9).seed) == (4, 1, 109)
    assert s.base.scenario.duration == 0.3 and s.base.scenario.seed == 100


def test_linspace_logspace_and_random_draws_are_reproducible():
    text = '''
[[axis]]
name = "controller.k1"
linspace = [10, 20, 3]
[[axis]]
name = "controller.k2"
logspace = [1, 100, 3]
[[axis]]
name = "controller.kp_torso"
uniform = [100, 200, 4]
[[axis]]
name = "controller.kd_torso"
loguniform = [1, 1000, 5]
'''
    a, b = spec_of(text), spec_of(text)
    ax = {x.name: x.values for x in a.axes}
    assert ax["controller.k1"] == (10.0, 15.0, 20.0)
    assert ax["controller.k2"] == (1.0, 10.0, 100.0)  # lo/hi are values, not exponents
    u, lu = np.array(ax["controller.kp_torso"]), np.array(ax["controller.kd_torso"])
    assert len(u) == 4 and ((u >= 100) & (u <= 200)).all() and len(set(u)) == 4
    assert len(lu) == 5 and ((lu >= 1) & (lu <= 1000)).all()
    # drawn in axis order from one numpy Generator seeded by the spec's seed (4)
    rng = np.random.default_rng(4)
    np.testing.assert_allclose(u, rng.uniform(100, 200, 4))
    np.testing.assert_allclose(lu, np.exp(rng.uniform(0.0, math.log(1000), 5)))
    assert a.points == b.points and a.digest() == b.digest()
    c = parse_spec(TINY.replace("seed = 4", "seed = 5") + text)
    assert {x.name: x.values for x in c.axes}["controller.kp_torso"] != ax["controller.kp_torso"]
    assert c.digest() != a.digest()
    assert a.n_walkers == 3 * 3 * 4 * 5


def test_derived_names_target_speed_and_push_polar():
    s = spec_of('''
[[axis]]
name = "scenario.target_speed"
values = [0.5, 0.9]
[[axis]]
name = "scenario.push.magnitude"
values = [100.0]
[[axis]]
name = "scenario.push.angle"
values = [0.0, 90.0]
''')
    c = s.point_cfgs[3]  # (0.9, 100, 90)
    assert c.scenario.speed_profile == ((0.0, 0.9),)
    assert c.scenario.push.force_x == pytest.approx(100.0) and abs(c.scenario.push.force_y) < 1e-6
    c0 = s.point_cfgs[0]  # angle 0: forward
    assert c0.scenario.push.force_y == pytest.approx(100.0) and c0.scenario.push.force_x == 0.0


@pytest.mark.parametrize("axis, needle", [
    ('name = "controller.k_1"\nvalues = [1.0]', "unknown parameter 'controller.k_1' (did you mean 'controller.k1'?)"),
    ('name = "controler.k2"\nvalues = [1.0]', "did you mean 'controller.k2'?"),
    ('name = "controller.k1"\nvalues = []', "axis 'controller.k1': values is empty"),
    ('name = "controller.k1"\nlinspace = [200, 100, 3]', "axis 'controller.k1': linspace lo (200) > hi (100)"),
    ('name = "controller.k1"\nlogspace = [0, 100, 3]', "logspace needs lo > 0"),
    ('name = "controller.k1"\nuniform = [1, 2, 0]', "uniform n must be >= 1"),
    ('name = "controller.k_vf"\nvalues = [2.0, 0.5]', "axis 'controller.k_vf': value 0.5 refused: controller: k_vf must be >= 1"),
    ('name = "robot.thigh_length"\nvalues = [0.3, 0.4]', "robot.* parameters change the compiled model"),
    ('name = "sim.timestep"\nvalues = [0.001]', "not per-walker data"),
    ('name = "scenario.duration"\nvalues = [1.0]', "set it in [settings]"),
    ('name = "controller.k1"\nvalues = [1.0]\nlinspace = [1, 2, 2]', "give exactly one of"),
])
def test_bad_axes_are_refused_naming_the_axis(axis, needle):
    with pytest.raises(SpecError) as e:
        spec_of("[[axis]]\n" + axis)
    assert needle in str(e.value)


def test_a_value_valid_only_beside_another_axis_is_accepted():
    """f_liftoff 40 N is refused alone (base f_contact 30 N: the hysteresis needs f_liftoff below
    f_contact), but with f_contact swept over 50 and 60 N every point is valid; a point that stays
    invalid is refused naming the value's axis."""
    lift = '[[axis]]\nname = "controller.f_liftoff"\nvalues = [5.0, 40.0]\n'
    spec = spec_of(lift + '[[axis]]\nname = "controller.f_contact"\nvalues = [50.0, 60.0]\n')
    assert len(spec.points) == 4
    assert sorted({c.controller.f_liftoff for c in spec.point_cfgs}) == [5.0, 40.0]
    with pytest.raises(SpecError) as e:
        spec_of(lift + '[[axis]]\nname = "controller.f_contact"\nvalues = [35.0, 60.0]\n')
    assert "axis 'controller.f_liftoff': value 40.0 refused" in str(e.value)


def test_cli_refuses_a_bad_spec_with_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(TINY + '[[axis]]\nname = "robot.thigh_length"\nvalues = [0.3]\n')
    assert cli.main(["sweep", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "spec error" in err and "robot.*" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


# --------------------------------------------------------------------------- running


@pytest.fixture(scope="module")
def eng():
    s = spec_of("")
    return engine_mod.Engine(s.base)


SWEEP5 = '''
[[axis]]
name = "scenario.init_speed"
linspace = [0.2, 0.6, 5]
[[axis]]
name = "controller.k_vf"
values = [2.0]
'''


@pytest.fixture(scope="module")
def swept(eng, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep5")
    s = spec_of(SWEEP5)
    c0 = eng.compile_count
    res = sweep.run_sweep(s, out, batch=B, engine=eng)
    return s, out, res, eng.compile_count - c0


def test_sweep_rows_one_per_walker_and_one_compilation(swept):
    s, out, res, compiles = swept
    assert s.n_walkers == 5 and res.chunks == 2 and res.ran == [0, 1]  # 4 + (1 padded to 4)
    assert compiles == 1 and res.compile_count == 1  # the padded chunk did not recompile
    files = sorted(p.name for p in (out / "chunks").iterdir())
    assert files == ["chunk-00000.parquet", "chunk-00001.parquet"]  # no temp files left
    t = ds.dataset(str(out / "chunks")).to_table().sort_by("walker")
    assert t.num_rows == 5  # padded rows dropped
    assert t.column("walker").to_pylist() == [0, 1, 2, 3, 4]
    assert t.column("seed").to_pylist() == [0, 1, 2, 3, 4]
    assert t.column("scenario.init_speed").to_pylist() == [0.2, 0.3, 0.4, 0.5, 0.6]
    assert set(t.column("controller.k_vf").to_pylist()) == {2.0}
    for col in ("point", "replica", "fell", "t_fall", "speed_err_mean", "speed_err_rms",
                "step_length_mean", "step_length_std", "push_dir_err_mean_deg", "cap_activations",
                "cost_of_transport", "steps", "diverged", "distance"):
        assert col in t.column_names
    dist = t.column("distance").to_pylist()
    assert dist == sorted(dist) and dist[-1] - dist[0] > 0.05  # the swept kick speed reached the walkers
    man = json.loads((out / "manifest.json").read_text())
    assert man["walkers"] == 5 and man["chunk_size"] == B and man["status"] == "complete"
    assert set(man["chunk_timings"]) == {"00000", "00001"}
    assert man["chunk_timings"]["00001"]["padded"] == 2 * B - 5
    assert {"mujoco", "mjx", "jax", "numpy", "pyarrow"} <= set(man["versions"])
    assert man["device"] and "revision" in man["git"] and man["spec_text"].startswith(TINY)
    assert man["base_config"]["scenario"]["duration"] == 0.3


@pytest.mark.parametrize("w", [1, 4])  # walker 4 ran in the padded chunk
def test_sweep_row_equals_a_single_walker_run(swept, eng, w):
    s, out, _, _ = swept
    row = ds.dataset(str(out / "chunks")).to_table().filter(
        ds.field("walker") == w).to_pylist()[0]
    v = [0.2, 0.3, 0.4, 0.5, 0.6][w]
    cfg = config.load(None, ["scenario.duration=0.3", "scenario.init_noise=0.02", "scenario.start=\"kick\"",
                             f"scenario.init_speed={v}", "controller.k_vf=2.0"])
    alone = eng.run(eng.stack([eng.params_from_config(cfg, w)]), 0.3).rows[0]
    assert row["seed"] == w
    for k, a in alone.items():
        if k == "walker":
            continue
        b = row[k]
        if a is None or isinstance(a, (bool, int, str)):
            assert b == a, k
        elif math.isnan(a):
            assert b is None, k  # a metric that could not be computed is a null in Parquet
        else:
            assert b == pytest.approx(a, rel=1e-4, abs=1e-5), k  # float32 batch-1 vs batch-3: ~1e-7


def test_rerun_skips_and_a_changed_spec_is_refused(swept, eng, tmp_path, capsys):
    s, out, _, _ = swept
    again = sweep.run_sweep(s, out, engine=eng)
    assert again.ran == [] and again.skipped == [0, 1]
    with pytest.raises(sweep.SweepError, match=f"--batch {B}"):
        sweep.run_sweep(s, out, batch=2, engine=eng)
    changed = tmp_path / "changed.toml"
    changed.write_text(TINY + SWEEP5.replace("[2.0]", "[2.5]"))
    assert cli.main(["sweep", str(changed), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "holds a different sweep" in err and "Traceback" not in err
    assert ds.dataset(str(out / "chunks")).count_rows() == 5  # nothing mixed in


def test_report_on_a_real_sweep(swept):
    from mjx_walk import report

    s, out, _, _ = swept
    rep = report.sweep_report(out)
    names = {p.name for p in rep.files}
    assert "heat_survival__scenario.init_speed__controller.k_vf.png" in names
    assert "best.csv" in names and len(rep.ranked) == 5
    for p in rep.files:
        assert p.stat().st_size > 0


def test_sigkill_mid_run_then_resume_loses_and_duplicates_nothing(eng, tmp_path):
    spec = tmp_path / "tiny.toml"
    text = TINY + '''
replicas = 6
[[axis]]
name = "scenario.init_speed"
values = [0.3, 0.5]
'''
    spec.write_text(text)
    out = tmp_path / "out"
    chunks = out / "chunks"
    env = dict(os.environ, **{sweep.COMMIT_DELAY_ENV: "1.5"})  # hold each chunk before its rename
    proc = subprocess.Popen([sys.executable, "-m", "mjx_walk", "sweep", str(spec), "--out", str(out),
                             "--batch", str(B)], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 480
        while time.time() < deadline and proc.poll() is None:
            # kill while chunk 1 is written but not yet renamed (chunk 0 finished)
            if (chunks / "chunk-00000.parquet").exists() and list(chunks.glob(".chunk-00001.parquet.*")):
                break
            time.sleep(0.02)
        assert proc.poll() is None, "sweep ended before it could be killed:\n" + proc.stderr.read()
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert sorted(p.name for p in chunks.glob("chunk-*")) == ["chunk-00000.parquet"]
    assert list(chunks.glob(".chunk-00001.parquet.*"))  # the unfinished write stayed hidden
    assert ds.dataset(str(chunks)).count_rows() == B  # readable, the hidden temp file ignored
    man = json.loads((out / "manifest.json").read_text())
    assert man["status"] == "running" and list(man["chunk_timings"]) == ["00000"]

    res = sweep.run_sweep(sweep.load_spec(spec), out, resume=True, engine=eng)
    assert res.skipped == [0] and res.ran == [1, 2]
    names = sorted(p.name for p in chunks.iterdir())
    assert names == ["chunk-00000.parquet", "chunk-00001.parquet", "chunk-00002.parquet"]
    for p in chunks.iterdir():
        pq.read_table(p)  # every file readable
    t = ds.dataset(str(chunks)).to_table()
    ids = sorted(t.column("walker").to_pylist())
    assert ids == list(range(12))  # none lost, none duplicated
    assert sorted(t.column("seed").to_pylist()) == list(range(12))
    man = json.loads((out / "manifest.json").read_text())
    assert man["status"] == "complete" and len(man["sessions"]) == 2
    assert set(man["chunk_timings"]) == {"00000", "00001", "00002"}


# --------------------------------------------------------------------------- faults


def test_a_second_sweep_into_the_folder_is_refused_by_the_lock(swept, eng, tmp_path, capsys):
    """A live writer holds DIR/.lock (flock, its pid inside): a second sweep is refused, exit 2,
    nothing written. The kernel drops the flock when the writer dies (SIGKILL), so its stale
    lock file does not block the next sweep."""
    s, out, _, _ = swept
    spec = tmp_path / "s.toml"
    spec.write_text(TINY + SWEEP5)
    before = {p.name: p.stat().st_mtime_ns for p in (out / "chunks").iterdir()}
    man_before = (out / "manifest.json").read_bytes()
    code = ("import fcntl, os, sys, time; f = open(sys.argv[1], 'a+'); fcntl.flock(f, fcntl.LOCK_EX); "
            "f.seek(0); f.truncate(); f.write(str(os.getpid())); f.flush(); print('held', flush=True); "
            "time.sleep(120)")
    other = subprocess.Popen([sys.executable, "-c", code, str(out / sweep.LOCK_NAME)],
                             stdout=subprocess.PIPE, text=True)
    try:
        assert other.stdout.readline().strip() == "held"
        with pytest.raises(sweep.SweepError, match=rf"another sweep \(pid {other.pid}\) is writing"):
            sweep.run_sweep(s, out, engine=eng)
        assert cli.main(["sweep", str(spec), "--out", str(out), "--resume"]) == 2
        err = capsys.readouterr().err
        assert f"another sweep (pid {other.pid}) is writing" in err and "Traceback" not in err
        assert {p.name: p.stat().st_mtime_ns for p in (out / "chunks").iterdir()} == before
        assert (out / "manifest.json").read_bytes() == man_before
    finally:
        other.kill()
        other.wait()
    assert (out / sweep.LOCK_NAME).read_text() == str(other.pid)  # stale: its writer is dead
    again = sweep.run_sweep(s, out, engine=eng)
    assert again.ran == [] and again.skipped == [0, 1]
    assert (out / sweep.LOCK_NAME).read_text().strip() == str(os.getpid())


def test_resume_quarantines_a_truncated_or_foreign_chunk_and_reruns_it_bitwise(swept, eng, tmp_path,
                                                                                capsys):
    """--resume names a bad chunk file, moves it to DIR/quarantine/ (kept, out of the rows), runs
    that chunk again; a stray file is named and ignored. The rerun rows are bitwise the first
    run's (same spec, seeds and chunk layout)."""
    import shutil

    s, src, _, _ = swept
    out = tmp_path / "copy"
    shutil.copytree(src, out)
    first = ds.dataset(str(src / "chunks")).to_table().sort_by("walker").to_pylist()
    c0, c1 = out / "chunks" / "chunk-00000.parquet", out / "chunks" / "chunk-00001.parquet"
    truncated = c1.read_bytes()[: c1.stat().st_size // 2]
    c1.write_bytes(truncated)
    foreign = pq.read_table(c0).slice(0, 2)  # a readable Parquet file of other walkers
    pq.write_table(foreign.set_column(0, "walker", [[100, 101]]), c0)
    foreign_bytes = c0.read_bytes()
    stray = out / "chunks" / "notes.parquet"
    stray.write_bytes(b"not parquet")
    capsys.readouterr()
    res = sweep.run_sweep(s, out, resume=True, engine=eng)
    err = capsys.readouterr().err
    assert res.ran == [0, 1] and res.skipped == []
    assert f"{c1}: unreadable" in err and f"{c0}: holds walkers 100-101 (2), not 0-3 (4)" in err
    assert f"ignoring {stray}" in err
    moved = {p.name.split(".parquet")[0]: p.read_bytes() for p in (out / sweep.QUARANTINE).iterdir()}
    assert moved == {"chunk-00000": foreign_bytes, "chunk-00001": truncated}  # kept, not deleted
    assert stray.read_bytes() == b"not parquet"  # not ours: left where it was
    again = sweep.read_rows(out, skipped=(skip := [])).to_pylist()
    assert [p.name for p, _ in skip] == ["notes.parquet"]
    assert again == first  # every column of every row, bitwise


def test_ctrl_c_discards_the_chunk_being_written_and_says_how_to_resume(eng, tmp_path, capsys,
                                                                        monkeypatch):
    """SIGINT while chunk 1 sits written but not yet renamed (the commit delay): exit 130, one
    line with the resume command, no traceback, chunk 0 kept, no temp file left; the resume
    runs chunks 1-2 and every walker is there once."""
    import threading

    spec = tmp_path / "tiny.toml"
    spec.write_text(TINY + 'replicas = 6\n[[axis]]\nname = "scenario.init_speed"\nvalues = [0.3, 0.5]\n')
    out = tmp_path / "out"
    chunks = out / "chunks"
    monkeypatch.setenv(sweep.COMMIT_DELAY_ENV, "0.5")
    monkeypatch.setattr(engine_mod, "Engine", lambda cfg, devices=None: eng)  # the CLI's engine: this one
    from mjx_walk.sweep import store as sweep_store

    real_write = sweep_store.write_parquet_atomic

    def write(table, final):
        if final.name == "chunk-00001.parquet":  # Ctrl-C lands in the sleep before the rename
            threading.Timer(0.1, os.kill, (os.getpid(), signal.SIGINT)).start()
        real_write(table, final)

    monkeypatch.setattr(sweep_store, "write_parquet_atomic", write)  # what the store writes with
    # Python's own SIGINT handler, also when the suite was started with SIGINT ignored (a shell's
    # background job, nohup): Ctrl-C is what this test sends
    old_handler = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        rc = cli.main(["sweep", str(spec), "--out", str(out), "--batch", str(B)])
    finally:
        signal.signal(signal.SIGINT, old_handler)
    err = capsys.readouterr().err
    assert rc == 130, err
    assert "Traceback" not in err
    assert (f"interrupted; the chunk being run was discarded, 1 finished chunk(s) kept in {out}; "
            f"to resume: mjx-walk sweep {spec} --out {out} --resume --batch {B}") in err
    assert sorted(p.name for p in chunks.iterdir()) == ["chunk-00000.parquet"]  # no temp file
    assert not list(out.glob(".manifest.json.*"))
    man = json.loads((out / "manifest.json").read_text())
    assert man["status"] == "running" and list(man["chunk_timings"]) == ["00000"]
    monkeypatch.setattr(sweep_store, "write_parquet_atomic", real_write)
    res = sweep.run_sweep(sweep.load_spec(spec), out, resume=True, engine=eng)
    assert res.skipped == [0] and res.ran == [1, 2]
    assert sorted(ds.dataset(str(chunks)).to_table().column("walker").to_pylist()) == list(range(12))


def test_view_reproduces_the_stored_rows_exactly(swept, eng, tmp_path, monkeypatch, capsys):
    """``mjx-walk view DIR --walker 1 --walker 4`` re-simulates both walkers (in the sweep's chunk
    layout, each in another lane than in the sweep: 1 was lane 1 of chunk 0, 4 lane 0 of chunk 1)
    and every metric equals the stored row bit for bit; the CLI says so."""
    from mjx_walk import view_cli
    from mjx_walk.sweep.select import row_config

    s, out, _, _ = swept
    monkeypatch.setattr(engine_mod, "Engine", lambda cfg: eng)  # view's engine: this one
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    man, rows = view_cli.load_sweep(str(out))
    by_id = {r["walker"]: r for r in rows}
    capsys.readouterr()
    assert cli.main(["view", str(out), "--walker", "1", "--walker", "4",
                     "--save", str(tmp_path / "v.rrd")]) == 0
    err = capsys.readouterr().err
    assert f"in the sweep's chunk layout ({B} walkers)" in err
    for w in (1, 4):
        assert f"walker {w}: the sweep's row reproduced exactly" in err, err
    # the same through the Python functions, value by value
    jobs = [(w, row_config(man, by_id[w]), 0) for w in (1, 4)]
    got = view_cli.simulate(jobs, man["duration_s"], log=lambda m: None, batch=man["chunk_size"],
                            engine_=eng)
    for (w, _, _, row) in got:
        assert view_cli.compare_row(by_id[w], row) == [], w
        assert len(row) > 20 and row["distance"] == by_id[w]["distance"]


def test_a_full_disk_mid_sweep_keeps_the_finished_chunks(eng, tmp_path, capsys, monkeypatch):
    """ENOSPC while chunk 1 is written: one line (exit 1, no traceback) naming the error and the
    resume command; chunk 0 intact, no partial or temp file; the resume completes the sweep."""
    import errno

    spec = tmp_path / "tiny.toml"
    spec.write_text(TINY + 'replicas = 6\n[[axis]]\nname = "scenario.init_speed"\nvalues = [0.3, 0.5]\n')
    out = tmp_path / "out"
    monkeypatch.setattr(engine_mod, "Engine", lambda cfg, devices=None: eng)
    real = pq.write_table

    def full_disk(table, where, **kw):
        if table.column("chunk")[0].as_py() == 1:
            where.write(b"PAR1 half a file")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(table, where, **kw)

    monkeypatch.setattr(pq, "write_table", full_disk)
    assert cli.main(["sweep", str(spec), "--out", str(out), "--batch", str(B)]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert f"cannot write into {out}: No space left on device" in err
    assert f"1 finished chunk(s) kept; once it can be written, resume: mjx-walk sweep {spec}" in err
    assert sorted(p.name for p in (out / "chunks").iterdir()) == ["chunk-00000.parquet"]
    assert ds.dataset(str(out / "chunks")).to_table().column("walker").to_pylist() == list(range(B))
    monkeypatch.setattr(pq, "write_table", real)
    res = sweep.run_sweep(sweep.load_spec(spec), out, resume=True, engine=eng)
    assert res.skipped == [0] and res.ran == [1, 2]


def test_base_override_runs_the_spec_around_another_config(tmp_path, capsys):
    text = (ROOT / "sweeps/robust_slope.toml").read_text()
    own = parse_spec(text, base_dir=ROOT / "sweeps")
    other = sweep.load_spec(ROOT / "sweeps/robust_slope.toml", base=str(ROOT / "configs/paper_2ms.toml"))
    assert own.base.sim.timestep == 0.001 and other.base.sim.timestep == 0.002
    assert other.base.scenario.duration == own.base.scenario.duration == 30.0  # [settings] still apply
    assert own.base.sim.variations and other.base.sim.variations
    assert own.digest() != other.digest()
    rc = cli.main(["sweep", str(ROOT / "sweeps/robust_slope.toml"), "--out", str(tmp_path / "o"),
                   "--base", str(tmp_path / "nope.toml"), "--dry-run"])
    assert rc == 2 and "--base: config file not found" in capsys.readouterr().err


# --------------------------------------------------------------------------- several processes


def test_a_sweep_shared_by_two_processes_has_the_rows_of_one(swept, eng, tmp_path):
    """Process 1 of 2, then process 0 of 2, into one folder: each runs its own chunks
    (k % 2 == id), keeps its own record, and the rows are those of the one-process sweep, bit for
    bit (same engine, same chunk layout)."""
    s, out1, _, _ = swept
    out = tmp_path / "shared"
    r1 = sweep.run_sweep(s, out, batch=B, engine=eng, process_id=1, num_processes=2)
    assert r1.ran == [1] and r1.manifest["process"] == 1
    assert sweep.read_rows(out).column("walker").to_pylist() == [4]  # chunk 1 alone so far
    r0 = sweep.run_sweep(s, out, batch=B, engine=eng, process_id=0, num_processes=2)
    assert r0.ran == [0]
    assert sweep.read_rows(out).equals(sweep.read_rows(out1))
    store = sweep.SweepStore(out)
    man = store.manifest()
    assert man["processes"] == 2 and man["digest"] == s.digest()
    recs = store.process_records()
    assert [(r["process"], r["chunks"], r["status"], list(r["chunk_timings"])) for r in recs] == \
        [(0, [0], "complete", ["00000"]), (1, [1], "complete", ["00001"])]
    # a rerun finds its chunks done; another process count is refused, naming both
    again = sweep.run_sweep(s, out, batch=B, engine=eng, process_id=0, num_processes=2)
    assert again.ran == [] and again.skipped == [0]
    with pytest.raises(sweep.SweepError, match="started by 2 process"):
        sweep.run_sweep(s, out, batch=B, engine=eng, process_id=0, num_processes=3)
    with pytest.raises(sweep.SweepError, match="0 <= id < count"):
        sweep.run_sweep(s, out, batch=B, engine=eng, process_id=2, num_processes=2)
    from mjx_walk import report

    assert report.sweep_report(out).table_text == report.sweep_report(out1).table_text  # (NaN != NaN in .ranked)


@pytest.mark.parametrize("args, env, msg", [
    (["--process-id", "1"], {}, "go together"),
    (["--num-processes", "2", "--process-id", "2"], {}, "must be below"),
    ([], {"MJX_WALK_PROCESS_ID": "x1"}, "expected an integer"),
    (["--coordinator", "localhost:1"], {}, "needs --num-processes"),
])
def test_bad_process_flags_exit_2(tmp_path, monkeypatch, capsys, args, env, msg):
    spec = tmp_path / "tiny.toml"
    spec.write_text(TINY + '[[axis]]\nname = "scenario.init_speed"\nvalues = [0.3]\n')
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    assert cli.main(["sweep", str(spec), "--out", str(tmp_path / "o"), *args]) == 2
    err = capsys.readouterr().err
    assert msg in err and "Traceback" not in err


@pytest.mark.distributed
def test_two_processes_through_jax_distributed(tmp_path):
    """Two `mjx-walk sweep` processes joined by jax.distributed (a coordinator on this host): each
    runs its chunks on its own devices, and the folder holds the rows of a one-process sweep."""
    import socket

    spec = tmp_path / "tiny.toml"
    spec.write_text(TINY + 'batch = 2\n[[axis]]\nname = "scenario.init_speed"\nvalues = [0.3, 0.4, 0.5, 0.6]\n')  # 2 chunks
    with socket.socket() as sk:
        sk.bind(("localhost", 0))
        port = sk.getsockname()[1]
    out = tmp_path / "o"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-m", "mjx_walk", "sweep", str(spec), "--out", str(out), "--quiet",
           "--num-processes", "2", "--coordinator", f"localhost:{port}"]
    procs = [subprocess.Popen(cmd + ["--process-id", str(p)], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for p in (0, 1)]
    outs = [p.communicate(timeout=900) for p in procs]
    for p, (_, err) in zip(procs, outs):
        assert p.returncode == 0, err[-2000:]
    one = tmp_path / "one"
    r = subprocess.run([sys.executable, "-m", "mjx_walk", "sweep", str(spec), "--out", str(one), "--quiet"],
                       env=env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    assert sweep.read_rows(out).equals(sweep.read_rows(one))
    recs = sweep.SweepStore(out).process_records()
    assert [r["chunks"] for r in recs] == [[0], [1]]
    assert all(r["sessions"][-1]["device"] and r["status"] == "complete" for r in recs)
