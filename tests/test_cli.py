"""Command line: help on every subcommand, bad configs give exit 2 with the key's name."""

import json
import subprocess
import sys

import pytest

from mjx_walk import cli, config, configio


def run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "mjx_walk", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=600)


def test_help_on_every_subcommand(capsys):
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "cmd")
    assert {"run", "model"} <= set(sub.choices)
    for name in sub.choices:
        with pytest.raises(SystemExit) as e:
            cli.main([name, "--help"])
        assert e.value.code == 0
        assert "usage" in capsys.readouterr().out


@pytest.mark.parametrize("setting, key", [
    ("controller.k11=3", "controller.k1"),
    ("controller.k1=abc", "controller.k1"),
    ("scenario.duration=-1", "duration"),
    ("controller.k_vf=0.5", "k_vf"),
    ("sim.control_dt=0.0015", "control_dt"),
    ("sim.solver=foo", "sim.solver"),
])
def test_bad_values_exit_2_naming_the_key(setting, key, capsys):
    code = cli.main(["run", "configs/default.toml", "--set", setting])
    err = capsys.readouterr().err
    assert code == 2 if code is not None else False
    assert key in err and "Traceback" not in err


def test_bad_file_exit_2(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text("[controler]\nk1 = 3\n")
    assert cli.main(["run", str(p)]) == 2
    assert "controller" in capsys.readouterr().err
    assert cli.main(["run", str(tmp_path / "missing.toml")]) == 2


def test_shipped_configs_load():
    d = config.load("configs/default.toml")
    p = config.load("configs/paper.toml")
    assert p.scenario.duration == 200.0
    assert p.scenario.speed_profile[-1] == (40.0, 0.83)
    assert p.scenario.speed_profile[0][1] == 0.69
    assert d.sim.control_dt == 0.001
    round_trip = configio.from_dict(config.Config, configio.to_dict(p))
    assert round_trip == p


def test_model_writes_mjcf(tmp_path):
    out = tmp_path / "m.xml"
    assert cli.main(["model", "--xml", str(out)]) == 0
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(out))
    assert m.nv == 27


def _strict_json(path):
    def refuse(name):
        raise ValueError(f"non-standard JSON token {name}")

    return json.loads(path.read_text(), parse_constant=refuse)


def test_run_writes_metrics(tmp_path):
    r = run_cli("run", "configs/default.toml", "--walkers", "3", "--duration", "0.3", "--out", str(tmp_path),
                "--set", "scenario.steady_start=1")
    assert r.returncode == 0, r.stderr
    assert "walker" in r.stdout and "fell" in r.stdout
    # the steady window (from 1 s) lies after the run's end: said before the run and in the rows
    assert "warning: the steady window starts at 1 s" in r.stderr
    assert "the steady window starts at 1 s, at or after the end of the run (0.3 s)" in r.stdout
    # a stage line names the wait before it happens (a pipe gets plain lines)
    assert "starting (importing JAX and MuJoCo) ..." in r.stderr.splitlines()[0]
    assert ("compiling the rollout" in r.stderr) or ("loading the compiled rollout" in r.stderr)
    meta = _strict_json(tmp_path / "metrics.json")  # standard JSON: null, never NaN
    assert len(meta["walkers"]) == 3
    assert meta["config"]["scenario"]["walkers"] == 3
    w0 = meta["walkers"][0]
    assert {"speed_err_rms", "step_length_mean", "cost_of_transport", "cap_activations"} <= set(w0)
    assert w0["speed_err_mean"] is None and w0["t_fall"] is None and not w0["fell"]
    assert "speed_err_*" in w0["missing"] and "steady window" in w0["missing"]
    # 4 walkers share the program of 3 (padded to 4) and any duration shares it too: loaded, and
    # the first three walkers are bit-for-bit those of the first run
    r2 = run_cli("run", "configs/default.toml", "--walkers", "4", "--duration", "0.3", "--out", str(tmp_path / "again"),
                 "--set", "scenario.steady_start=1")
    assert r2.returncode == 0, r2.stderr
    assert "rollout loaded from the program store" in r2.stdout, r2.stdout[-400:] + r2.stderr[-400:]
    meta2 = _strict_json(tmp_path / "again" / "metrics.json")
    assert meta2["walkers"][:3] == meta["walkers"]


def test_ctrl_c_keeps_the_metrics_so_far(tmp_path):
    """Ctrl-C during the rollout: one line, exit 130, metrics.json of the simulated part."""
    import signal
    import time

    proc = subprocess.Popen([sys.executable, "-m", "mjx_walk", "run", "configs/default.toml", "--walkers", "3",
                             "--duration", "300", "--out", str(tmp_path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    err = []
    t0 = time.time()
    for line in proc.stderr:  # the rollout has begun once its first tenth is reported
        err.append(line)
        if "simulating:" in line or time.time() - t0 > 400:
            break
    assert "simulating:" in err[-1], "".join(err)
    proc.send_signal(signal.SIGINT)
    out, rest = proc.communicate(timeout=120)
    err = "".join(err) + rest
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert "interrupted at" in err
    meta = _strict_json(tmp_path / "metrics.json")
    assert meta["interrupted"] and 30 <= meta["simulated_s"] < 300
    assert len(meta["walkers"]) == 3
    assert all(w["fell"] or w["time"] >= 29.0 for w in meta["walkers"])  # a walker's clock stops at its fall


def test_help_and_version_are_fast():
    """--help and --version import neither JAX nor MuJoCo."""
    code = ("import sys, time; t = time.perf_counter(); from mjx_walk import cli; "
            "rc = [None]\ntry:\n    cli.main(['--help'])\nexcept SystemExit as e:\n    rc[0] = e.code\n"
            "assert 'jax' not in sys.modules and 'mujoco' not in sys.modules, sorted(sys.modules)\n"
            "print(time.perf_counter() - t)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert float(r.stdout.strip().splitlines()[-1]) < 1.0
    v = run_cli("--version")
    assert v.returncode == 0 and v.stdout.startswith("mjx_walk ") and "jax" in v.stdout


def test_xla_gpu_defaults_respect_the_users_flags(monkeypatch):
    """The CLI turns XLA's GPU autotuner off unless XLA_FLAGS already sets its level."""
    from mjx_walk import cli

    monkeypatch.setenv("XLA_FLAGS", "--xla_gpu_triton_gemm_any=true")
    assert cli.xla_gpu_defaults() == "--xla_gpu_triton_gemm_any=true --xla_gpu_autotune_level=0"
    monkeypatch.setenv("XLA_FLAGS", "--xla_gpu_autotune_level=4")
    assert cli.xla_gpu_defaults() == "--xla_gpu_autotune_level=4"
    monkeypatch.delenv("XLA_FLAGS")
    assert cli.xla_gpu_defaults() == "--xla_gpu_autotune_level=0"


def test_summary_table_shows_withheld_metrics_as_a_dash():
    """A diverged walker's withheld metrics (NaN in the rows, null in metrics.json) print as '-'."""
    text = cli.format_table([{"walker": 0, "distance": float("nan"), "t_fall": None}, {"walker": 1, "distance": 1.25}],
                            ["walker", "distance", "t_fall"])
    assert "nan" not in text and text.splitlines()[2].split() == ["0", "-", "-"]
    assert "1.250" in text
