"""A tune spec (TOML, like a sweep spec): a base config, the gains to search (each with a box
``[min, max]``, linear or log), the evaluation cases (settings such as a target speed or a push,
each run on several disturbance seeds) and the CMA-ES options; parsed and refused by key name.
The search itself is :mod:`mjx_walk.tune.run`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from mjx_walk import configio, sweep
from mjx_walk.config import SEED_MAX, Config
from mjx_walk.control.params import ControllerConfig
from mjx_walk.errors import UserError, did_you_mean

FORMAT = "mjx_walk.tune/1"
MAX_TUNE_WALKERS = 2 ** 17  # population x walkers per candidate, one batch
_TOP = ("base", "name", "description", "tune", "settings", "objective", "gain", "case")
_TUNE = ("seed", "population", "generations", "sigma", "resample", "box_penalty", "baseline")
OBJECTIVE_TERMS = ("speed_err_rms", "speed_err_max", "cost_of_transport", "speed_bar_miss", "pelvis_yaw_max")
FALLS_KEY = "speed_with_falls"  # weight of the survivors' terms in a candidate that lost a walker (0: not scored)
MISS_KEY = "bar_miss_as_fall"  # in [0, 1]: a standing walker outside its speed bar counts as this x its miss lost (0: off)
BAR_KEYS = ("bar_rms", "bar_max")  # the speed bar that speed_bar_miss measures against (fractions)
BAR_DEFAULT = (0.015, 0.05)  # issue #13's bar: RMS step-speed error <= 1.5 %, worst step <= 5 %
_GAIN = ("name", "min", "max", "log", "init")
_CASE = ("name", "seeds", "set", "random", "bar")
STATE_FILE = "state.npz"
MANIFEST = "tune.json"


class TuneSpecError(UserError, ValueError):
    """A tune spec that cannot run (the message names the key)."""


class TuneError(UserError, RuntimeError):
    """A tune that refuses to run into its output directory (another spec, nothing to resume)."""


@dataclasses.dataclass(frozen=True)
class Gain:
    """One searched gain: a ``controller.*`` field within [lo, hi], searched linearly or on log."""

    name: str
    lo: float
    hi: float
    log: bool
    init: float

    @property
    def field(self) -> str:
        return self.name.split(".", 1)[1]

    def to_unit(self, v: float) -> float:
        """Value -> search coordinate u (0 at lo, 1 at hi)."""
        if self.log:
            return (math.log(v) - math.log(self.lo)) / (math.log(self.hi) - math.log(self.lo))
        return (v - self.lo) / (self.hi - self.lo)

    def from_unit(self, u: np.ndarray) -> np.ndarray:
        """Search coordinates (clipped to the box) -> values."""
        u = np.clip(np.asarray(u, np.float64), 0.0, 1.0)
        if self.log:
            return np.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo)))
        return self.lo + u * (self.hi - self.lo)


@dataclasses.dataclass(frozen=True)
class Case:
    """One evaluation scenario: settings over the base config, run on ``seeds`` seeds, with
    ``random`` settings drawn uniformly per seed (and per generation when ``resample``)."""

    name: str
    seeds: int
    settings: dict
    random: dict  # name -> (lo, hi)
    cfg: Config  # base config with ``settings`` applied
    bar: tuple | None = None  # (RMS, worst step) bar of speed_bar_miss for this case; None: the spec's


@dataclasses.dataclass(frozen=True)
class TuneSpec:
    """A parsed, validated tune spec."""

    name: str
    description: str
    base: Config
    base_path: str | None  # the base config file, absolute (for the tuned config's ``extends``)
    gains: tuple[Gain, ...]
    cases: tuple[Case, ...]
    seed: int
    population: int
    generations: int
    sigma: float
    resample: bool
    box_penalty: float
    baseline: bool
    weights: dict
    text: str  # the spec's TOML text (its digest identifies the tune)
    overrides: tuple = ()  # the command line's --set KEY=VALUE texts (in the base config)
    bar: tuple = BAR_DEFAULT  # (RMS, worst step) speed bar of the speed_bar_miss term, fractions

    def walker_bars(self) -> tuple[np.ndarray, np.ndarray]:
        """Each walker's (RMS, worst step) bar, arrays (walkers per candidate,): its case's
        ``bar``, else the spec's, in the order of :func:`generation_walkers`."""
        b = [c.bar or self.bar for c in self.cases for _ in range(c.seeds)]
        return np.array([x[0] for x in b]), np.array([x[1] for x in b])

    @property
    def walkers_per_candidate(self) -> int:
        return sum(c.seeds for c in self.cases)

    @property
    def batch(self) -> int:
        return self.population * self.walkers_per_candidate

    @property
    def duration(self) -> float:
        return self.base.scenario.duration

    def digest(self) -> str:
        """Identifies the search: spec text and base config (a resume must match both)."""
        h = hashlib.sha256(self.text.encode())
        h.update(repr(self.base).encode())
        return h.hexdigest()[:16]

    def base_fields(self) -> dict:
        """The resolved base config, flat: dotted name -> JSON-plain value (a manifest keeps it)."""
        return sweep.flatten(configio.to_dict(self.base))

    def resume_mismatch(self, man: dict) -> str | None:
        """Why the tune recorded in manifest ``man`` cannot be continued with this spec (None: it can).

        The same digest resumes. So does a manifest of the same spec text whose recorded base
        config (``base_fields``) this base matches field for field, where every field the code has
        gained since is at its default: a field added with its default is the code's old
        behaviour (the project's rule for new switches), so adding one does not orphan a tune.
        """
        if man.get("digest") == self.digest():
            return None
        why = f"spec digest {man.get('digest')}, this spec {self.digest()}"
        if man.get("spec") != self.text:
            return why + ": the spec's text differs"
        old = man.get("base_fields")
        if not isinstance(old, dict):
            return why + ": the base config differs (this tune's manifest does not record its fields)"
        now = self.base_fields()
        default = sweep.flatten(configio.to_dict(Config()))
        changed = [k for k, v in old.items() if k not in now or now[k] != v]
        added = [k for k in now if k not in old and now[k] != default.get(k)]
        if changed or added:
            return why + ": base config fields differ: " + ", ".join(
                [f"{k} (was {old[k]!r}, now {now.get(k, '<gone>')!r})" for k in changed[:5]]
                + [f"{k} (new, {now[k]!r}, not its default {default.get(k)!r})" for k in added[:5]])
        return None


