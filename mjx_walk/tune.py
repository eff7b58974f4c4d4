"""``mjx-walk tune``: CMA-ES (evosax) over chosen controller gains, one batched rollout a generation.

A tune spec (TOML, like a sweep spec) names a base config, the gains to search (each with a box
``[min, max]``, linear or log), the evaluation cases (settings such as a target speed or a push,
each run on several disturbance seeds) and the CMA-ES options. Every generation, the whole
population times every case's seeds is one batch of walkers through one compiled rollout.

The staged objective (minimised; ``objective``) ranks any candidate that loses a walker below
any candidate whose walkers all stay up:

- a walker falls (or diverges): ``J = 10 + 10 * lost`` with ``lost`` the mean share of the
  scenario's time lost over its walkers, in (0, 1], so ``J`` in (10, 20]: the longer it walks,
  the better;
- all up: ``J = w_rms * mean RMS step-speed error + w_max * mean worst-step error + w_cot * mean
  cost of transport`` (each term clipped to [0, 3], ``J`` kept below 10);
- a candidate whose gains the config refuses (``ControllerConfig.validate``): ``J = 25``.

CMA-ES searches ``u`` in the unit box per gain (``value = min + u (max - min)``, or the same on
``log``); a candidate outside the box is evaluated at the box's edge and pays ``box_penalty``
times its squared distance to it. State (the evosax CMA-ES state, the PRNG key, the generation)
is written atomically after every generation; ``--resume`` continues bit for bit, since each
generation's batch (walkers, seeds, layout) is a function of the spec and the generation alone.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import time
import tomllib
from pathlib import Path
from typing import Any, Callable

import numpy as np

from mjx_walk import configio
from mjx_walk.atomic import write_atomic, write_text_atomic
from mjx_walk.config import SEED_MAX, Config
from mjx_walk.control.params import ControllerConfig
from mjx_walk.errors import UserError, did_you_mean

FORMAT = "mjx_walk.tune/1"
J_FALL = 10.0  # objective floor of a candidate that loses a walker
J_INVALID = 25.0  # objective of a candidate whose gains the config refuses
TERM_CLIP = 3.0  # each survivor term clipped to [0, 3]
MAX_TUNE_WALKERS = 2 ** 17  # population x walkers per candidate, one batch
_TOP = ("base", "name", "description", "tune", "settings", "objective", "gain", "case")
_TUNE = ("seed", "population", "generations", "sigma", "resample", "box_penalty", "baseline")
_OBJ = ("speed_err_rms", "speed_err_max", "cost_of_transport")
_GAIN = ("name", "min", "max", "log", "init")
_CASE = ("name", "seeds", "set", "random")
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
    from mjx_walk import sweep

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
    settings, rand = sweep._flatten(settings), sweep._flatten(rand)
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
    return Case(name=name, seeds=seeds, settings=settings, random=ranges, cfg=cfg)


def parse_tune_spec(text: str, base_dir: str | os.PathLike | None = None,
                    path: str | None = None) -> TuneSpec:
    """Parse and validate a tune spec (raises :class:`TuneSpecError` naming the key)."""
    from mjx_walk import sweep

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
    w = _keys("[objective]", raw.get("objective", {}), _OBJ)
    weights = {"speed_err_rms": 1.0, "speed_err_max": 0.0, "cost_of_transport": 0.0}
    for k, v in w.items():
        weights[k] = float(_num(f"objective.{k}", v, 0.0, 1.0))
    title, desc, base_path, settings = sweep.spec_header(raw, raw, path, "tune", TuneSpecError)
    craw = raw.get("case", [{}])
    case_names = [k for c in (craw if isinstance(craw, list) else []) if isinstance(c, dict)
                  for t in ("set", "random") if isinstance(c.get(t), dict)
                  for k in sweep._flatten(c[t])]
    try:
        base = sweep.load_base(base_path, settings, base_dir, variations=sweep.uses_variations(case_names))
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
    spec = TuneSpec(name=title, description=desc, base=base, base_path=abs_base, gains=gains,
                    cases=cases, seed=seed, population=pop, generations=gens, sigma=sigma,
                    resample=resample, box_penalty=box_penalty, baseline=baseline, weights=weights,
                    text=text)
    if spec.batch > MAX_TUNE_WALKERS:
        raise TuneSpecError(f"population {pop} x {spec.walkers_per_candidate} walkers per candidate "
                            f"= {spec.batch} walkers a generation; at most {MAX_TUNE_WALKERS}")
    last_seed = base.scenario.seed + spec.walkers_per_candidate * max(gens, pop)
    if last_seed > SEED_MAX:
        raise TuneSpecError(f"scenario.seed {base.scenario.seed} + the tune's seeds exceed {SEED_MAX}")
    return spec


def load_tune_spec(path: str | os.PathLike) -> TuneSpec:
    """Read and parse a tune spec file (base config relative to the file's folder)."""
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
    return parse_tune_spec(text, base_dir=p.parent, path=str(p))


# ------------------------------------------------------------------------------ evaluation
def generation_walkers(spec: TuneSpec, generation: int, draw: int | None = None) -> list[tuple[int, Config]]:
    """The walkers each candidate runs in ``generation``: (case index, config) with its seed and
    random settings; the same for every candidate (common random numbers). ``draw`` picks the
    draw of seeds and random settings instead (default: the generation's when ``resample``, else
    draw 0)."""
    from mjx_walk import sweep

    g = draw if draw is not None else (generation if spec.resample else 0)
    out = []
    j = 0
    for ci, c in enumerate(spec.cases):
        rng = np.random.default_rng([spec.seed, g, ci])
        draws = {k: rng.uniform(lo, hi, c.seeds) for k, (lo, hi) in c.random.items()}
        for s in range(c.seeds):
            cfg = sweep.apply_values(c.cfg, {k: float(v[s]) for k, v in draws.items()}) if draws else c.cfg
            cfg = configio.replace_path(cfg, "scenario.seed", spec.base.scenario.walker_seed(g * spec.walkers_per_candidate + j))
            out.append((ci, cfg))
            j += 1
    return out


def candidate_values(spec: TuneSpec, u: np.ndarray) -> tuple[dict, np.ndarray]:
    """Population ``u`` (P, d) -> ({gain name: values (P,)}, box penalty (P,))."""
    u = np.asarray(u, np.float64)
    vals = {g.name: g.from_unit(u[:, i]) for i, g in enumerate(spec.gains)}
    over = np.sum((u - np.clip(u, 0.0, 1.0)) ** 2, axis=1)
    return vals, spec.box_penalty * over


def batch_params(eng, spec: TuneSpec, walkers, vals: dict):
    """Walker params of a generation: candidate-major (walker p * W + w), gains set per candidate.

    ``walkers``: one list of (case, config) for every candidate, or one list per candidate."""
    pop = len(next(iter(vals.values())))
    if walkers and isinstance(walkers[0], list):
        if len(walkers) != pop:
            raise ValueError(f"{len(walkers)} walker lists for {pop} candidates")
        tiled = eng.stack([eng.params_from_config(cfg, 0) for ws in walkers for _, cfg in ws])
        walkers = walkers[0]
    else:
        tiled = _tile(eng.stack([eng.params_from_config(cfg, 0) for _, cfg in walkers]), pop)
    ctrl = tiled.ctrl
    repl = {}
    w = len(walkers)
    for name, v in vals.items():
        repl[name.split(".", 1)[1]] = np.repeat(np.asarray(v, np.float32), w)
    import jax.numpy as jnp

    return tiled.replace(ctrl=dataclasses.replace(ctrl, **{k: jnp.asarray(x) for k, x in repl.items()}))


def _tile(tree, n: int):
    import jax
    import jax.numpy as jnp

    return jax.tree.map(lambda x: jnp.tile(jnp.asarray(x), (n,) + (1,) * (np.ndim(x) - 1)), tree)


def valid_candidates(spec: TuneSpec, vals: dict) -> np.ndarray:
    """Which candidates' gain sets the config accepts (``ControllerConfig.validate``)."""
    pop = len(next(iter(vals.values())))
    ok = np.ones(pop, bool)
    for p in range(pop):
        try:
            dataclasses.replace(spec.base.controller,
                                **{n.split(".", 1)[1]: float(v[p]) for n, v in vals.items()}).validate()
        except ValueError:
            ok[p] = False
    return ok


def walker_lost(rows: list[dict], duration: float) -> np.ndarray:
    """Share of the scenario each walker did not walk (0: stayed up; diverged counts as fallen)."""
    out = np.zeros(len(rows))
    for i, r in enumerate(rows):
        t = r.get("t_diverged") if r.get("diverged") else None
        if r.get("fell"):
            t = r["t_fall"] if t is None else min(t, r["t_fall"])
        if t is not None:
            out[i] = min(max(1.0 - t / duration, 1e-6), 1.0)
    return out


def objective(spec: TuneSpec, rows: list[dict], valid: np.ndarray, penalty: np.ndarray) -> dict:
    """Staged objective per candidate (see the module docstring) and its parts, arrays (P,)."""
    pop, w = spec.population, spec.walkers_per_candidate
    lost = walker_lost(rows, spec.duration).reshape(pop, w)

    def col(key):
        a = np.array([np.nan if r.get(key) is None else float(r[key]) for r in rows], np.float64)
        return np.clip(np.where(np.isfinite(a), a, TERM_CLIP), 0.0, TERM_CLIP).reshape(pop, w)

    terms = {k: col(k).mean(axis=1) for k in _OBJ}
    surv = sum(spec.weights[k] * terms[k] for k in _OBJ)
    up = (lost == 0).all(axis=1)
    j = np.where(up, np.minimum(surv, J_FALL - 1e-3), J_FALL + 10.0 * lost.mean(axis=1))
    j = np.where(valid, j, J_INVALID) + penalty
    return {"objective": j, "lost": lost.mean(axis=1), "all_up": up,
            "walkers_up": (lost == 0).sum(axis=1), **terms}


# ----------------------------------------------------------------------------- CMA-ES state
def make_es(spec: TuneSpec):
    """The evosax CMA-ES strategy and its params (step size ``sigma`` in unit-box coordinates)."""
    import jax.numpy as jnp
    from evosax.algorithms import CMA_ES

    es = CMA_ES(population_size=spec.population, solution=jnp.zeros(len(spec.gains), jnp.float32))
    params = es.default_params.replace(std_init=jnp.float32(spec.sigma))
    return es, params


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flat(v, key + "/"))
        else:
            out[key] = np.asarray(v)
    return out


