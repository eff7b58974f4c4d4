"""Parameter sweeps: a TOML spec expands to walkers; chunks of walkers run through one compiled
rollout; one Parquet row per walker; a manifest; resumable.

Spec (``sweeps/*.toml``)::

    base = "../configs/default.toml"   # relative to the spec file; omitted: built-in defaults
    seed = 1                           # seeds the random draws (uniform, loguniform)
    replicas = 2                       # walkers per grid point, seeds base seed + walker index
    batch = 256                        # default chunk size (--batch overrides)
    [settings]                         # applied to the base before the axes (as --set)
    "scenario.duration" = 2.0
    [[axis]]
    name = "controller.k1"
    values = [50.0, 100.0]             # or linspace / logspace / uniform / loguniform = [lo, hi, n]

``seed``, ``replicas``, ``batch``, ``name`` and ``description`` may also sit in a ``[sweep]`` table.
The grid is the product of the axes (first axis slowest); replicas are innermost:
walker = point * replicas + replica, seed = scenario.seed + walker.

Axis names are dotted config names of per-walker data (``controller.*``, ``scenario.init_speed``,
``scenario.init_noise``, ``scenario.steady_start``, ``scenario.speed_profile``,
``scenario.push.*``) plus three derived names: ``scenario.target_speed`` (constant profile
[[0, v]]), ``scenario.push.magnitude`` (N) and ``scenario.push.angle`` (degrees from forward +Y
toward the robot's right +X; force_x = m sin a, force_y = m cos a).
"""

from __future__ import annotations

import contextlib
import dataclasses
import difflib
import hashlib
import itertools
import json
import math
import os
import re
import sys
import time
import tomllib
from pathlib import Path
from typing import Any, Callable

import numpy as np

from mjx_walk import configio
from mjx_walk.atomic import fsync_dir, json_safe, tmp_name, write_atomic, write_json_atomic  # noqa: F401  (re-exported)
from mjx_walk.errors import UserError, did_you_mean
from mjx_walk.provenance import git_revision, versions  # noqa: F401  (re-exported)
from mjx_walk.config import SEED_MAX, Config

FORMAT = "mjx_walk.sweep/1"
DEFAULT_BATCH = 256
# Walkers of one sweep (points x replicas), counted before the grid is expanded: a spec whose
# product explodes is refused at once. Expanding costs ~0.1 ms a point on a 2-core CPU.
MAX_SWEEP_WALKERS = 2 ** 20
COMMIT_DELAY_ENV = "MJX_WALK_SWEEP_COMMIT_DELAY"  # test hook: pause (s) between temp write and rename

PSEUDO = {
    "scenario.target_speed": "constant target speed v (speed_profile = [[0, v]]), m/s",
    "scenario.push.magnitude": "push force magnitude, N (direction from scenario.push.angle)",
    "scenario.push.angle": "push direction, degrees from forward (+Y) toward the robot's right (+X)",
}
# Whole-sweep settings: one value per compiled rollout, not per-walker data.
_NOT_AXES = {
    "scenario.duration": "one duration per sweep (a rollout's length); set it in [settings]",
    "scenario.walkers": "the sweep decides the walker count (axes x replicas)",
    "scenario.seed": "seeds come from replicas (seed = scenario.seed + walker index); use replicas",
}
_GENERATORS = ("values", "linspace", "logspace", "uniform", "loguniform")
_TOP_KEYS = ("base", "name", "description", "seed", "replicas", "batch", "settings", "axis", "sweep")
_SWEEP_KEYS = ("name", "description", "seed", "replicas", "batch")


class SpecError(UserError, ValueError):
    """A sweep spec that cannot run (message names the key or axis)."""


class SweepError(UserError, RuntimeError):
    """A sweep that refuses to run into its output directory (changed spec, lock, ...)."""


# --------------------------------------------------------------------------- spec


@dataclasses.dataclass(frozen=True)
class Axis:
    """One swept parameter and its values (already validated against the base config)."""

    name: str
    kind: str  # one of _GENERATORS
    args: Any  # the spec's list ([lo, hi, n] or the explicit values)
    values: tuple

    def to_dict(self) -> dict:
        return {"name": self.name, "kind": self.kind, "args": _plain(self.args),
                "values": _plain(list(self.values))}


@dataclasses.dataclass(frozen=True)
class Walker:
    """One walker of a sweep."""

    index: int
    point: int
    replica: int
    seed: int


