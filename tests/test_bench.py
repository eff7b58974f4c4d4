"""``mjx-walk bench`` at a tiny CPU batch reports sane numbers (not a timing assertion)."""

import pytest
import math

from mjx_walk import bench, config


@pytest.mark.slow
def test_bench_tiny_batch_reports_sane_numbers(tmp_path):
    cfg = config.load(None, [])
    rows = bench.run_bench(cfg, None, [], [2], steps=10, repeats=2, cpu_peer=True, stock=False,
                           warm=False)
    (r,) = rows
    for k in ("physics_rate", "walker_rate", "cpu_peer_rate"):
        assert math.isfinite(r[k]) and r[k] > 10.0, (k, r[k])  # walker-steps per second
    assert 0.0 < r["ratio_walker_physics"] < 10.0
    assert r["walker_compile_s"] > 0 and r["physics_compile_s"] > 0
    # XLA compile is part of the user-visible compile time (which adds lowering + first call)
    assert 0 < r["walker_xla_compile_s"] <= r["walker_compile_s"]
    # the state of one walker alone is ~25 KB (qpos/qvel/contacts/...); the program needs more
    assert 1e4 < r["program_bytes_per_walker"] < 1e7
    table = bench.format_rows(rows)
    assert "walker M/s" in table and "\n" in table
    md = bench.markdown_rows(rows, "mjx-walk bench --walkers 2")
    assert md.startswith("| ") and md.count("|") > 10


def test_rows_go_at_the_end_of_the_table():
    from mjx_walk.bench import insert_rows

    doc = "# B\n\n| date | card | x |\n|---|---|---|\n| d1 | c | 1 |\n\ntext after\n"
    out = insert_rows(doc, "| d2 | c | 2 |")
    assert out == "# B\n\n| date | card | x |\n|---|---|---|\n| d1 | c | 1 |\n| d2 | c | 2 |\n\ntext after\n"
    assert insert_rows("no table\n", "| r |") == "no table\n| r |\n"
    assert insert_rows("", "| r |") == "| r |\n"


def test_importing_the_package_starts_no_jax_backend():
    """The warm start's parts (bench.warm_start_seconds) put the backend's start in engine_s, not
    import_s: no module of the package may create a device array at import time."""
    import subprocess
    import sys

    code = ("import jax._src.xla_bridge as xb\n"
            "import mjx_walk.cli, mjx_walk.config, mjx_walk.engine, mjx_walk.sweep, mjx_walk.tune, "
            "mjx_walk.bench, mjx_walk.control.controller\n"
            "print(sorted(getattr(xb, '_backends', {'?': 0})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().splitlines()[-1] == "[]", out.stdout