def save_state(path: Path, es_state, key, generation: int, best: dict) -> None:
    """CMA-ES state + key + generation to ``path`` (npz, no pickle), atomically."""
    from flax import serialization

    arrays = {f"es/{k}": v for k, v in _flat(serialization.to_state_dict(es_state)).items()}
    arrays["key"] = np.asarray(key)
    arrays["generation"] = np.int64(generation)
    arrays["best_u"] = np.asarray(best["u"], np.float64)
    arrays["best_objective"] = np.float64(best["objective"])
    arrays["best_generation"] = np.int64(best["generation"])
    write_atomic(path, lambda f: np.savez(f, **arrays))


def load_state(path: Path, template):
    """(es_state, key, generation, best) from ``save_state``'s file; the template gives the tree."""
    import jax.numpy as jnp
    from flax import serialization

    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    tdict = serialization.to_state_dict(template)

    def fill(d, prefix):
        return {k: fill(v, f"{prefix}{k}/") if isinstance(v, dict) else jnp.asarray(arrays[f"es/{prefix}{k}"])
                for k, v in d.items()}

    try:
        state = serialization.from_state_dict(template, fill(tdict, ""))
    except KeyError as e:
        raise TuneError(f"{path}: not a state of this tune (missing {e})") from None
    best = {"u": arrays["best_u"], "objective": float(arrays["best_objective"]),
            "generation": int(arrays["best_generation"])}
    return state, jnp.asarray(arrays["key"]), int(arrays["generation"]), best