@dataclasses.dataclass
class Spec:
    """A parsed, validated sweep."""

    path: str | None
    text: str
    base_path: str | None
    settings: dict
    base: Config  # base config with settings applied
    axes: list[Axis]
    replicas: int
    seed: int
    batch: int | None
    name: str
    description: str
    points: list[tuple]  # axis values per grid point
    point_cfgs: list[Config]

    @property
    def axis_names(self) -> list[str]:
        return [a.name for a in self.axes]

    @property
    def n_walkers(self) -> int:
        return len(self.points) * self.replicas

    @property
    def duration(self) -> float:
        return self.base.scenario.duration

    def walker(self, i: int) -> Walker:
        """Walker ``i`` (point-major, replica innermost)."""
        if not 0 <= i < self.n_walkers:
            raise IndexError(i)
        p, r = divmod(i, self.replicas)
        return Walker(index=i, point=p, replica=r, seed=self.point_cfgs[p].scenario.walker_seed(i))

    def walkers(self) -> list[Walker]:
        return [self.walker(i) for i in range(self.n_walkers)]

    def walker_config(self, i: int) -> Config:
        """The config of walker ``i`` (its point's config; the seed offset is the walker index)."""
        return self.point_cfgs[self.walker(i).point]

    def walker_values(self, i: int) -> dict:
        """Swept values of walker ``i`` by dotted name."""
        return dict(zip(self.axis_names, self.points[self.walker(i).point]))

    def digest(self) -> str:
        """Hash of the expanded walker list and the base config (identifies a sweep's rows)."""
        h = hashlib.sha256()
        head = {"format": FORMAT, "base": configio.to_dict(self.base), "axes": self.axis_names}
        h.update(json.dumps(head, sort_keys=True, default=repr).encode())
        for w in self.walkers():
            vals = _plain(list(self.points[w.point]))
            h.update(json.dumps([w.index, w.point, w.replica, w.seed, vals], default=repr).encode())
        return h.hexdigest()

    def to_dict(self) -> dict:
        return {"path": self.path, "base": self.base_path, "name": self.name,
                "description": self.description, "seed": self.seed, "replicas": self.replicas,
                "batch": self.batch, "settings": _plain(self.settings),
                "axes": [a.to_dict() for a in self.axes], "points": len(self.points),
                "walkers": self.n_walkers}


def _plain(v):
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, np.generic):
        return v.item()
    return v


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        full = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict):
            out.update(_flatten(v, full))
        else:
            out[full] = v
    return out


def _suggest(name: str) -> str:
    names = configio.field_names(Config) + list(PSEUDO)
    hint = did_you_mean(name, names)
    if not hint:  # a close leaf name anywhere (e.g. "k_1" -> controller.k1)
        leaf = name.rsplit(".", 1)[-1]
        by_leaf = {n.rsplit(".", 1)[-1]: n for n in reversed(names)}
        m = difflib.get_close_matches(leaf, list(by_leaf), n=1, cutoff=0.6)
        hint = f" (did you mean {by_leaf[m[0]]!r}?)" if m else ""
    return hint


def check_axis_name(name: Any, where: str) -> str:
    """Refuse names that are not per-walker parameters (with the reason or a suggestion)."""
    if not isinstance(name, str) or not name:
        raise SpecError(f"{where}: 'name' must be a non-empty dotted parameter name, got {name!r}")
    if name in PSEUDO:
        return name
    top = name.split(".", 1)[0]
    if top in ("robot", "sim"):
        raise SpecError(
            f"{where} {name!r}: {top}.* parameters change the compiled model; they are not "
            f"per-walker data in this engine (one Engine compiles one robot/physics). Set {name} "
            f"in [settings] and run one sweep per value")
    if top == "output":
        raise SpecError(f"{where} {name!r}: output.* settings are not swept (sweeps record no "
                        f"trajectories)")
    if name in _NOT_AXES:
        raise SpecError(f"{where} {name!r}: not a sweep axis: {_NOT_AXES[name]}")
    leaves = configio.field_names(Config)
    if name not in leaves:
        if any(n.startswith(name + ".") for n in leaves):
            example = next(n for n in leaves if n.startswith(name + "."))
            raise SpecError(f"{where} {name!r} is a table; sweep a leaf such as {example!r}")
        raise SpecError(f"{where}: unknown parameter {name!r}{_suggest(name)}")
    return name


def apply_values(cfg: Config, assignments: dict) -> Config:
    """``cfg`` with dotted-name values set (derived names included); re-validated."""
    cfg0 = cfg
    derived, plain = {}, {}
    for name, value in assignments.items():
        if name == "scenario.target_speed":
            plain["scenario.speed_profile"] = [[0.0, value]]
        elif name in ("scenario.push.magnitude", "scenario.push.angle"):
            derived[name] = value
        else:
            plain[name] = value
    try:
        for name, value in plain.items():
            cfg = configio.replace_path(cfg, name, value)
    except configio.ConfigError:
        if len(plain) < 2:
            raise
        # One at a time, a value may be refused that the set as a whole allows (f_liftoff 40 N
        # before f_contact 50 N): set them all, then validate once.
        data = configio.to_dict(cfg0)
        for name, value in plain.items():
            node = data
            *parents, leaf = name.split(".")
            for part in parents:
                node = node[part]
            node[leaf] = value
        cfg = configio.from_dict(type(cfg0), data)
    if derived:
        fx, fy = cfg.scenario.push.force_x, cfg.scenario.push.force_y
        mag = derived.get("scenario.push.magnitude", math.hypot(fx, fy))
        ang = derived.get("scenario.push.angle", math.degrees(math.atan2(fx, fy)))
        if not isinstance(mag, (int, float)) or isinstance(mag, bool) or mag < 0:
            raise configio.ConfigError(f"scenario.push.magnitude must be a number >= 0, got {mag!r}")
        if not isinstance(ang, (int, float)) or isinstance(ang, bool) or not math.isfinite(ang):
            raise configio.ConfigError(f"scenario.push.angle must be a finite number, got {ang!r}")
        a = math.radians(ang)
        cfg = configio.replace_path(cfg, "scenario.push.force_x", round(mag * math.sin(a), 9))
        cfg = configio.replace_path(cfg, "scenario.push.force_y", round(mag * math.cos(a), 9))
    return cfg


