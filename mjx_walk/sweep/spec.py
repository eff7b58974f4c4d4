"""The sweep spec grammar: a TOML file expands to walkers, each a config.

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

import dataclasses
import difflib
import hashlib
import itertools
import json
import math
import os
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from mjx_walk import configio
from mjx_walk.config import SEED_MAX, Config
from mjx_walk.errors import UserError, did_you_mean

FORMAT = "mjx_walk.sweep/1"
# Walkers of one sweep (points x replicas), counted before the grid is expanded: a spec whose
# product explodes is refused at once. Expanding costs ~0.1 ms a point on a 2-core CPU.
MAX_SWEEP_WALKERS = 2 ** 20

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


@dataclasses.dataclass(frozen=True)
class Axis:
    """One swept parameter and its values (already validated against the base config)."""

    name: str
    kind: str  # one of _GENERATORS
    args: Any  # the spec's list ([lo, hi, n] or the explicit values)
    values: tuple

    def to_dict(self) -> dict:
        return {"name": self.name, "kind": self.kind, "args": plain(self.args),
                "values": plain(list(self.values))}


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
            vals = plain(list(self.points[w.point]))
            h.update(json.dumps([w.index, w.point, w.replica, w.seed, vals], default=repr).encode())
        return h.hexdigest()

    def to_dict(self) -> dict:
        return {"path": self.path, "base": self.base_path, "name": self.name,
                "description": self.description, "seed": self.seed, "replicas": self.replicas,
                "batch": self.batch, "settings": plain(self.settings),
                "axes": [a.to_dict() for a in self.axes], "points": len(self.points),
                "walkers": self.n_walkers}


def plain(v):
    """Lists, dicts and numpy scalars as plain Python (for JSON and hashing)."""
    if isinstance(v, (list, tuple)):
        return [plain(x) for x in v]
    if isinstance(v, dict):
        return {k: plain(x) for k, x in v.items()}
    if isinstance(v, np.generic):
        return v.item()
    return v


def flatten(d: dict, prefix: str = "") -> dict:
    """Nested tables as one dict of dotted names."""
    out = {}
    for k, v in d.items():
        full = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict):
            out.update(flatten(v, full))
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
    derived, direct = {}, {}
    for name, value in assignments.items():
        if name == "scenario.target_speed":
            direct["scenario.speed_profile"] = [[0.0, value]]
        elif name in ("scenario.push.magnitude", "scenario.push.angle"):
            derived[name] = value
        else:
            direct[name] = value
    try:
        for name, value in direct.items():
            cfg = configio.replace_path(cfg, name, value)
    except configio.ConfigError:
        if len(direct) < 2:
            raise
        # One at a time, a value may be refused that the set as a whole allows (f_liftoff 40 N
        # before f_contact 50 N): set them all, then validate once.
        data = configio.to_dict(cfg0)
        for name, value in direct.items():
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


def load_base(base_path: str | None, settings: dict, base_dir=None, variations: bool = False,
              overrides=()) -> Config:
    """A spec's base config with its ``[settings]`` (dotted names, derived ones included), then the
    command line's ``KEY=VALUE`` ``overrides`` (``--set``), and no recording; ``variations`` (or a
    ``scenario.variation`` setting) turns ``sim.variations`` on. Raises :class:`SpecError` naming
    the base and the setting."""
    settings = flatten(settings)
    if (variations or uses_variations(settings)) and "sim.variations" not in settings:
        settings = {"sim.variations": True, **settings}
    real = {k: v for k, v in settings.items() if k not in PSEUDO}
    derived = {k: v for k, v in settings.items() if k in PSEUDO}
    try:
        base = configio.load_config(Config, base_path, tuple(overrides), base_dir=base_dir, values=real)
        if derived:
            base = apply_values(base, derived)
    except configio.ConfigError as e:
        what = f"base config {base_path!r}" if base_path else "base config"
        raise SpecError(f"{what} with [settings]{' and --set' if overrides else ''}: {e}") from None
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
