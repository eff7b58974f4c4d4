"""Malformed inputs, kept as data: one row per case (adding a case is a line).

Each case runs ``mjx-walk`` (in-process through ``cli.main``; a few through ``python -m
mjx_walk``) and must give exit status 2 and one error line on stderr naming the key or file, no
traceback, nothing written anywhere under the test's folder, and return at once: no case may
reach the simulation (``Engine`` is replaced by one that fails the test), and the cases that used
to hang (an exploding grid, ``--where 10**10**10``, ``--best -1``) return within a second.

Placeholders in argv: ``{tmp}`` the case's folder, ``{cfg}`` an empty config there (the built-in
defaults), ``{out}`` an output folder there (not made), ``{sw}`` a small sweep folder there (made
without simulating: 3 walkers in 2 chunks). ``files`` are written before the run (relative to
``{tmp}``; bytes or text), after the sweep folder is made, so that they can spoil it.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import NamedTuple

import pytest

from mjx_walk import cli, config, engine, inputs, report, sweep, view_cli  # noqa: F401  (imports JAX once)
from mjx_walk.metrics import Results

LIMIT_S = 3.0  # any case: well under the ~1 min of a compile, or a simulation
HANG_LIMIT_S = 1.0  # the cases that used to hang (or allocate without bound)


class Case(NamedTuple):
    id: str
    argv: list
    needle: str  # must appear in the error line
    files: dict = {}
    hang: bool = False  # used to hang: must return within HANG_LIMIT_S
    proc: bool = False  # run as `python -m mjx_walk` (the console path), not in-process


RUN = ["run", "{cfg}", "--out", "{out}"]
VIEW = ["view", "{sw}", "--save", "{tmp}/v.rrd"]
KNOTS17 = "[scenario]\nspeed_profile = [" + ", ".join(f"[{i}.0, 0.5]" for i in range(17)) + "]\n"
EXPLODE = "".join(f'[[axis]]\nname = "controller.{k}"\nlinspace = [1, 2, 1000]\n'
                  for k in ("k1", "k2", "kp_torso", "kd_torso", "k_vf"))
K1 = '[[axis]]\nname = "controller.k1"\n'

CASES = [
    # --- numbers in the config, through --set (every float finite; ranges next to the fields)
    Case("k1-nan", RUN + ["--set", "controller.k1=nan"], "controller.k1: expected a finite number"),
    Case("k1-inf", RUN + ["--set", "controller.k1=inf"], "controller.k1"),
    Case("k1-1e400", RUN + ["--set", "controller.k1=1e400"], "controller.k1"),
    Case("kp-torso-minus-inf", RUN + ["--set", "controller.kp_torso=-inf"], "controller.kp_torso"),
    Case("k1-beyond-float32", RUN + ["--set", "controller.k1=1e39"], "float32"),
    Case("init-noise-nan", RUN + ["--set", "scenario.init_noise=nan"], "scenario.init_noise"),
    Case("init-noise-1e9", RUN + ["--set", "scenario.init_noise=1e9"], "init_noise must be in [0, 1]"),
    Case("duration-nan", RUN + ["--set", "scenario.duration=nan"], "scenario.duration"),
    Case("duration-flag-inf", RUN + ["--duration", "inf"], "scenario.duration"),
    Case("duration-flag-nan", RUN + ["--duration", "nan"], "scenario.duration"),
    Case("duration-1e12", RUN + ["--duration", "1e12"], "duration must be in (0, 86400]"),
    Case("control-dt-inf", RUN + ["--set", "sim.control_dt=inf"], "sim.control_dt"),
    Case("timestep-nan", RUN + ["--set", "sim.timestep=nan"], "sim.timestep"),
    Case("seed-negative", RUN + ["--set", "scenario.seed=-1"], "seed must be in [0, 4294967295]"),
    Case("step-length-max-below-floor", RUN + ["--set", "controller.step_length_max=0.01"],
         "step_length_max must be >= 0.05 m"),
    Case("seed-2-32", RUN + ["--set", "scenario.seed=4294967296"], "seed must be in [0, 4294967295]"),
    Case("seed-plus-walkers", RUN + ["--walkers", "2", "--set", "scenario.seed=4294967295"], "seed + walkers"),
    Case("record-hz-nan", RUN + ["--set", "output.record_hz=nan"], "output.record_hz"),
    Case("push-time-nan", RUN + ["--set", "scenario.push.time=nan"], "scenario.push.time"),
    Case("push-force-1e9", RUN + ["--set", "scenario.push.force_y=1e9"], "force_y"),
    Case("profile-nan", RUN + ["--set", "scenario.speed_profile=[[0.0, nan]]"], "scenario.speed_profile"),
    Case("steady-start-inf", RUN + ["--set", "scenario.steady_start=inf"], "scenario.steady_start"),
    Case("init-speed-1e9", RUN + ["--set", "scenario.init_speed=1e9"], "init_speed must be in [-3, 3]"),
    Case("knots-17", ["run", "{tmp}/k.toml", "--out", "{out}"], "17 knots; at most 16", {"k.toml": KNOTS17}),
    # --- counts on the command line
    Case("walkers-1e9-text", RUN + ["--walkers", "1e9"], "--walkers"),
    Case("walkers-1e9", RUN + ["--walkers", "1000000000"], "walkers must be in [1, 1048576]", hang=True),
    Case("walkers-0", RUN + ["--walkers", "0"], "--walkers must be >= 1"),
    Case("walkers-minus-1", RUN + ["--walkers", "-1"], "--walkers must be >= 1"),
    Case("report-top-minus-1", ["report", "{sw}", "--top", "-1"], "--top"),
    Case("view-best-minus-1", VIEW + ["--best", "-1"], "--best", hang=True),
    Case("view-best-0", VIEW + ["--best", "0"], "--best"),
    Case("view-chunks-all-garbage", VIEW + ["--walker", "0"], "no readable chunks",
         {"sw/chunks/chunk-00000.parquet": b"garbage", "sw/chunks/chunk-00001.parquet": b"PAR1"}),
    Case("view-limit-minus-1", VIEW + ["--where", "walker >= 0", "--limit", "-1"], "--limit", hang=True),
    Case("view-duration-nan", VIEW + ["--walker", "0", "--duration", "nan"], "--duration"),
    Case("view-record-hz-nan", VIEW + ["--walker", "0", "--record-hz", "nan"], "--record-hz"),
    Case("sweep-batch-0", ["sweep", "{tmp}/s.toml", "--out", "{out}", "--batch", "0"], "--batch",
         {"s.toml": K1 + "values = [1.0]\n"}),
    # --- config files
    Case("config-is-a-folder", ["run", "{tmp}/d", "--out", "{out}"], "is a directory", {"d/x": ""}),
    Case("config-binary", ["run", "{tmp}/g.toml", "--out", "{out}"], "g.toml: not UTF-8",
         {"g.toml": bytes(range(256)) * 4}),
    Case("config-utf16", ["run", "{tmp}/u.toml", "--out", "{out}"], "u.toml: not UTF-8",
         {"u.toml": "[scenario]\nduration = 1.0\n".encode("utf-16")}),
    Case("config-missing", ["run", "{tmp}/none.toml", "--out", "{out}"], "none.toml"),
    Case("model-config-is-a-folder", ["model", "{tmp}/d", "--xml", "-"], "is a directory", {"d/x": ""}),
    # --- output paths, checked before the simulation
    Case("out-is-a-file", ["run", "{cfg}", "--out", "{tmp}/f"], "--out", {"f": "x"}),
    Case("out-under-a-file", ["run", "{cfg}", "--out", "{tmp}/f/sub"], "--out", {"f": "x"}),
    Case("out-unwritable", ["run", "{cfg}", "--out", "/proc/mjx-walk-test/out"], "--out /proc/mjx-walk-test/out"),
    Case("out-holds-a-run", ["run", "{cfg}", "--out", "{tmp}/old"], "--force",
         {"old/metrics.json": "{}", "old/trajectory.npz": b"old"}),
    Case("figure-missing-folder", RUN + ["--figure", "{tmp}/nodir/f.png"], "--figure"),
    Case("figure-is-a-folder", RUN + ["--figure", "{tmp}/d"], "--figure", {"d/x": ""}),
    Case("figure-unknown-format", RUN + ["--figure", "{tmp}/f.xyz"], "--figure"),
    Case("model-xml-missing-folder", ["model", "--xml", "{tmp}/nodir/m.xml"], "--xml"),
    Case("model-xml-is-a-folder", ["model", "--xml", "{tmp}/d"], "--xml", {"d/x": ""}),
    Case("view-save-under-a-file", ["view", "{sw}", "--walker", "0", "--save", "{tmp}/f/v.rrd"], "--save", {"f": "x"}),
    Case("sweep-out-is-a-file", ["sweep", "{tmp}/s.toml", "--out", "{tmp}/f"], "--out",
         {"s.toml": K1 + "values = [1.0]\n", "f": "x"}),
    # --- sweep specs: sizes counted before expansion
    Case("sweep-grid-explodes", ["sweep", "{tmp}/s.toml", "--out", "{out}"], "1e+15 walkers",
         {"s.toml": EXPLODE}, hang=True),
    Case("sweep-replicas-1e12", ["sweep", "{tmp}/s.toml", "--out", "{out}", "--dry-run"], "replicas",
         {"s.toml": "replicas = 1000000000000\n" + K1 + "values = [1.0]\n"}, hang=True),
    Case("sweep-linspace-n-1e12", ["sweep", "{tmp}/s.toml", "--out", "{out}"], "linspace n",
         {"s.toml": K1 + "linspace = [1, 2, 1000000000000]\n"}, hang=True),
    Case("sweep-nan-value", ["sweep", "{tmp}/s.toml", "--out", "{out}", "--dry-run"], "controller.k1",
         {"s.toml": K1 + "values = [1.0, nan]\n"}),
    Case("sweep-seeds-beyond-uint32", ["sweep", "{tmp}/s.toml", "--out", "{out}"], "uint32",
         {"s.toml": 'settings = { "scenario.seed" = 4294967290 }\n' + K1 + "linspace = [1, 2, 10]\n"}),
    Case("sweep-spec-binary", ["sweep", "{tmp}/s.toml", "--out", "{out}"], "s.toml: not UTF-8",
         {"s.toml": bytes(range(256))}),
    Case("sweep-spec-is-a-folder", ["sweep", "{tmp}/d", "--out", "{out}"], "Is a directory", {"d/x": ""}),
    # --- report on a spoiled sweep folder
    Case("report-manifest-not-json", ["report", "{sw}"], "manifest.json: not valid JSON",
         {"sw/manifest.json": "{not json"}),
    Case("report-manifest-truncated", ["report", "{sw}"], "manifest.json: not valid JSON",
         {"sw/manifest.json": '{"format": "mjx_walk.sweep/1", "axes": ['}),
    Case("report-manifest-no-axes", ["report", "{sw}"], "no 'axes'", {"sw/manifest.json": '{"walkers": 3}'}),
    Case("report-manifest-a-list", ["report", "{sw}"], "manifest.json: expected a JSON object",
         {"sw/manifest.json": "[1, 2]"}),
    Case("report-every-chunk-garbage", ["report", "{sw}"], "no readable chunks",
         {"sw/chunks/chunk-00000.parquet": b"PAR1garbage", "sw/chunks/chunk-00001.parquet": b"x"}),
    # --- the --where language of view: bounded
    Case("where-power-tower", VIEW + ["--where", "10**10**10 < 1"], "matches none", hang=True),
    Case("where-int-power", VIEW + ["--where", "walker + 9**9**9 < 0"], "matches none", hang=True),
    Case("where-string-repeat", VIEW + ["--where", "'ab' * 10**12 == 'x'"], "matches none", hang=True),
    Case("where-division-by-zero", VIEW + ["--where", "1/0 < 0"], "matches none"),
    Case("where-too-long", VIEW + ["--where", " or ".join(["walker == 1"] * 200)], "characters", hang=True),
    Case("where-too-deep", VIEW + ["--where", "-" * 900 + "1 > 0"], "--where", hang=True),
    Case("where-code", VIEW + ["--where", "__import__('os').system('true')"], "--where"),
    # --- bench: batch sizes, counts and output files checked before anything is measured
    Case("bench-walkers-2e6", ["bench", "--walkers", "2000000"], "each batch size must be <= 1048576",
         hang=True),
    Case("bench-walkers-text", ["bench", "--walkers", "4,x"], "--walkers must be a comma-separated"),
    Case("bench-steps-1e7", ["bench", "--walkers", "1", "--steps", "10000000"], "--steps must be <="),
    Case("bench-json-no-folder", ["bench", "--walkers", "1", "--json", "{tmp}/no/b.json"], "--json"),
    # --- the console script (a fresh process: native stderr diverted, JAX imported)
    Case("proc-config-binary", ["run", "{tmp}/g.toml", "--out", "{out}"], "g.toml: not UTF-8",
         {"g.toml": b"\xff\xfe\x00garbage"}, proc=True),
    Case("proc-walkers-1e9", RUN + ["--walkers", "1000000000"], "walkers must be in", proc=True),
    Case("proc-report-no-axes", ["report", "{sw}"], "no 'axes'", {"sw/manifest.json": "{}"}, proc=True),
]

SPEC = '[[axis]]\nname = "controller.k1"\nvalues = [100.0, 200.0, 300.0]\n'


def _row(k1: float) -> dict:
    nan = math.nan
    return {"walker": 0, "fell": k1 > 250, "t_fall": 1.0 if k1 > 250 else None, "diverged": False,
            "time": 2.0, "distance": 1.0, "steps": 3, "steady_steps": 2, "speed_err_mean": 0.01,
            "speed_err_rms": k1 / 1e4, "speed_err_max": 0.03, "speed_max": nan, "speed_min": nan,
            "step_length_mean": 0.3, "step_length_std": 0.01, "cost_of_transport": 0.4, "missing": ""}


def make_sweep_dir(out: Path, text: str = SPEC, batch: int = 2) -> sweep.Spec:
    """A finished sweep folder with synthetic rows (no simulation)."""
    spec = sweep.parse_spec(text)
    store = sweep.SweepStore(out)
    store.chunks.mkdir(parents=True)
    ws = spec.walkers()
    for k in range(math.ceil(len(ws) / batch)):
        part = ws[k * batch:(k + 1) * batch]
        rows = [_row(spec.walker_values(w.index)["controller.k1"]) for w in part]
        store.write_chunk(k, sweep.rows_table(spec, part, Results.from_rows(rows), k))
    man = sweep.new_manifest(spec, batch, git={})
    man["status"] = "complete"
    store.write_manifest(man)
    return spec


@pytest.fixture(scope="module")
def sweep_template(tmp_path_factory):
    d = tmp_path_factory.mktemp("template") / "sw"
    make_sweep_dir(d)
    return d


@pytest.fixture(autouse=True)
def no_simulation(monkeypatch):
    def refuse(*a, **k):
        raise AssertionError("a malformed input reached the simulation")

    monkeypatch.setattr(engine.Engine, "__init__", refuse)


def _snapshot(root: Path) -> dict:
    return {str(p.relative_to(root)): (p.is_dir(), None if p.is_dir() else (p.stat().st_size, p.stat().st_mtime_ns))
            for p in root.rglob("*")}


def _prepare(case: Case, tmp: Path, template: Path) -> list[str]:
    (tmp / "c.toml").write_text("")
    subst = {"{tmp}": str(tmp), "{cfg}": str(tmp / "c.toml"), "{out}": str(tmp / "out"),
             "{sw}": str(tmp / "sw")}
    if any("{sw}" in x for x in case.argv):
        shutil.copytree(template, tmp / "sw")
    for rel, content in case.files.items():
        p = tmp / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        (p.write_bytes if isinstance(content, bytes) else p.write_text)(content)
    argv = []
    for x in case.argv:
        for k, v in subst.items():
            x = x.replace(k, v)
        argv.append(x)
    return argv


def _call(argv: list[str], capsys) -> tuple[int, str, float]:
    t0 = time.perf_counter()
    try:
        code = cli.main(argv)
    except SystemExit as e:  # argparse
        code = e.code
    dt = time.perf_counter() - t0
    return code, capsys.readouterr().err, dt


@pytest.mark.parametrize("case", [pytest.param(c, id=c.id) for c in CASES])
def test_malformed_input_is_refused(case, tmp_path, capsys, sweep_template):
    argv = _prepare(case, tmp_path, sweep_template)
    before = _snapshot(tmp_path)
    if case.proc:
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "mjx_walk", *argv], capture_output=True, text=True,
                           timeout=120, cwd=tmp_path)
        code, err, dt = r.returncode, r.stderr, 0.0  # (a fresh process imports JAX: not timed)
        assert time.perf_counter() - t0 < 60
    else:
        code, err, dt = _call(argv, capsys)
    assert code == 2, err
    assert "Traceback" not in err, err
    errors = [ln for ln in err.splitlines() if ln.startswith("mjx-walk")]
    assert len(errors) == 1, err  # one error line (stage lines such as "starting ..." aside)
    assert case.needle in errors[0], err
    assert _snapshot(tmp_path) == before, "a refused input wrote files"
    assert dt < (HANG_LIMIT_S if case.hang else LIMIT_S), f"{dt:.2f} s"


def test_the_table_is_large_enough():
    assert len(CASES) >= 40 and len({c.id for c in CASES}) == len(CASES)


def test_config_knot_limit_is_the_engines():
    assert config.MAX_KNOTS == engine.MAX_KNOTS


# --------------------------------------------------------------------------- results not lost


class FakeEngine:
    """Stands in for the engine in `run` (no simulation): checks that the output folder exists
    before the rollout starts."""

    runs: list = []

    def __init__(self, cfg, devices=None):
        self.cfg = cfg
        self.exec_cache = {"segment": "off"}

    def batch_params(self, cfg):
        return None

    def run(self, params, duration, record=0, record_hz=60.0, progress=None, stage=None):
        import types

        FakeEngine.runs.append(sorted(p.name for p in Path("runs").iterdir()) if Path("runs").is_dir() else [])
        n = self.cfg.scenario.walkers
        rows = [{"walker": i, "fell": False, "diverged": False, "distance": 0.1 * i, "missing": ""}
                for i in range(n)]
        return types.SimpleNamespace(rows=rows, metrics=Results.from_rows(rows), ticks=int(round(duration / self.cfg.sim.control_dt)),
                                     compile_s=0.0, wall_s=0.01, frames=None)


@pytest.fixture
def fake_engine(monkeypatch, tmp_path):
    monkeypatch.setattr(engine, "Engine", FakeEngine)
    monkeypatch.chdir(tmp_path)
    FakeEngine.runs = []
    (tmp_path / "c.toml").write_text("")
    return tmp_path


def test_two_runs_in_one_second_get_two_folders(fake_engine, monkeypatch, capsys):
    monkeypatch.setattr(inputs.time, "strftime", lambda fmt, *a: "20260101-000000")
    assert cli.main(["run", "c.toml", "--walkers", "2", "--duration", "0.1"]) == 0
    assert cli.main(["run", "c.toml", "--walkers", "3", "--duration", "0.1"]) == 0
    runs = fake_engine / "runs"
    assert sorted(p.name for p in runs.iterdir()) == ["20260101-000000", "20260101-000000-2"]
    # each folder was made before its rollout began, and holds its own run
    assert FakeEngine.runs == [["20260101-000000"], ["20260101-000000", "20260101-000000-2"]]
    for name, n in (("20260101-000000", 2), ("20260101-000000-2", 3)):
        assert len(json.loads((runs / name / "metrics.json").read_text())["walkers"]) == n
    out = capsys.readouterr().out
    assert "runs/20260101-000000/metrics.json" in out and "runs/20260101-000000-2/metrics.json" in out


def test_claim_run_dir_is_atomic_and_suffixes(tmp_path):
    a = inputs.claim_run_dir(None, root=str(tmp_path / "runs"), stamp="S")
    b = inputs.claim_run_dir(None, root=str(tmp_path / "runs"), stamp="S")
    c = inputs.claim_run_dir(None, root=str(tmp_path / "runs"), stamp="S")
    assert [p.name for p in (a, b, c)] == ["S", "S-2", "S-3"] and all(p.is_dir() for p in (a, b, c))


def test_an_earlier_run_in_out_is_refused_unless_force(fake_engine, capsys):
    old = fake_engine / "old"
    old.mkdir()
    (old / "metrics.json").write_text('{"walkers": []}')
    (old / "trajectory.npz").write_bytes(b"an earlier run's trajectory")
    (old / "notes.txt").write_text("mine")
    assert cli.main(["run", "c.toml", "--walkers", "2", "--duration", "0.1", "--out", "old"]) == 2
    err = capsys.readouterr().err
    assert "already holds the results of an earlier run (metrics.json, trajectory.npz)" in err
    assert "--force" in err and FakeEngine.runs == []  # refused before the rollout
    assert (old / "metrics.json").read_text() == '{"walkers": []}'
    # --force: the earlier run's files go (no stale trajectory beside the new metrics); others stay
    assert cli.main(["run", "c.toml", "--walkers", "2", "--duration", "0.1", "--out", "old", "--force"]) == 0
    assert len(json.loads((old / "metrics.json").read_text())["walkers"]) == 2
    assert not (old / "trajectory.npz").exists() and (old / "notes.txt").read_text() == "mine"
    # an existing folder without results (e.g. made by hand) is used as it is
    (fake_engine / "empty").mkdir()
    assert cli.main(["run", "c.toml", "--walkers", "1", "--duration", "0.1", "--out", "empty"]) == 0
