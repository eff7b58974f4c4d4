"""scripts/factorial.py: its main effects against the committed rows of the GPU factorial, counted
straight from the parquet chunks with pyarrow."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
ROWS = ROOT / "docs" / "results" / "top_factorial_gpu_20261225" / "top_factorial_pushbar_clear"


def test_main_effects_count_every_walker_as_the_rows_do(load_script, parquet_cols):
    """Each level's walkers, up, within the bar (worst step <= 5 %, RMS <= 1.5 %) and mean RMS
    equal a direct count over the chunks; every level of a two-level factorial holds half."""
    cols = parquet_cols(ROWS)
    n = len(cols["fell"])
    up = ~np.array(cols["fell"], bool) & ~np.array(cols["diverged"], bool)
    e_max = np.array([np.nan if v is None else v for v in cols["speed_err_max"]], float)
    e_rms = np.array([np.nan if v is None else v for v in cols["speed_err_rms"]], float)
    bar = up & (np.nan_to_num(e_max, nan=9.0) <= 0.05) & (np.nan_to_num(e_rms, nan=9.0) <= 0.015)
    eff, names, *_ = load_script("factorial").main_effects(str(ROWS))
    assert len(names) == 7 and n == 512
    for name in names:
        x = np.array(cols[name], float)
        assert sum(r[1] for r in eff[name]) == n
        for value, walkers, n_up, n_bar, rms in eff[name]:
            sel = x == value
            assert walkers == sel.sum() == n // 2
            assert n_up == (sel & up).sum() and n_bar == (sel & bar).sum()
            assert rms == pytest.approx(np.nanmean(e_rms[sel & up]))
    # tighter limits can only keep fewer walkers within the bar
    tight, *_ = load_script("factorial").main_effects(str(ROWS), worst=0.03, rms=0.01)
    for name in names:
        assert all(t[3] <= e[3] for t, e in zip(tight[name], eff[name]))


def test_cli_prints_the_table_and_the_best_points():
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "factorial.py"), str(ROWS), "--top", "3"],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "| controller.step_width | 0.0343068 |" in out.stdout
    assert out.stdout.count("/4  ") == 3


def test_top_points_rank_by_walkers_up_pooled_over_a_named_axis_and_refuse_an_unknown_one():
    """--rank up --over AXIS: the grid points without AXIS, each with its walkers up counted over
    AXIS's values (2 x 2^6 = 128 points of 4 walkers become 64 of 8); an unknown axis is refused."""
    script = str(ROOT / "scripts" / "factorial.py")
    out = subprocess.run([sys.executable, script, str(ROWS), "--top", "64", "--rank", "up",
                          "--over", "controller.swing_min_sweep"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("  ") and "/" in ln]
    assert len(lines) == 64 and all(ln.split()[0] == "8/8" for ln in lines)  # all 512 walkers up
    assert "controller.swing_min_sweep" not in out.stdout.split("most walkers up")[1].splitlines()[0]
    bad = subprocess.run([sys.executable, script, str(ROWS), "--over", "controller.k9"],
                         capture_output=True, text=True)
    assert bad.returncode != 0 and "controller.k9" in bad.stderr
