"""The one plain-text table formatter (run's summary, report's ranking, bench's measurements,
tune's and check's tables)."""

from __future__ import annotations

import math
from typing import Callable, Sequence

Column = str | tuple  # "key", or (key, header), or (key, header, format of one value)


def _cell(v, float_fmt: Callable[[float], str]) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):  # not computed / withheld (JSON null)
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return float_fmt(v)
    return str(v)


def format_table(rows: Sequence[dict], cols: Sequence[Column],
                 float_fmt: Callable[[float], str] = lambda v: f"{v:.4g}",
                 min_width: int = 0, rule: bool = True) -> str:
    """Right-aligned columns, a header line and (``rule``) a dashed line under it (a key a row
    lacks is blank).

    A column is a key, ``(key, header)`` or ``(key, header, fmt)`` with ``fmt(value) -> str``
    for that column; missing, ``None`` and NaN values print as ``-``, booleans as yes/no."""
    spec = [(c, c, None) if isinstance(c, str) else (c[0], c[1], c[2] if len(c) > 2 else None) for c in cols]
    cells = [[("-" if r.get(k) is None else f(r[k])) if f else _cell(r.get(k, ""), float_fmt)
              for k, _, f in spec] for r in rows]
    widths = [max(min_width, len(h), *(len(x[i]) for x in cells)) for i, (_, h, _) in enumerate(spec)]
    line = "  ".join(h.rjust(w) for (_, h, _), w in zip(spec, widths))
    out = [line] + (["-" * len(line)] if rule else [])
    out += ["  ".join(x.rjust(w) for x, w in zip(row, widths)) for row in cells]
    return "\n".join(out)