def canonical_value(cfg: Config, name: str, value: Any) -> Any:
    """The value as the config holds it (e.g. int 50 -> 50.0 for a float field)."""
    if name in PSEUDO:
        return float(value)
    v = configio.get_path(cfg, name)
    return v


def _range(where: str, kind: str, args: Any) -> tuple[float, float, int]:
    if not (isinstance(args, list) and len(args) == 3):
        raise SpecError(f"{where}: {kind} must be [lo, hi, n], got {args!r}")
    lo, hi, n = args
    for v, what in ((lo, "lo"), (hi, "hi")):
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
            raise SpecError(f"{where}: {kind} {what} must be a finite number, got {v!r}")
    if not isinstance(n, int) or isinstance(n, bool):
        raise SpecError(f"{where}: {kind} n must be an integer count, got {n!r}")
    if n < 1:
        raise SpecError(f"{where}: {kind} n must be >= 1, got {n}")
    if n > MAX_SWEEP_WALKERS:
        raise SpecError(f"{where}: {kind} n must be <= {MAX_SWEEP_WALKERS} (the walkers of a "
                        f"whole sweep), got {n}")
    if lo > hi:
        raise SpecError(f"{where}: {kind} lo ({lo}) > hi ({hi})")
    if n > 1 and lo == hi:
        raise SpecError(f"{where}: {kind} lo == hi ({lo}) with n = {n} gives {n} equal values")
    if kind in ("logspace", "loguniform") and lo <= 0:
        raise SpecError(f"{where}: {kind} needs lo > 0 (lo and hi are values, not exponents), "
                        f"got lo = {lo}")
    return float(lo), float(hi), n


def _axis_size(where: str, kind: str, args: Any) -> int:
    """How many values an axis will have, without making them."""
    if kind == "values":
        if not isinstance(args, list):
            raise SpecError(f"{where}: values must be a list, got {args!r}")
        return len(args)
    return _range(where, kind, args)[2]


def _axis_values(where: str, kind: str, args: Any, rng: np.random.Generator) -> list:
    if kind == "values":
        if not isinstance(args, list):
            raise SpecError(f"{where}: values must be a list, got {args!r}")
        if not args:
            raise SpecError(f"{where}: values is empty (an axis needs at least one value)")
        return list(args)
    lo, hi, n = _range(where, kind, args)
    if kind in ("linspace", "logspace"):  # 12 significant digits: 0.6, not 0.6000000000000001
        v = np.linspace(lo, hi, n) if kind == "linspace" else np.geomspace(lo, hi, n)
        return [float(f"{x:.12g}") for x in v]
    if kind == "uniform":
        v = rng.uniform(lo, hi, n)
    else:
        v = np.exp(rng.uniform(math.log(lo), math.log(hi), n))
    return [float(x) for x in v]


def _int_key(d: dict, key: str, where: str, lo: int) -> int | None:
    if key not in d:
        return None
    v = d[key]
    if not isinstance(v, int) or isinstance(v, bool) or v < lo:
        raise SpecError(f"{where}{key} must be an integer >= {lo}, got {v!r}")
    return v


def _hashable(v):
    """A sweep value as a dictionary key (lists, e.g. speed profiles, as tuples)."""
    return tuple(_hashable(x) for x in v) if isinstance(v, (list, tuple)) else v


VARIATION = "scenario.variation."  # per-walker robot/ground changes: need sim.variations


def uses_variations(names) -> bool:
    """Whether any of these dotted names is a ``scenario.variation`` setting."""
    return any(isinstance(n, str) and n.startswith(VARIATION) for n in names)


def spec_header(raw: dict, opts: dict, path: str | None, default_name: str, error: type):
    """A spec's name, description, base config path and [settings] table, type-checked (raises
    ``error``); shared by sweep and tune specs."""
    title = opts.get("name", Path(path).stem if path else default_name)
    description = opts.get("description", "")
    if not isinstance(title, str) or not isinstance(description, str):
        raise error("name and description must be strings")
    base_path = raw.get("base")
    if base_path is not None and not isinstance(base_path, str):
        raise error(f"base must be a path string, got {base_path!r}")
    settings = raw.get("settings", {})
    if not isinstance(settings, dict):
        raise error("[settings] must be a table")
    return title, description, base_path, settings


def load_base(base_path: str | None, settings: dict, base_dir=None, variations: bool = False) -> Config:
    """A spec's base config with its ``[settings]`` (dotted names, derived ones included) and no
    recording; ``variations`` (or a ``scenario.variation`` setting) turns ``sim.variations`` on.
    Raises :class:`SpecError` naming the base and the setting."""
    settings = _flatten(settings)
    if (variations or uses_variations(settings)) and "sim.variations" not in settings:
        settings = {"sim.variations": True, **settings}
    real = {k: v for k, v in settings.items() if k not in PSEUDO}
    derived = {k: v for k, v in settings.items() if k in PSEUDO}
    try:
        base = configio.load_config(Config, base_path, base_dir=base_dir, values=real)
        if derived:
            base = apply_values(base, derived)
    except configio.ConfigError as e:
        what = f"base config {base_path!r}" if base_path else "base config"
        raise SpecError(f"{what} with [settings]: {e}") from None
    return configio.replace_path(base, "output.record", 0)