# ---------------------------------------------------------------------------------- the spec
def _num(where: str, v: Any, lo: float | None = None, hi: float | None = None,
         integer: bool = False) -> float:
    ok = isinstance(v, int) if integer else isinstance(v, (int, float))
    if isinstance(v, bool) or not ok:
        raise TuneSpecError(f"{where}: expected {'an integer' if integer else 'a number'}, got {v!r}")
    if not math.isfinite(v):
        raise TuneSpecError(f"{where}: must be finite, got {v!r}")
    if lo is not None and v < lo:
        raise TuneSpecError(f"{where}: must be >= {lo:g}, got {v!r}")
    if hi is not None and v > hi:
        raise TuneSpecError(f"{where}: must be <= {hi:g}, got {v!r}")
    return v


def _keys(where: str, d: Any, allowed: tuple[str, ...]) -> dict:
    if not isinstance(d, dict):
        raise TuneSpecError(f"{where} must be a table")
    for k in d:
        if k not in allowed:
            raise TuneSpecError(f"{where}: unknown key {k!r}{did_you_mean(k, allowed)}; expected one of "
                                + ", ".join(allowed))
    return d


def _gain(i: int, raw: Any, base: Config) -> Gain:
    where = f"gain[{i}]"
    raw = _keys(where, raw, _GAIN)
    name = raw.get("name")
    if not isinstance(name, str):
        raise TuneSpecError(f"{where}: 'name' (a controller gain, e.g. 'controller.k1') is required")
    where = f"gain {name!r}"
    fields = [f.name for f in dataclasses.fields(ControllerConfig)]
    field = name.split(".", 1)[1] if name.startswith("controller.") else None
    if field not in fields:
        cands = [f"controller.{f}" for f in fields]
        extra = did_you_mean(name if "." in name else f"controller.{name}", cands)
        raise TuneSpecError(f"{where}: not a controller gain{extra}; only controller.* fields are "
                            "traced data (robot and sim settings change the compiled model)")
    for k in ("min", "max"):
        if k not in raw:
            raise TuneSpecError(f"{where}: '{k}' is required")
    lo = float(_num(f"{where}: min", raw["min"]))
    hi = float(_num(f"{where}: max", raw["max"]))
    if not hi > lo:
        raise TuneSpecError(f"{where}: max must be above min, got [{lo:g}, {hi:g}]")
    log = raw.get("log", False)
    if not isinstance(log, bool):
        raise TuneSpecError(f"{where}: log must be true or false, got {log!r}")
    if log and lo <= 0:
        raise TuneSpecError(f"{where}: a log-scale gain needs min > 0, got {lo:g}")
    init = float(_num(f"{where}: init", raw["init"])) if "init" in raw else float(getattr(base.controller, field))
    if not lo <= init <= hi:
        raise TuneSpecError(f"{where}: init {init:g} (default: the base config's value) is outside "
                            f"[{lo:g}, {hi:g}]")
    for v, what in ((lo, "min"), (hi, "max"), (init, "init")):
        try:
            dataclasses.replace(base.controller, **{field: v}).validate()
        except ValueError as e:
            raise TuneSpecError(f"{where}: {what} {v:g} is refused by the config: {e}") from None
    return Gain(name=name, lo=lo, hi=hi, log=log, init=init)