# ------------------------------------------------------------------------------- the loop
BASELINE = "baseline.parquet"


def evaluate_baseline(spec: TuneSpec, eng, out: Path, rep) -> dict:
    """The start gains (each gain's ``init``) on ``population`` draws of seeds, in one batch of
    the generations' shape (no new compilation): copy ``p`` walks the seeds and random settings of
    generation ``p`` (with ``resample``; else draw ``p``), so copy 0 meets generation 0's walkers.
    Rows to ``baseline.parquet``; returns the summary written into ``tune.json``."""
    from mjx_walk import sweep

    pop = spec.population
    vals = {g.name: np.full(pop, g.init) for g in spec.gains}
    draws = [generation_walkers(spec, p, draw=p) for p in range(pop)]
    t0 = time.perf_counter()
    res = eng.run(batch_params(eng, spec, draws, vals), spec.duration, record=0, stage=rep.stage)
    obj = objective(spec, res.rows, np.ones(pop, bool), np.zeros(pop))
    table = _generation_table(spec, -1, vals, obj, res.rows, draws)
    sweep.write_parquet_atomic(table, out / BASELINE)
    j = obj["objective"]
    row = {"objective_draw0": float(j[0]), "objective_median": float(np.median(j)),
           "objective_best": float(np.min(j)), "objective_worst": float(np.max(j)),
           "draws_all_up": int(obj["all_up"].sum()), "draws": pop,
           "walkers_up_share": float(obj["walkers_up"].sum() / spec.batch),
           "values": {g.name: g.init for g in spec.gains}, "wall_s": time.perf_counter() - t0}
    rep.line(f"baseline (the start gains on {pop} draws of the cases): objective on generation 0's "
             f"draw {row['objective_draw0']:.4g}, median {row['objective_median']:.4g}; all walkers "
             f"up in {row['draws_all_up']}/{pop} draws, {100 * row['walkers_up_share']:.0f} % of walkers up")
    return row