def parse_spec(text: str, base_dir: str | os.PathLike | None = None, path: str | None = None,
               base: str | None = None) -> Spec:
    """Parse and validate a sweep spec (raises :class:`SpecError`). ``base``: a config path that
    replaces the spec's ``base`` (absolute, or relative to the working directory)."""
    where0 = path or "spec"
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"{where0}: invalid TOML: {e}") from None
    if "tune" in raw and "gain" in raw:
        raise SpecError(f"{where0}: a tune spec ([tune], [[gain]]); run it with mjx-walk tune")
    for k in raw:
        if k not in _TOP_KEYS:
            raise SpecError(f"{where0}: unknown top-level key {k!r}{did_you_mean(k, _TOP_KEYS)}; expected one of "
                            + ", ".join(_TOP_KEYS))
    sw = raw.get("sweep", {})
    if not isinstance(sw, dict):
        raise SpecError(f"{where0}: [sweep] must be a table")
    for k in sw:
        if k not in _SWEEP_KEYS:
            raise SpecError(f"{where0}: unknown key 'sweep.{k}'; expected one of " + ", ".join(_SWEEP_KEYS))
        if k in raw:
            raise SpecError(f"{where0}: {k!r} given both at top level and in [sweep]")
    opts = {**{k: raw[k] for k in _SWEEP_KEYS if k in raw}, **sw}
    replicas = _int_key(opts, "replicas", "", 1) or 1
    batch = _int_key(opts, "batch", "", 1)
    seed = opts.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise SpecError(f"seed must be an integer >= 0, got {seed!r}")
    title, description, base_path, settings = spec_header(raw, opts, path, "sweep", SpecError)
    if base is not None:  # --base: the same sweep around another config
        base_path, base_dir = str(Path(base).resolve()), None
    # Axes: each value validated alone against the base (names the axis), then the grid.
    axes_raw = raw.get("axis", [])
    if isinstance(axes_raw, dict):
        axes_raw = [axes_raw]
    if not isinstance(axes_raw, list):
        raise SpecError("axis must be an array of tables ([[axis]])")
    base = load_base(base_path, settings, base_dir, variations=uses_variations(
        ax.get("name") for ax in axes_raw if isinstance(ax, dict)))
    # First the axes' names, kinds and sizes: the sweep's size is known before any value is made.
    heads: list[tuple[str, str, str, dict]] = []
    for i, ax in enumerate(axes_raw):
        where = f"axis {i + 1}"
        if not isinstance(ax, dict):
            raise SpecError(f"{where}: expected a table with name and values")
        name = check_axis_name(ax.get("name"), where)
        where = f"axis {name!r}"
        for k in ax:
            if k != "name" and k not in _GENERATORS:
                raise SpecError(f"{where}: unknown key {k!r}{did_you_mean(k, _GENERATORS)}; expected name and one of "
                                + ", ".join(_GENERATORS))
        if name in [h[0] for h in heads]:
            raise SpecError(f"{where}: the same parameter is swept twice")
        kinds = [k for k in _GENERATORS if k in ax]
        if len(kinds) != 1:
            raise SpecError(f"{where}: give exactly one of {', '.join(_GENERATORS)}"
                            + (f" (got {', '.join(kinds)})" if kinds else ""))
        heads.append((name, where, kinds[0], ax))
    sizes = [_axis_size(where, kind, ax[kind]) for _, where, kind, ax in heads]
    n_total = math.prod(sizes) * replicas
    if n_total > MAX_SWEEP_WALKERS:
        shape = " x ".join(str(n) for n in sizes) + (f" points x {replicas} replicas" if replicas > 1 else " points")
        raise SpecError(f"{where0}: {n_total:.4g} walkers ({shape}); a sweep runs at most "
                        f"{MAX_SWEEP_WALKERS} (split it into several sweeps)")
    first_seed = base.scenario.seed
    if first_seed + n_total - 1 > SEED_MAX:
        raise SpecError(f"{where0}: the walkers' seeds scenario.seed + walker index reach "
                        f"{first_seed + n_total - 1}; seeds are uint32 (<= {SEED_MAX}): lower "
                        f"scenario.seed")
    rng = np.random.default_rng(seed)
    axes: list[Axis] = []
    # A value refused alone against the base may be valid beside the other axes' values (f_liftoff
    # 40 N with f_contact 50 N swept too): it is kept and judged in the grid below, where a point
    # holding it that is still refused names its axis as before.
    refused_alone: dict[tuple[str, object], str] = {}
    for name, where, kind, ax in heads:
        vals = _axis_values(where, kind, ax[kind], rng)
        canon = []
        for v in vals:
            try:
                c = apply_values(base, {name: v})
            except configio.ConfigError as e:
                if len(heads) == 1:
                    raise SpecError(f"{where}: value {v!r} refused: {e}") from None
                refused_alone[(name, _hashable(v))] = f"{where}: value {v!r} refused: {e}"
                canon.append(v)
                continue
            canon.append(canonical_value(c, name, v))
        axes.append(Axis(name=name, kind=kind, args=ax[kind], values=tuple(canon)))
    names = [a.name for a in axes]
    if "scenario.target_speed" in names and "scenario.speed_profile" in names:
        raise SpecError("axes 'scenario.target_speed' and 'scenario.speed_profile' both set the "
                        "speed profile; keep one")
    polar = {"scenario.push.magnitude", "scenario.push.angle"} & set(names)
    cart = {"scenario.push.force_x", "scenario.push.force_y"} & set(names)
    if polar and cart:
        raise SpecError(f"axes {sorted(polar)} and {sorted(cart)} both set the push force; use "
                        "magnitude/angle or force_x/force_y")

    points = list(itertools.product(*[a.values for a in axes]))
    point_cfgs = []
    for pt in points:
        try:
            point_cfgs.append(apply_values(base, dict(zip(names, pt))))
        except configio.ConfigError as e:
            alone = [refused_alone[(n, _hashable(v))] for n, v in zip(names, pt) if (n, _hashable(v)) in refused_alone]
            if alone:
                raise SpecError(alone[0]) from None
            combo = ", ".join(f"{n}={v!r}" for n, v in zip(names, pt))
            raise SpecError(f"axes {names}: the combination {combo} is refused: {e}") from None
    return Spec(path=path, text=text, base_path=base_path, settings=settings, base=base, axes=axes,
                replicas=replicas, seed=seed, batch=batch, name=title, description=description,
                points=points, point_cfgs=point_cfgs)


