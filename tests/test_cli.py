"""Command line: help on every subcommand, bad configs give exit 2 with the key's name."""

import json
import subprocess
import sys

import numpy as np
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


def test_run_writes_metrics(tmp_path):
    r = run_cli("run", "configs/default.toml", "--walkers", "3", "--duration", "0.3", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert "walker" in r.stdout and "fell" in r.stdout
    meta = json.loads((tmp_path / "metrics.json").read_text())
    assert len(meta["walkers"]) == 3
    assert meta["config"]["scenario"]["walkers"] == 3
    assert {"speed_err_rms", "step_length_mean", "cost_of_transport", "cap_activations"} <= set(meta["walkers"][0])
    # the rerun loads the stored programs (mjx_walk.aot) and says so; same results
    r2 = run_cli("run", "configs/default.toml", "--walkers", "3", "--duration", "0.3", "--out", str(tmp_path / "again"))
    assert r2.returncode == 0, r2.stderr
    assert "load+first" in r2.stdout, r2.stdout[-400:]
    meta2 = json.loads((tmp_path / "again" / "metrics.json").read_text())
    np.testing.assert_equal(meta2["walkers"], meta["walkers"])


def test_xla_gpu_defaults_respect_the_users_flags(monkeypatch):
    """The CLI turns XLA's GPU autotuner off unless XLA_FLAGS already sets its level."""
    from mjx_walk import cli

    monkeypatch.setenv("XLA_FLAGS", "--xla_gpu_triton_gemm_any=true")
    assert cli.xla_gpu_defaults() == "--xla_gpu_triton_gemm_any=true --xla_gpu_autotune_level=0"
    monkeypatch.setenv("XLA_FLAGS", "--xla_gpu_autotune_level=4")
    assert cli.xla_gpu_defaults() == "--xla_gpu_autotune_level=4"
    monkeypatch.delenv("XLA_FLAGS")
    assert cli.xla_gpu_defaults() == "--xla_gpu_autotune_level=0"
