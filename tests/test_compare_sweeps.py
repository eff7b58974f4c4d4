"""scripts/compare_sweeps.py: its curves against the committed rows read straight with pyarrow."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
ROWS = ROOT / "docs" / "results" / "robust_gpu_20261223"


def test_curve_counts_every_walker_as_the_rows_do(load_script, parquet_cols):
    """Share up and worst-step median per slope value equal a direct count over the parquet chunks."""
    d = ROWS / "robust_slope_tuned"
    cols = parquet_cols(d)
    x = np.array(cols["scenario.variation.slope"], float)
    up = ~np.array(cols["fell"], bool) & ~np.array(cols["diverged"], bool)
    name, xs, share, worst, n = load_script("compare_sweeps").one_axis_curve(str(d))
    assert name == "scenario.variation.slope"
    assert list(xs) == sorted(set(x.tolist())) and sum(n) == len(x) == 56
    for xv, s, w in zip(xs, share, worst):
        sel = x == xv
        assert s == pytest.approx(up[sel].mean())
        e = np.array(cols["speed_err_max"], dtype=float)[sel & up]
        if e.size:
            assert w == pytest.approx(100 * np.median(e))
        else:
            assert np.isnan(w)


def test_cli_draws_two_sweeps_and_refuses_a_mismatch(tmp_path):
    """The figure is written for two sweeps of one axis; two different axes are refused by name."""
    out = tmp_path / "c.png"
    ok = subprocess.run([sys.executable, str(ROOT / "scripts" / "compare_sweeps.py"), str(out),
                         f"paper={ROWS / 'robust_slope_paper'}", f"tuned={ROWS / 'robust_slope_tuned'}"],
                        capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    assert out.stat().st_size > 10_000
    bad = subprocess.run([sys.executable, str(ROOT / "scripts" / "compare_sweeps.py"), str(out),
                          f"a={ROWS / 'robust_slope_paper'}", f"b={ROWS / 'robust_leg_mass_paper'}"],
                         capture_output=True, text=True)
    assert bad.returncode != 0 and "scenario.variation.leg_mass_scale" in bad.stderr