def load_spec(path: str | os.PathLike, base: str | None = None) -> Spec:
    """Read a spec file; its ``base`` is relative to the spec file's folder (``base``: another
    config instead, see :func:`parse_spec`)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as e:
        raise SpecError(f"cannot read sweep spec {str(p)!r}: {e.strerror or e}") from None
    except UnicodeDecodeError as e:
        raise SpecError(f"{p}: not UTF-8 text (byte {e.start}); a sweep spec is TOML, which is "
                        "UTF-8 (binary file, or saved as UTF-16?)") from None
    return parse_spec(text, base_dir=p.parent, path=str(p), base=base)


# --------------------------------------------------------------------------- files


_fsync_dir, _tmp_name = fsync_dir, tmp_name  # (older names, used by tests)


def chunk_path(out: Path, k: int) -> Path:
    return Path(out) / "chunks" / f"chunk-{k:05d}.parquet"


def write_parquet_atomic(table, final: Path) -> None:
    """Write a table under ``final`` so that no partial file ever carries the final name."""
    import pyarrow.parquet as pq

    def pause():
        delay = float(os.environ.get(COMMIT_DELAY_ENV, "0") or 0)
        if delay > 0:
            time.sleep(delay)

    write_atomic(final, lambda f: pq.write_table(table, f), before_rename=pause)


def _arrow_type(values):
    import pyarrow as pa

    vs = list(values)
    if vs and all(isinstance(v, bool) for v in vs):
        return pa.bool_(), vs
    if vs and all(isinstance(v, int) and not isinstance(v, bool) for v in vs):
        return pa.int64(), vs
    if vs and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vs):
        return pa.float64(), [float(v) for v in vs]
    if vs and all(isinstance(v, str) for v in vs):
        return pa.string(), vs
    return pa.string(), [json.dumps(_plain(v)) for v in vs]  # e.g. a speed profile


def axis_columns(spec: Spec) -> dict:
    """Arrow type and stored value of each axis, by name (fixed for the whole sweep)."""
    out = {}
    for a in spec.axes:
        typ, stored = _arrow_type(a.values)
        out[a.name] = (typ, dict(zip(range(len(a.values)), stored)))
    return out


def rows_table(spec: Spec, walkers: list[Walker], rows: list[dict], chunk: int):
    """One Arrow table of walker rows: ids, swept values, metrics."""
    import pyarrow as pa

    cols: dict[str, Any] = {}
    fields = []
    ids = {"walker": [w.index for w in walkers], "point": [w.point for w in walkers],
           "replica": [w.replica for w in walkers], "seed": [w.seed for w in walkers],
           "chunk": [chunk] * len(walkers)}
    for key, vals in ids.items():
        cols[key] = vals
        fields.append(pa.field(key, pa.int64()))
    acols = axis_columns(spec)
    for j, a in enumerate(spec.axes):
        typ, stored = acols[a.name]
        idx = [a.values.index(spec.points[w.point][j]) for w in walkers]
        cols[a.name] = [stored[i] for i in idx]
        fields.append(pa.field(a.name, typ))
    metric_keys = [k for k in rows[0] if k != "walker"]
    for k in metric_keys:
        if k in cols:
            raise SweepError(f"metric {k!r} collides with a column name")
        v0 = rows[0][k]
        typ = (pa.bool_() if isinstance(v0, bool) else pa.int64() if isinstance(v0, int)
               else pa.string() if isinstance(v0, str) else pa.float64())
        # a metric that could not be computed (NaN) or does not apply (None) is a null
        cols[k] = [None if v is None or (isinstance(v, float) and v != v) else v
                   for v in (r[k] for r in rows)]
        fields.append(pa.field(k, typ))
    schema = pa.schema(fields)
    return pa.Table.from_pydict(cols, schema=schema)


def _chunk_files(d: Path) -> list[Path]:
    """The Parquet files of a chunks folder: the sweep's own names first (chunk-NNNNN.parquet,
    in order), then any other (a copy, a foreign file), so that a copy never hides the original.
    Hidden names (a chunk being written) are not rows."""
    files = [f for f in d.glob("*.parquet") if not f.name.startswith((".", "_"))]
    own = re.compile(r"chunk-\d{5}\.parquet")
    return sorted(files, key=lambda f: (own.fullmatch(f.name) is None, f.name))


def _ids_text(ids: list[int]) -> str:
    return f"{ids[0]}" if len(ids) == 1 else f"{min(ids)}-{max(ids)} ({len(ids)})"


def read_rows(out_dir: str | os.PathLike, skipped: list | None = None, chunks_dir: str = "chunks"):
    """All finished rows of a sweep directory as one Arrow table (sorted by walker).

    A chunk file that cannot be read (truncated, not Parquet), holds other columns than the first
    good chunk, or repeats walkers already read (a stray copy) is left out; ``skipped`` (a list)
    receives ``(path, reason)`` for each one.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    d = Path(out_dir) / chunks_dir
    files = _chunk_files(d) if d.is_dir() else []
    if not files:
        raise SweepError(f"{out_dir}: no finished chunks under {d}")
    tables, seen, schema = [], {}, None
    skip = skipped if skipped is not None else []
    for f in files:
        try:
            t = pq.read_table(f)
        except Exception as e:  # noqa: BLE001 - truncated, garbage, unreadable
            skip.append((f, f"unreadable ({str(e).splitlines()[0][:120] if str(e) else type(e).__name__})"))
            continue
        if "walker" not in t.column_names:
            skip.append((f, "not a chunk of this sweep (no 'walker' column)"))
            continue
        if schema is not None and set(t.column_names) != set(schema.names):
            skip.append((f, "not a chunk of this sweep (its columns differ from the other chunks')"))
            continue
        ids = t.column("walker").to_pylist()
        again = sorted(w for w in set(ids) if w in seen)
        if again or len(set(ids)) < len(ids):
            first = seen[again[0]].name if again else f.name
            what = f"walkers {_ids_text(again)} already read from {first}" if again else "repeated walker ids"
            skip.append((f, f"duplicate: {what}"))
            continue
        schema = schema or t.schema
        seen.update((w, f) for w in ids)
        tables.append(t)
    if not tables:
        raise SweepError(f"{out_dir}: no readable chunks under {d} "
                         f"({'; '.join(f'{p.name}: {r}' for p, r in skip)})")
    try:
        t = pa.concat_tables([t.select(schema.names) for t in tables], promote_options="permissive")
    except (pa.ArrowInvalid, pa.ArrowTypeError) as e:
        raise SweepError(f"{out_dir}: the chunks under {d} do not fit together: {e}") from None
    return t.sort_by("walker")


