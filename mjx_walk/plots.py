"""What every PNG of the package shares: a Matplotlib ``Figure`` on the Agg canvas (no pyplot, no
global backend) and NaN-aware means for labels."""

from __future__ import annotations

import numpy as np


def new_figure(w: float, h: float, dpi: int = 110):
    """A figure of ``w`` x ``h`` inches drawn by the Agg canvas (``fig.savefig`` writes the PNG)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def nanmean(x) -> float:
    """Mean of the finite values (NaN when there is none)."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(x.mean()) if x.size else float("nan")


def nanstd(x) -> float:
    """Standard deviation of the finite values (NaN when there is none)."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(x.std()) if x.size else float("nan")
