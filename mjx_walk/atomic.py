"""Files that are either whole or absent: write to a hidden temp name beside the target, fsync,
rename over it, fsync the folder. A full disk or Ctrl-C leaves the old file whole and no temp file.
"""

from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path
from typing import IO, Any, Callable

import numpy as np


def fsync_dir(d: Path) -> None:
    """Make a rename inside ``d`` durable (best effort: some file systems refuse)."""
    with contextlib.suppress(OSError):
        fd = os.open(d, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def tmp_name(final: Path) -> Path:
    """The temp name beside ``final``. A leading dot: pyarrow.dataset (and pandas) skip it, so a
    half-written file is never read."""
    final = Path(final)
    return final.with_name(f".{final.name}.{os.getpid()}.tmp")


def write_atomic(path: str | os.PathLike, write: Callable[[IO], None], binary: bool = True,
                 before_rename: Callable[[], None] | None = None) -> None:
    """Call ``write(f)`` on a temp file, then rename it to ``path`` (see the module docstring).
    ``before_rename`` runs between the fsync and the rename (a test hook)."""
    path = Path(path)
    tmp = tmp_name(path)
    try:
        with open(tmp, "wb" if binary else "w") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        if before_rename is not None:
            before_rename()
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    fsync_dir(path.parent)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """A text file, atomically."""
    write_atomic(path, lambda f: f.write(text), binary=False)


def write_csv_atomic(path: str | os.PathLike, rows: list[dict]) -> None:
    """Rows of one shape as a CSV file with a header, atomically; NaN is written as an empty field."""
    import csv

    if not rows:
        raise ValueError(f"{path}: no rows to write")

    def write(f):
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows({k: ("" if isinstance(v, float) and v != v else v) for k, v in r.items()} for r in rows)

    write_atomic(path, write, binary=False)


def write_table_atomic(stem: str | os.PathLike, rows: list[dict], markdown: str) -> None:
    """A result table as ``STEM.csv`` (the rows) and ``STEM.md`` (its Markdown), each atomically;
    the folder is made if missing."""
    stem = os.fspath(stem)
    os.makedirs(os.path.dirname(os.path.abspath(stem)) or ".", exist_ok=True)
    write_csv_atomic(stem + ".csv", rows)
    write_text_atomic(stem + ".md", markdown)


def json_safe(v):
    """``v`` with NaN and infinities as ``None`` (standard JSON: null) and numpy scalars as Python."""
    if isinstance(v, dict):
        return {k: json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_safe(x) for x in v]
    if isinstance(v, np.generic) or (isinstance(v, np.ndarray) and v.ndim == 0):
        v = v.item()
    if isinstance(v, float) and (v != v or v in (float("inf"), float("-inf"))):
        return None
    return v


def _json_default(v):
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, (set, tuple)):
        return list(v)
    return repr(v)


def write_json_atomic(path: str | os.PathLike, obj: Any) -> None:
    """Standard JSON (null for NaN), atomically."""
    write_atomic(path, lambda f: json.dump(json_safe(obj), f, indent=1, allow_nan=False,
                                           default=_json_default), binary=False)