# --------------------------------------------------------------------------- provenance


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def new_manifest(spec: Spec, batch: int, digest: str | None = None, git: dict | None = None) -> dict:
    """The manifest of a fresh sweep directory (chunk timings and sessions still empty)."""
    import jax

    n = spec.n_walkers
    return {
        "format": FORMAT, "created": _now(), "status": "running",
        "spec_path": spec.path and str(Path(spec.path).resolve()), "spec_text": spec.text,
        "spec": spec.to_dict(), "digest": digest or spec.digest(),
        "base_config": configio.to_dict(spec.base), "axes": spec.axis_names,
        "walkers": n, "points": len(spec.points), "replicas": spec.replicas,
        "chunk_size": batch, "chunks": math.ceil(n / batch), "duration_s": spec.duration,
        "ticks": spec.base.sim.ticks(spec.duration),
        "versions": versions(), "git": git if git is not None else git_revision(),
        "device": [str(d) for d in jax.devices()], "platform": jax.devices()[0].platform,
        "chunk_timings": {}, "sessions": [],
    }


# --------------------------------------------------------------------------- running


@dataclasses.dataclass
class SweepResult:
    out: Path
    walkers: int
    chunks: int
    chunk_size: int
    ran: list[int]  # chunks run now
    skipped: list[int]  # chunks already finished
    compile_count: int  # programs the engine prepared during this call (compiled or loaded)
    wall_s: float
    manifest: dict
    loaded_count: int = 0  # ... of which loaded whole from the executable cache


LOCK_NAME = ".lock"


def _lock(out: Path):
    """Hold ``out/.lock`` exclusively (``flock``) for the sweep's lifetime; it holds our pid.

    The kernel drops a ``flock`` when its process ends, however it ends (SIGKILL included), so a
    lock file left by a dead sweep is stale by construction: the next sweep takes it over. Only
    a live writer refuses a second sweep into the same folder.
    """
    import fcntl

    f = open(out / LOCK_NAME, "a+")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.seek(0)
        holder = f.read().strip()[:40]
        f.close()
        who = f" (pid {holder})" if holder.isdigit() else ""
        raise SweepError(f"{out}: another sweep{who} is writing this directory; wait for it to "
                         f"finish (or stop it), then rerun with --resume") from None
    f.seek(0)
    f.truncate()
    f.write(f"{os.getpid()}\n")
    f.flush()
    return f


