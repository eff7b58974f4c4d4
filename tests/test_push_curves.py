"""scripts/push_curves.py: its survival curves against the committed rows read straight with pyarrow."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
ROWS = ROOT / "docs" / "results" / "pushbar_floor_gpu_20261225"


def test_curves_count_every_walker_as_the_rows_do(load_script, parquet_cols):
    """Share up per direction and impulse (magnitude x 0.1 s) equals a direct count over the parquet
    chunks of the GPU push-phase map, all 1408 walkers; the 12 N·s backward point is 10 of 32 up."""
    d = ROWS / "push_phase_pushbar_floor"
    cols = parquet_cols(d)
    mag = np.array(cols["scenario.push.magnitude"], float)
    ang = np.array(cols["scenario.push.angle"], float)
    up = ~np.array(cols["fell"], bool) & ~np.array(cols["diverged"], bool)
    curves = load_script("push_curves").push_curves(str(d))
    assert sorted(curves) == [0.0, 90.0, 180.0, 270.0]
    total = 0
    for a, (imp, share, n) in curves.items():
        assert list(imp) == pytest.approx(sorted({0.1 * m for m in mag[ang == a]}))
        for i, s, k in zip(imp, share, n):
            sel = (ang == a) & np.isclose(0.1 * mag, i)
            assert k == sel.sum() and s == pytest.approx(up[sel].mean())
            total += k
    assert total == len(mag) == 1408
    imp, share, n = curves[180.0]
    assert share[list(np.round(imp, 6)).index(12.0)] * n[0] == pytest.approx(10)


def test_cli_draws_two_sweeps_and_refuses_a_sweep_without_push_axes(tmp_path):
    """The figure is written for two push sweeps; a sweep without the push axes is refused by name."""
    out = tmp_path / "p.png"
    ok = subprocess.run([sys.executable, str(ROOT / "scripts" / "push_curves.py"), str(out),
                         f"lean={ROWS / 'push_phase_pushbar_lean'}", f"floor={ROWS / 'push_phase_pushbar_floor'}"],
                        capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    assert out.stat().st_size > 10_000 and "backward" in ok.stdout
    bad = subprocess.run([sys.executable, str(ROOT / "scripts" / "push_curves.py"), str(out),
                          f"range={ROWS / 'speed_range_pushbar_floor'}"], capture_output=True, text=True)
    assert bad.returncode != 0 and "scenario.push.magnitude" in bad.stderr