def _case(i: int, raw: Any, base: Config) -> Case:
    where = f"case[{i}]"
    raw = _keys(where, raw, _CASE)
    name = raw.get("name", f"case{i}")
    if not isinstance(name, str):
        raise TuneSpecError(f"{where}: name must be a string")
    where = f"case {name!r}"
    seeds = int(_num(f"{where}: seeds", raw.get("seeds", 1), 1, 4096, integer=True))
    settings = raw.get("set", {})
    rand = raw.get("random", {})
    if not isinstance(settings, dict) or not isinstance(rand, dict):
        raise TuneSpecError(f"{where}: 'set' and 'random' must be tables of dotted names")
    settings, rand = sweep.flatten(settings), sweep.flatten(rand)
    for k in (*settings, *rand):
        try:
            sweep.check_axis_name(k, f"{where}:")
        except sweep.SpecError as e:
            raise TuneSpecError(str(e)) from None
        if k.startswith(("robot.", "sim.")):
            raise TuneSpecError(f"{where}: {k!r}: one tune has one robot and one physics setup "
                                "(set it in the base config or [settings])")
    ranges = {}
    for k, v in rand.items():
        if (not isinstance(v, list) or len(v) != 2
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)):
            raise TuneSpecError(f"{where}: random {k!r}: expected [low, high], got {v!r}")
        lo, hi = float(v[0]), float(v[1])
        if not (math.isfinite(lo) and math.isfinite(hi) and hi >= lo):
            raise TuneSpecError(f"{where}: random {k!r}: need finite low <= high, got {v!r}")
        ranges[k] = (lo, hi)
    try:
        cfg = sweep.apply_values(base, settings)
        for k, (lo, hi) in ranges.items():  # both ends must be valid settings
            sweep.apply_values(cfg, {k: lo})
            sweep.apply_values(cfg, {k: hi})
    except configio.ConfigError as e:
        raise TuneSpecError(f"{where}: {e}") from None
    bar = raw.get("bar")
    if bar is not None:
        if not isinstance(bar, list) or len(bar) != 2:
            raise TuneSpecError(f"{where}: bar: expected [rms, worst step] (fractions), got {bar!r}")
        bar = (float(_num(f"{where}: bar rms", bar[0], 1e-4, 1.0)),
               float(_num(f"{where}: bar worst step", bar[1], 1e-4, 1.0)))
    return Case(name=name, seeds=seeds, settings=settings, random=ranges, cfg=cfg, bar=bar)