QUARANTINE = "quarantine"  # bad chunk files moved aside by a resumed sweep (never deleted)


def _quarantine(out: Path, p: Path, why: str) -> Path | None:
    """Move ``p`` to ``out/quarantine/`` (out of the rows) and say so; None if it cannot move."""
    q = out / QUARANTINE
    dest = q / f"{p.name}.{time.strftime('%Y%m%d-%H%M%S')}.{os.getpid()}"
    try:
        q.mkdir(exist_ok=True)
        os.replace(p, dest)
    except OSError as e:
        print(f"mjx-walk sweep: {p}: {why}; could not move it aside ({e}); it is rewritten",
              file=sys.stderr)
        return None
    print(f"mjx-walk sweep: {p}: {why}; moved to {dest} and the chunk runs again", file=sys.stderr)
    return dest


def _chunk_done(out: Path, k: int, expect: list[int]) -> bool:
    import pyarrow.parquet as pq

    p = chunk_path(out, k)
    if not p.exists():
        return False
    why = None
    try:
        w = pq.read_table(p, columns=["walker"]).column("walker").to_pylist()
    except Exception as e:  # noqa: BLE001 - truncated, garbage, foreign: run the chunk again
        msg = str(e).splitlines()[0][:120] if str(e) else type(e).__name__
        why = f"unreadable ({msg})"
    else:
        if w != expect:
            why = (f"holds walkers {_ids_text(w) if w else 'none'}, not {_ids_text(expect)} "
                   f"(not this sweep's chunk {k})")
    if why is not None:
        _quarantine(out, p, why)
        return False
    return True


def _foreign_files(out: Path, n_chunks: int) -> list[Path]:
    """Files in ``out/chunks`` that are not a chunk name of this sweep (nor a hidden temp file)."""
    own = {chunk_path(out, k).name for k in range(n_chunks)}
    return sorted(f for f in (out / "chunks").iterdir()
                  if f.name not in own and not f.name.startswith("."))


def chunk_params(eng, spec: Spec, walkers: list[Walker], batch: int):
    """Params of a chunk's walkers, padded to ``batch`` with copies of the last walker."""
    by_point = {}
    plist = []
    for w in walkers:
        if w.point not in by_point:
            by_point[w.point] = eng.params_from_config(spec.point_cfgs[w.point], 0)
        p = by_point[w.point]
        plist.append(p.replace(seed=np.uint32(w.seed)))
    plist += [plist[-1]] * (batch - len(plist))
    return eng.stack(plist)


def _check_dir(out: Path, spec: Spec, digest: str, batch: int | None) -> tuple[dict | None, int]:
    """The existing manifest (None for a fresh directory) and the chunk size to use."""
    mpath = out / "manifest.json"
    n = spec.n_walkers
    old = None
    if mpath.exists():
        try:
            old = json.loads(mpath.read_text())
        except (OSError, ValueError) as e:
            raise SweepError(f"{mpath}: unreadable manifest ({e}); use a new --out") from None
        if old.get("digest") != digest:
            raise SweepError(
                f"{out} holds a different sweep ({old.get('walkers')} walkers of "
                f"{old.get('spec_path')!r}, hash {str(old.get('digest'))[:12]}; this spec: {n} "
                f"walkers, hash {digest[:12]}). Not mixing results: use a new --out")
        if batch is not None and min(batch, n) != old["chunk_size"]:
            raise SweepError(f"{out} was started with --batch {old['chunk_size']}; resume with "
                             f"that chunk size (or leave --batch out), or use a new --out")
        return old, old["chunk_size"]
    cdir = out / "chunks"
    if cdir.is_dir() and any(cdir.glob("chunk-*.parquet")):
        raise SweepError(f"{cdir} holds chunk files but {out} has no manifest.json; not mixing "
                         "results: use a new --out")
    batch = min(batch or spec.batch or DEFAULT_BATCH, n)
    if batch < 1:
        raise SweepError("--batch must be >= 1")
    return None, batch


