"""Checks of the command line's inputs at the edge, before any work starts.

Numbers typed on the command line (argparse types: a count, a finite float), files the command
will write (their folder exists and is writable, the name is not a folder), output folders (made
now, not after the simulation; a run's default folder is claimed atomically) and an argparse
parser whose errors are one line. Config keys are checked by :mod:`mjx_walk.configio` and the
dataclasses' ``validate``; this module is for what is not a config key. Nothing here imports JAX.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

from mjx_walk.errors import UserError

# What `mjx-walk run` writes into its folder: an existing folder holding any of these holds the
# results of an earlier run.
RUN_FILES = ("metrics.json", "trajectory.npz")
FIGURE_FORMATS = ("png", "pdf", "svg", "svgz", "jpg", "jpeg", "eps", "ps", "tif", "tiff", "webp")


class InputError(UserError, ValueError):
    """A bad command-line input: the CLI prints it as one line and exits with status 2."""


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (no usage block), exit status 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def count(lo: int = 1, hi: int | None = None):
    """An argparse type: an integer in [lo, hi]."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            v = None
        if v is None or v < lo or (hi is not None and v > hi):
            rng = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
            raise argparse.ArgumentTypeError(f"expected an integer {rng}, got {text!r}")
        return v

    parse.__name__ = "count"
    return parse


def devices(text: str) -> int | str:
    """An argparse type for ``--devices``: ``all`` or an integer >= 1 (checked against the
    devices JAX sees when the engine is built: ``engine.resolve_devices``)."""
    if text.strip().lower() == "all":
        return "all"
    try:
        v = int(text)
    except ValueError:
        v = 0
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1 or 'all', got {text!r}")
    return v


devices.__name__ = "devices"


def finite(lo: float | None = None, hi: float | None = None, lo_open: bool = True):
    """An argparse type: a finite float in (lo, hi] (``lo_open``) or [lo, hi]."""

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            v = math.nan
        low_bad = lo is not None and (v <= lo if lo_open else v < lo)
        if not math.isfinite(v) or low_bad or (hi is not None and v > hi):
            parts = [] if lo is None else [f"{'>' if lo_open else '>='} {lo:g}"]
            parts += [] if hi is None else [f"<= {hi:g}"]
            raise argparse.ArgumentTypeError(
                f"expected a finite number{' ' + ' and '.join(parts) if parts else ''}, got {text!r}")
        return v

    parse.__name__ = "number"
    return parse


def _writable_dir(d: Path) -> bool:
    return d.is_dir() and os.access(d, os.W_OK | os.X_OK)


def _nearest_existing(p: Path) -> Path:
    p = p.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_file_target(path: str, flag: str, make_parent: bool = False,
                      formats: tuple[str, ...] | None = None) -> None:
    """Refuse a file the command will write when it cannot be written: the name is a folder, its
    folder is missing (unless ``make_parent``: then the nearest existing folder must be writable)
    or not writable, or (``formats``) its extension is not one of them."""
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{flag} {path}: is a folder; expected a file name")
    parent = p.absolute().parent
    if make_parent and not parent.exists():
        base = _nearest_existing(parent)
        if not _writable_dir(base):
            raise InputError(f"{flag} {path}: cannot make its folder ({base} is not a writable folder)")
    elif not parent.is_dir():
        raise InputError(f"{flag} {path}: the folder {parent} does not exist (make it first)")
    elif not _writable_dir(parent):
        raise InputError(f"{flag} {path}: the folder {parent} is not writable")
    if p.exists() and not os.access(p, os.W_OK):
        raise InputError(f"{flag} {path}: the file exists and is not writable")
    if formats is not None and p.suffix and p.suffix[1:].lower() not in formats:
        raise InputError(f"{flag} {path}: unknown image format {p.suffix!r}; use one of "
                         + ", ".join("." + f for f in formats))


def make_out_dir(path: str, flag: str = "--out") -> Path:
    """Make folder ``path`` (and its parents) now and check that a file can be written in it."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(f"{flag} {path}: exists and is not a folder; give a folder name")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InputError(f"{flag} {path}: cannot make the folder: {e.strerror or e}") from None
    _probe(p, flag)
    return p


def _probe(p: Path, flag: str) -> None:
    probe = p / f".mjx-walk-probe.{os.getpid()}"
    try:
        with open(probe, "w"):
            pass
        os.unlink(probe)
    except OSError as e:
        raise InputError(f"{flag} {p}: cannot write in the folder: {e.strerror or e}") from None


def earlier_results(p: Path) -> list[str]:
    """The files of an earlier run in folder ``p`` (``RUN_FILES`` present)."""
    return [f for f in RUN_FILES if (p / f).exists()]


def claim_run_dir(out: str | None, force: bool = False, root: str = "runs",
                  stamp: str | None = None) -> Path:
    """The folder a run writes, made before the simulation starts.

    ``out`` given: made if missing; one that holds an earlier run's results is refused unless
    ``force``, which deletes those files (no stale ``trajectory.npz`` beside new metrics).
    ``out`` None: ``root/<timestamp>``, created atomically (``mkdir``), ``-2``, ``-3``, ... added
    when another run took that name in the same second.
    """
    if out is not None:
        p = Path(out)
        old = earlier_results(p) if p.is_dir() else []
        if old and not force:
            raise InputError(f"--out {out}: already holds the results of an earlier run "
                             f"({', '.join(old)}); give a new --out, or --force to replace them")
        p = make_out_dir(out)
        for f in old:
            try:
                os.unlink(p / f)
            except OSError as e:
                raise InputError(f"--out {out}: cannot remove the earlier {f}: {e.strerror or e}") from None
        return p
    base = Path(root)
    try:
        base.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InputError(f"cannot make the runs folder {base}: {e.strerror or e} (give --out)") from None
    stamp = stamp or time.strftime("%Y%m%d-%H%M%S")
    for i in range(1, 10000):
        p = base / (stamp if i == 1 else f"{stamp}-{i}")
        try:
            p.mkdir()
        except FileExistsError:
            continue
        except OSError as e:
            raise InputError(f"cannot make the run folder {p}: {e.strerror or e} (give --out)") from None
        _probe(p, "run folder")
        return p
    raise InputError(f"{base}: 9999 runs named {stamp}-*; give --out")