def parse_tune_spec(text: str, base_dir: str | os.PathLike | None = None,
                    path: str | None = None, overrides=()) -> TuneSpec:
    """Parse and validate a tune spec (raises :class:`TuneSpecError` naming the key);
    ``overrides``: ``KEY=VALUE`` texts (``--set``) applied over the base and ``[settings]``, for
    every case (e.g. ``sim.impl="warp"``); they enter the base config, hence the digest."""
    where0 = path or "tune spec"
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise TuneSpecError(f"{where0}: invalid TOML: {e}") from None
    if "axis" in raw or "replicas" in raw or "sweep" in raw:
        raise TuneSpecError(f"{where0}: a sweep spec ([[axis]], replicas); run it with mjx-walk sweep")
    _keys(where0, raw, _TOP)
    opts = _keys("[tune]", raw.get("tune", {}), _TUNE)
    seed = int(_num("tune.seed", opts.get("seed", 0), 0, SEED_MAX, integer=True))
    pop = int(_num("tune.population", opts.get("population", 16), 2, 65536, integer=True))
    gens = int(_num("tune.generations", opts.get("generations", 20), 1, 100000, integer=True))
    sigma = float(_num("tune.sigma", opts.get("sigma", 0.2), 1e-6, 10.0))
    resample = opts.get("resample", False)
    if not isinstance(resample, bool):
        raise TuneSpecError(f"tune.resample must be true or false, got {resample!r}")
    box_penalty = float(_num("tune.box_penalty", opts.get("box_penalty", 1.0), 0.0, 1e3))
    baseline = opts.get("baseline", True)
    if not isinstance(baseline, bool):
        raise TuneSpecError(f"tune.baseline must be true or false, got {baseline!r}")
    w = _keys("[objective]", raw.get("objective", {}), OBJECTIVE_TERMS + BAR_KEYS + (FALLS_KEY, MISS_KEY))
    weights = {"speed_err_rms": 1.0, "speed_err_max": 0.0, "cost_of_transport": 0.0, "speed_bar_miss": 0.0,
               "pelvis_yaw_max": 0.0, FALLS_KEY: 0.0, MISS_KEY: 0.0}
    bar = dict(zip(BAR_KEYS, BAR_DEFAULT))
    for k, v in w.items():
        if k in BAR_KEYS:
            bar[k] = float(_num(f"objective.{k}", v, 1e-4, 1.0))
        elif k == FALLS_KEY:
            weights[k] = float(_num(f"objective.{k}", v, 0.0, 10.0))
        else:  # the survivors' weights and MISS_KEY, each in [0, 1]
            weights[k] = float(_num(f"objective.{k}", v, 0.0, 1.0))
    title, desc, base_path, settings = sweep.spec_header(raw, raw, path, "tune", TuneSpecError)
    craw = raw.get("case", [{}])
    case_names = [k for c in (craw if isinstance(craw, list) else []) if isinstance(c, dict)
                  for t in ("set", "random") if isinstance(c.get(t), dict)
                  for k in sweep.flatten(c[t])]
    try:
        base = sweep.load_base(base_path, settings, base_dir, variations=sweep.uses_variations(case_names),
                               overrides=overrides)
    except sweep.SpecError as e:
        raise TuneSpecError(str(e)) from None
    abs_base = None
    if base_path is not None:
        p = Path(base_path)
        abs_base = str((Path(base_dir) / p if base_dir is not None and not p.is_absolute() else p).resolve())

    graw = raw.get("gain", [])
    if not isinstance(graw, list) or not graw:
        raise TuneSpecError("at least one [[gain]] is required (the gains to search)")
    gains = tuple(_gain(i, g, base) for i, g in enumerate(graw))
    names = [g.name for g in gains]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise TuneSpecError(f"gain {dup[0]!r} is listed twice")
    if not isinstance(craw, list) or not craw:
        raise TuneSpecError("[[case]] must be a list of tables (default: one case, the base config)")
    cases = tuple(_case(i, c, base) for i, c in enumerate(craw))
    cnames = [c.name for c in cases]
    if len(set(cnames)) != len(cnames):
        raise TuneSpecError(f"case names must differ, got {cnames}")
    for c in cases:
        for k in c.settings:
            if k in names:
                raise TuneSpecError(f"case {c.name!r} sets {k!r}, which is a searched gain")
    if weights["speed_bar_miss"] == 0.0 and weights[MISS_KEY] == 0.0:
        unused = [f"[objective] {k}" for k in BAR_KEYS if k in w] + [f"case {c.name!r} bar" for c in cases if c.bar]
        if unused:
            raise TuneSpecError(f"{', '.join(unused)}: a speed bar is set but [objective] speed_bar_miss "
                                "and bar_miss_as_fall are 0, so nothing reads it (give speed_bar_miss a weight)")
    spec = TuneSpec(name=title, description=desc, base=base, base_path=abs_base, gains=gains,
                    cases=cases, seed=seed, population=pop, generations=gens, sigma=sigma,
                    resample=resample, box_penalty=box_penalty, baseline=baseline, weights=weights,
                    bar=(bar["bar_rms"], bar["bar_max"]), text=text, overrides=tuple(overrides))
    if spec.batch > MAX_TUNE_WALKERS:
        raise TuneSpecError(f"population {pop} x {spec.walkers_per_candidate} walkers per candidate "
                            f"= {spec.batch} walkers a generation; at most {MAX_TUNE_WALKERS}")
    last_seed = base.scenario.seed + spec.walkers_per_candidate * max(gens, pop)
    if last_seed > SEED_MAX:
        raise TuneSpecError(f"scenario.seed {base.scenario.seed} + the tune's seeds exceed {SEED_MAX}")
    return spec


def load_tune_spec(path: str | os.PathLike, overrides=()) -> TuneSpec:
    """Read and parse a tune spec file (base config relative to the file's folder), with
    ``--set`` ``overrides``."""
    p = Path(path)
    try:
        text = p.read_text()
    except FileNotFoundError:
        raise TuneSpecError(f"tune spec not found: {p}") from None
    except IsADirectoryError:
        raise TuneSpecError(f"{p}: is a directory, expected a tune spec (TOML)") from None
    except UnicodeDecodeError:
        raise TuneSpecError(f"{p}: not UTF-8 text") from None
    except OSError as e:
        raise TuneSpecError(f"{p}: cannot read: {e.strerror or e}") from None
    return parse_tune_spec(text, base_dir=p.parent, path=str(p), overrides=overrides)