def run_sweep(spec: Spec, out_dir: str | os.PathLike, batch: int | None = None,
              resume: bool = False, engine=None, progress=None,
              on_chunk: Callable[[int], None] | None = None, devices=None) -> SweepResult:
    """Run (or resume) ``spec`` into ``out_dir``; finished chunks are skipped.

    ``devices``: shard each chunk's walkers over the first N local devices (``"all"``: every
    one; ``None``/1: one device, the default path); refused (``engine.DeviceError``) before any
    chunk runs when the process sees fewer. A chunk is padded to a multiple of N by the engine
    and the padding dropped, so the rows and chunk files are those of a one-device sweep.

    ``progress``: a :class:`mjx_walk.progress.Reporter` (or a stream to draw one on; ``None``:
    silent) for the compile stage and the walkers' bar.

    Raises :class:`SweepError` when ``out_dir`` holds another sweep or a different chunk size.
    ``engine``: an :class:`~mjx_walk.engine.Engine` for the spec's robot/sim (built if None).
    """
    t_start = time.perf_counter()
    if engine is None:
        from mjx_walk.engine import resolve_devices

        n_dev = resolve_devices(devices)  # refused before the directory is touched
    else:
        n_dev = getattr(engine, "devices", 1)
        if devices is not None and resolve_devices(devices) != n_dev:
            raise SweepError(f"the given engine shards over {n_dev} device(s), not {devices}")
    out = Path(out_dir)
    mpath = out / "manifest.json"
    digest = spec.digest()
    n = spec.n_walkers
    if resume and not mpath.exists():
        raise SweepError(f"--resume: nothing to resume in {out} (no manifest.json)")
    (out / "chunks").mkdir(parents=True, exist_ok=True)
    lock = _lock(out)  # held until the end: one writer per directory
    try:
        old, batch = _check_dir(out, spec, digest, batch)
    except BaseException:
        lock.close()
        raise
    try:
        stale_files = [*(out / "chunks").glob(".chunk-*.tmp"), *out.glob(".manifest.json.*.tmp")]
        for stale in stale_files:  # left by a killed writer (we hold the lock: none is running)
            with contextlib.suppress(OSError):
                stale.unlink()
        n_chunks = math.ceil(n / batch)
        walkers = spec.walkers()
        todo = []
        skipped = []
        for k in range(n_chunks):
            ids = list(range(k * batch, min((k + 1) * batch, n)))
            (skipped if old is not None and _chunk_done(out, k, ids) else todo).append(k)
        for f in _foreign_files(out, n_chunks):  # a copy, a stray file: never read as rows here
            print(f"mjx-walk sweep: ignoring {f}: not a chunk of this sweep (report skips it too)",
                  file=sys.stderr)
        import jax

        git = git_revision()
        session = {"started": _now(), "pid": os.getpid(), "git": git, "resume": old is not None,
                   "chunks_todo": len(todo), "device": [str(d) for d in jax.devices()],
                   "sharded_over": n_dev}
        if old is not None:
            man = old
            if todo and old.get("git", {}).get("revision") != git.get("revision"):
                print(f"mjx-walk sweep: warning: resuming at git revision {git.get('revision')} "
                      f"(started at {old.get('git', {}).get('revision')})", file=sys.stderr)
            man["sessions"].append(session)
            man["status"] = "running" if todo else "complete"
        else:
            man = new_manifest(spec, batch, digest=digest, git=git)
            man["sessions"].append(session)
        write_json_atomic(mpath, man)

        from mjx_walk.progress import Reporter

        rep = progress if isinstance(progress, Reporter) else Reporter(progress, quiet=progress is None)
        done = sum(min((k + 1) * batch, n) - k * batch for k in skipped)
        bar = rep.bar("sweep", n, "walkers")
        compile0 = None
        eng = engine
        if todo:
            if eng is None:
                from mjx_walk.engine import Engine

                with rep.stage("building the model"):
                    eng = Engine(spec.base, devices=n_dev)
            elif (eng.cfg.robot != spec.base.robot) or (eng.cfg.sim != spec.base.sim):
                raise SweepError("the given engine was built for another robot/sim config")
            compile0, loaded0 = eng.compile_count, eng.loaded_count
        try:
            for k in todo:
                ws = walkers[k * batch:(k + 1) * batch]
                params = chunk_params(eng, spec, ws, batch)
                c_before = eng.compile_count
                label = f"chunk {k + 1}/{n_chunks}"

                def cb(sim_t, total, wall, _label=label, _done=done, _n=len(ws)):
                    bar.update(_done + _n * sim_t / max(total, 1e-9), f"{_label}: {sim_t:.1f}/{total:.1f} s")

                # chunks are padded to the chunk size already (chunk_params): no engine padding
                res = eng.run(params, spec.duration, record=0, progress=cb, stage=rep.stage, pad=False)
                rows = res.rows[:len(ws)]  # padded walkers dropped
                write_parquet_atomic(rows_table(spec, ws, rows, k), chunk_path(out, k))
                compiled_now = eng.compile_count > c_before
                run_s = res.wall_s - (res.compile_s if compiled_now else 0.0)
                done += len(ws)
                man["chunk_timings"][f"{k:05d}"] = {
                    "walkers": len(ws), "padded": batch - len(ws), "wall_s": res.wall_s,
                    "compile_s": res.compile_s if compiled_now else 0.0, "run_s": run_s,
                    "walker_steps_per_s": len(ws) * res.ticks / max(run_s, 1e-9),
                    "finished": _now(), "session": len(man["sessions"]) - 1}
                man["chunks_done"] = len(man["chunk_timings"])
                if k == todo[-1]:
                    man["status"] = "complete"
                session["compile_count"] = eng.compile_count - compile0
                man["updated"] = _now()
                write_json_atomic(mpath, man)
                bar.update(done, f"{label} written")
                bar.log(f"  {label} done: {done}/{n} walkers, "
                        f"{len(ws) * res.ticks / max(run_s, 1e-9):,.0f} walker-steps/s")
                if on_chunk is not None:
                    on_chunk(k)
        finally:
            bar.close()
        man["status"] = "complete"
        man["updated"] = _now()
        write_json_atomic(mpath, man)
    finally:
        lock.close()
    return SweepResult(out=out, walkers=n, chunks=n_chunks, chunk_size=batch, ran=todo,
                       skipped=skipped, compile_count=(eng.compile_count - compile0) if todo else 0,
                       loaded_count=(eng.loaded_count - loaded0) if todo else 0,
                       wall_s=time.perf_counter() - t_start, manifest=man)
