"""What the PNGs share (mjx_walk.plots): NaN-aware statistics against numpy, an Agg figure."""

import numpy as np

from mjx_walk import plots


def test_nan_aware_mean_and_std_against_numpy():
    rng = np.random.default_rng(0)
    x = rng.normal(size=50)
    x[[3, 7, 11]] = [np.nan, np.inf, -np.inf]
    finite = x[np.isfinite(x)]
    assert plots.nanmean(x) == float(np.mean(finite))
    assert plots.nanstd(x) == float(np.std(finite))
    assert np.isnan(plots.nanmean([np.nan])) and np.isnan(plots.nanstd([]))


def test_new_figure_writes_a_png_without_pyplot(tmp_path):
    import sys

    fig = plots.new_figure(2, 1.5, dpi=50)
    fig.subplots().plot([0, 1], [1, 0])
    fig.savefig(tmp_path / "f.png")
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert fig.get_size_inches().tolist() == [2.0, 1.5]
    assert "matplotlib.pyplot" not in sys.modules
