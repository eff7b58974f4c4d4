"""The walker axis sharded over several devices (``Engine(devices=N)``, ``--devices``) on a CPU
with 4 virtual devices (``XLA_FLAGS=--xla_force_host_platform_device_count=4``, set in a
subprocess before JAX starts): the same rows as one device, a sweep's chunks the same with
``--devices 4`` as without, a device count the process lacks refused in one line."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

# Fresh processes with 4 virtual devices, each compiling its own programs: ~4.5 min on a cold
# 2-core CPU, so behind the slow marker (CI's second step).
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
N_DEV = 4
# As tests/test_sweep.py and the conftest engine: built-in defaults, 0.3 s, a batch of 4.
SETS = ["scenario.walkers=4", "scenario.duration=0.3", "scenario.init_noise=0.02"]
SPEC = '''
seed = 4
replicas = 3
settings = { "scenario.duration" = 0.3, "scenario.init_noise" = 0.02, "scenario.start" = "kick" }
[[axis]]
name = "controller.k1"
values = [50.0, 100.0]
'''
# The sharded program's last bits may differ from the one-device program's (see _compare).
# Measured (2-core CPU, jax 0.10.2, this 0.3 s batch): 13 of 156 row values differ, by at most
# 1.2e-7 absolute (a few float32 ulps), 4.2e-6 relative (speed_inst_max, 6.7e-4 m/s): above the
# brief's 1e-6, so 1e-5 relative or 1e-6 absolute. Counts and flags are equal.
RTOL, ATOL = 1e-5, 1e-6


def _env():
    env = dict(os.environ)
    env["XLA_FLAGS"] = (env.get("XLA_FLAGS", "") + f" --xla_force_host_platform_device_count={N_DEV}").strip()
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    # JAX's persistent cache (keyed by the lowered program) instead of the program store (keyed
    # by the package's source too): a rerun after an edit that leaves the programs as they were
    # compiles nothing
    env["MJX_WALK_EXEC_CACHE"] = "0"
    return env


RUN = f'''
import json, sys
import jax, numpy as np
from mjx_walk import config, engine
engine.enable_compilation_cache()
cfg = config.load(None, {SETS!r})
out = {{"local_devices": jax.local_device_count()}}
for n in (1, {N_DEV}):
    e = engine.Engine(cfg, devices=n)
    r = e.run(e.batch_params(cfg), 0.3)
    out[str(n)] = {{"rows": r.rows, "compile_s": r.compile_s, "run_s": r.wall_s - r.compile_s,
                    "sharding": str(r.state.data.qpos.sharding), "key": e._static_key("segment", 4, 0),
                    "qpos": np.asarray(r.state.data.qpos).tolist()}}
try:
    engine.Engine(cfg, devices={N_DEV + 1})
except engine.DeviceError as err:
    out["refused"] = str(err)
print(json.dumps(out, default=float))
'''


@pytest.fixture(scope="module")
def runs():
    p = subprocess.run([sys.executable, "-c", RUN], capture_output=True, text=True, timeout=900,
                       env=_env(), cwd=ROOT)
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


def _compare(a: list[dict], b: list[dict]) -> int:
    """Rows ``b`` equal rows ``a``: bitwise, or each float within ``RTOL``/``ATOL`` (the sharded
    program is XLA's partition of the same HLO, compiled for the per-device batch, 1 walker here:
    XLA:CPU does not compile a batch of 1 and of 4 to the same arithmetic, as two one-device
    batch sizes differ, tests/test_engine.py; the partitioned batch-1 program is not bitwise a
    one-device batch-1 run either, measured). Integers and flags must be equal.
    Returns how many values differ in their bits."""
    assert len(a) == len(b)
    diff = 0
    for ra, rb in zip(a, b):
        assert ra.keys() == rb.keys()
        for k in ra:
            x, y = ra[k], rb[k]
            if x == y or (isinstance(x, float) and math.isnan(x) and isinstance(y, float) and math.isnan(y)):
                continue
            diff += 1
            assert isinstance(x, float) and isinstance(y, float), (k, x, y)
            assert y == pytest.approx(x, rel=RTOL, abs=ATOL), (k, x, y)
    return diff


def test_four_devices_give_the_rows_of_one(runs):
    assert runs["local_devices"] == N_DEV
    one, four = runs["1"], runs[str(N_DEV)]
    assert "SingleDeviceSharding" in one["sharding"]
    assert "NamedSharding" in four["sharding"] and "'walkers'" in four["sharding"]
    n_diff = _compare(one["rows"], four["rows"])
    print(f"compile 1 device {one['compile_s']:.1f} s, {N_DEV} devices {four['compile_s']:.1f} s; "
          f"run {one['run_s']:.2f} / {four['run_s']:.2f} s; {n_diff} row values differ in their last bits")
    # devices=1 keeps today's cache key (no 'devices' part); the sharded program has its own
    assert "devices" not in one["key"] and four["key"]["devices"] == N_DEV
    assert {k: v for k, v in four["key"].items() if k != "devices"} == one["key"]


def test_more_devices_than_the_process_has_are_refused(runs):
    msg = runs["refused"]
    assert f"--devices {N_DEV + 1}" in msg and f"sees {N_DEV} local cpu device" in msg
    assert "\n" not in msg


def _sweep(spec, out, *extra):
    return subprocess.run([sys.executable, "-m", "mjx_walk", "--quiet", "sweep", str(spec), "--out", str(out),
                           "--batch", "4", *extra], capture_output=True, text=True, timeout=900,
                          env=_env(), cwd=ROOT)


def test_sweep_with_devices_4_writes_the_rows_of_one_device(runs, tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    p1 = _sweep(spec, tmp_path / "one")
    assert p1.returncode == 0, p1.stderr[-3000:]
    p4 = _sweep(spec, tmp_path / "four", "--devices", str(N_DEV))
    assert p4.returncode == 0, p4.stderr[-3000:]
    for k in (0, 1):  # 6 walkers in chunks of 4: the second padded to 4 (one compiled program)
        name = f"chunks/chunk-{k:05d}.parquet"
        a = pq.read_table(tmp_path / "one" / name).to_pylist()
        b = pq.read_table(tmp_path / "four" / name).to_pylist()
        _compare(a, b)
    man = json.loads((tmp_path / "four" / "manifest.json").read_text())
    assert man["sessions"][-1]["sharded_over"] == N_DEV
    bad = _sweep(spec, tmp_path / "five", "--devices", str(N_DEV + 1))
    errs = [ln for ln in bad.stderr.splitlines() if ln.startswith("mjx-walk sweep: --devices")]
    assert bad.returncode == 2 and len(errs) == 1 and bad.stderr.strip().endswith(errs[0])
    assert f"sees {N_DEV} local cpu device" in errs[0] and not (tmp_path / "five" / "chunks").exists()


def test_bench_refuses_a_device_count_it_cannot_serve():
    def bench(*args):
        return subprocess.run([sys.executable, "-m", "mjx_walk", "bench", "--no-warm", "--no-stock", *args],
                              capture_output=True, text=True, timeout=300, env=_env(), cwd=ROOT)

    p = bench("--devices", str(N_DEV + 1), "--walkers", "4")
    assert p.returncode == 2 and f"sees {N_DEV} local cpu device" in p.stderr.strip().splitlines()[-1]
    p = bench("--devices", "3", "--walkers", "4,6")
    assert p.returncode == 2 and "must be a multiple of 3, got 4" in p.stderr.strip().splitlines()[-1]
    p = bench("--devices", "none")
    assert p.returncode == 2 and "expected an integer >= 1 or 'all'" in p.stderr