@dataclasses.dataclass
class TuneResult:
    out: Path
    generations_run: list[int]
    history: list[dict]
    best: dict  # {"u", "objective", "generation", "values"}
    config_path: Path
    wall_s: float


def _history_path(out: Path) -> Path:
    return out / "history.csv"


HISTORY_COLS = ("generation", "best", "median", "mean", "worst", "best_so_far", "sigma",
                "candidates_all_up", "walkers_up_share", "wall_s")


def _write_history(out: Path, hist: list[dict], gains: tuple[Gain, ...]) -> None:
    cols = list(HISTORY_COLS) + [f"best_{g.name}" for g in gains]
    lines = [",".join(cols)] + [",".join(_fmt(h.get(c)) for c in cols) for h in hist]
    write_text_atomic(_history_path(out), "\n".join(lines) + "\n")


def _fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return str(int(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return repr(float(v))


def read_history(out: str | os.PathLike) -> list[dict]:
    """The per-generation history (``history.csv``) as a list of dicts of floats."""
    import csv

    path = _history_path(Path(out))
    if not path.exists():
        return []
    ints = ("generation", "candidates_all_up")
    with open(path) as f:
        return [{k: (None if v == "" else int(v) if k in ints else float(v)) for k, v in r.items()}
                for r in csv.DictReader(f)]


def tuned_config_text(spec: TuneSpec, values: dict, out: Path, objective_value: float,
                      generation: int) -> str:
    """A config file: the base config (``extends``) with the tuned gains in ``[controller]``."""
    lines = [f"# Tuned by `mjx-walk tune` ({spec.name}): best candidate of generation {generation},",
             f"# objective {objective_value:.6g} (mjx_walk.tune: < {J_FALL:g} means every evaluation "
             "walker stayed up).",
             "# The tune's own scenario ([settings], cases) is in tune.json beside this file."]
    if spec.base_path is not None:
        rel = os.path.relpath(spec.base_path, out.resolve())
        lines.append(f'extends = {json.dumps(spec.base_path if rel.startswith("../../") else rel)}')
    lines.append("")
    lines.append("[controller]")
    for g in spec.gains:
        lines.append(f"{g.field} = {float(values[g.name])!r}")
    return "\n".join(lines) + "\n"


def _generation_table(spec: TuneSpec, g: int, vals: dict, obj: dict, rows: list[dict], walkers):
    """One row per evaluated walker: generation, candidate, gains, case, seed, objective, metrics.

    ``walkers``: the (case, config) list every candidate ran, or one such list per candidate."""
    import pyarrow as pa

    w = spec.walkers_per_candidate
    per = walkers if walkers and isinstance(walkers[0], list) else None
    cols: dict[str, list] = {"generation": [], "candidate": [], "case": [], "seed": []}
    for gname in vals:
        cols[gname] = []
    cols["objective"] = []
    keys = [k for k in rows[0] if k not in ("walker", "missing")] if rows else []
    for k in keys:
        cols[k] = []
    for i, r in enumerate(rows):
        p, j = divmod(i, w)
        ci, cfg = (per[p] if per is not None else walkers)[j]
        cols["generation"].append(g)
        cols["candidate"].append(p)
        cols["case"].append(spec.cases[ci].name)
        cols["seed"].append(cfg.scenario.seed)
        for gname, v in vals.items():
            cols[gname].append(float(v[p]))
        cols["objective"].append(float(obj["objective"][p]))
        for k in keys:
            v = r.get(k)
            cols[k].append(None if isinstance(v, float) and not math.isfinite(v) else v)
    return pa.table(cols)


def run_tune(spec: TuneSpec, out_dir: str | os.PathLike, resume: bool = False, engine=None,
             progress=None, devices=None,
             on_generation: Callable[[int, dict], None] | None = None) -> TuneResult:
    """Run (or resume) a tune into ``out_dir``; every generation is committed before the next.

    ``on_generation(g, history_row)`` is called after generation ``g`` is on disk (a test hook:
    raising there is a kill between generations). Raises :class:`TuneError` for a directory
    holding another tune, or ``--resume`` with nothing to resume.
    """
    import jax

    from mjx_walk import sweep
    from mjx_walk.progress import Reporter

    t_start = time.perf_counter()
    out = Path(out_dir)
    rep = progress if isinstance(progress, Reporter) else Reporter(progress, quiet=progress is None)
    mpath = out / MANIFEST
    digest = spec.digest()
    if resume and not (out / STATE_FILE).exists():
        raise TuneError(f"--resume: nothing to resume in {out} (no {STATE_FILE})")
    if not resume and mpath.exists():
        raise TuneError(f"{out} already holds a tune ({MANIFEST}); continue it with --resume or "
                        "choose another --out")
    (out / "generations").mkdir(parents=True, exist_ok=True)
    lock = sweep._lock(out)
    try:
        if resume:
            try:
                man = json.loads(mpath.read_text())
            except (OSError, ValueError) as e:
                raise TuneError(f"{mpath}: cannot read the tune's manifest: {e}") from None
            if man.get("digest") != digest:
                raise TuneError(f"{out} holds another tune (spec digest {man.get('digest')}, this "
                                f"spec {digest}); use another --out")
        else:
            man = {"format": FORMAT, "name": spec.name, "description": spec.description,
                   "digest": digest, "spec": spec.text, "base_path": spec.base_path,
                   "gains": [dataclasses.asdict(g) for g in spec.gains],
                   "cases": [{"name": c.name, "seeds": c.seeds, "set": c.settings,
                              "random": {k: list(v) for k, v in c.random.items()}} for c in spec.cases],
                   "population": spec.population, "generations": spec.generations,
                   "walkers_per_candidate": spec.walkers_per_candidate, "batch": spec.batch,
                   "duration_s": spec.duration, "versions": sweep.versions(),
                   "git": sweep.git_revision(), "sessions": []}
        man["sessions"].append({"started": sweep._now(), "pid": os.getpid(),
                                "device": [str(d) for d in jax.devices()], "resume": resume})
        sweep.write_json_atomic(mpath, man)

        es, es_params = make_es(spec)
        u0 = np.array([g.to_unit(g.init) for g in spec.gains], np.float32)
        template = es.init(jax.random.PRNGKey(0), jax.numpy.asarray(u0), es_params)
        if resume:
            state, key, g0, best = load_state(out / STATE_FILE, template)
            hist = [h for h in read_history(out) if h["generation"] < g0]
        else:
            key = jax.random.PRNGKey(spec.seed)
            key, k_init = jax.random.split(key)
            state = es.init(k_init, jax.numpy.asarray(u0), es_params)
            g0, best, hist = 0, {"u": u0.astype(np.float64), "objective": math.inf, "generation": -1}, []
            save_state(out / STATE_FILE, state, key, 0, best)  # resumable from here on

        eng = engine
        if eng is not None and (eng.cfg.robot != spec.base.robot or eng.cfg.sim != spec.base.sim):
            raise TuneError("the given engine was built for another robot/sim config")
        if g0 < spec.generations and eng is None:
            from mjx_walk.engine import Engine

            with rep.stage("building the model"):
                eng = Engine(spec.base, devices=devices)
        if spec.baseline and not (out / BASELINE).exists() and g0 < spec.generations:
            base_row = evaluate_baseline(spec, eng, out, rep)
            man = json.loads(mpath.read_text())
            man["baseline"] = base_row
            sweep.write_json_atomic(mpath, man)
        ran = []
        for g in range(g0, spec.generations):
            t0 = time.perf_counter()
            key, k_ask, k_tell = jax.random.split(key, 3)
            pop_u, state = es.ask(k_ask, state, es_params)
            u = np.asarray(pop_u, np.float64)
            vals, penalty = candidate_values(spec, u)
            valid = valid_candidates(spec, vals)
            walkers = generation_walkers(spec, g)
            safe = {n: np.where(valid, v, next(x.init for x in spec.gains if x.name == n))
                    for n, v in vals.items()}
            params = batch_params(eng, spec, walkers, safe)
            res = eng.run(params, spec.duration, record=0, stage=rep.stage)
            obj = objective(spec, res.rows, valid, penalty)
            fit = np.asarray(obj["objective"], np.float32)
            state, _ = es.tell(k_tell, pop_u, jax.numpy.asarray(fit), state, es_params)
            ib = int(np.argmin(obj["objective"]))
            if obj["objective"][ib] < best["objective"]:
                best = {"u": u[ib].copy(), "objective": float(obj["objective"][ib]), "generation": g}
            wall = time.perf_counter() - t0
            row = {"generation": g, "best": float(np.min(obj["objective"])),
                   "median": float(np.median(obj["objective"])), "mean": float(np.mean(obj["objective"])),
                   "worst": float(np.max(obj["objective"])), "best_so_far": best["objective"],
                   "sigma": float(np.asarray(state.std)), "candidates_all_up": int(obj["all_up"].sum()),
                   "walkers_up_share": float(obj["walkers_up"].sum() / spec.batch), "wall_s": wall}
            bvals = dict(zip([x.name for x in spec.gains],
                             [float(x.from_unit(best["u"][i])) for i, x in enumerate(spec.gains)]))
            row.update({f"best_{n}": v for n, v in bvals.items()})
            # commit order: the generation's rows, then the state (the commit point), then the
            # history and the tuned config (both rebuilt from the state on resume)
            sweep.write_parquet_atomic(_generation_table(spec, g, vals, obj, res.rows, walkers),
                                       out / "generations" / f"gen-{g:05d}.parquet")
            save_state(out / STATE_FILE, state, key, g + 1, best)
            hist.append(row)
            _write_history(out, hist, spec.gains)
            write_text_atomic(out / "tuned.toml",
                               tuned_config_text(spec, bvals, out, best["objective"], best["generation"]))
            ran.append(g)
            rep.line(f"generation {g + 1}/{spec.generations}: best {row['best']:.4g}  median "
                     f"{row['median']:.4g}  mean {row['mean']:.4g}  best so far {best['objective']:.4g}  "
                     f"sigma {row['sigma']:.3g}  all-up {row['candidates_all_up']}/{spec.population}  "
                     f"({wall:.1f} s)")
            if on_generation is not None:
                on_generation(g, row)
        man = json.loads(mpath.read_text())
        man["status"] = "complete"
        man["best"] = {"objective": best["objective"], "generation": best["generation"],
                       "values": {x.name: float(x.from_unit(best["u"][i])) for i, x in enumerate(spec.gains)}}
        man["updated"] = sweep._now()
        sweep.write_json_atomic(mpath, man)
    finally:
        lock.close()
    bvals = {x.name: float(x.from_unit(best["u"][i])) for i, x in enumerate(spec.gains)}
    return TuneResult(out=out, generations_run=ran, history=hist, best={**best, "values": bvals},
                      config_path=out / "tuned.toml", wall_s=time.perf_counter() - t_start)
