"""``mjx-walk tune``: CMA-ES (evosax) over a spec's gains, one batched rollout a generation.

Every generation, the whole population times every case's seeds is one batch of walkers through
one compiled rollout.
The staged objective (minimised; ``objective``) ranks any candidate that loses a walker below
any candidate whose walkers all stay up:

- a walker falls (or diverges): ``J = 10 + 10 * lost`` with ``lost`` the mean share of the
  scenario's time lost over its walkers, in (0, 1], so ``J`` in (10, 20]: the longer it walks,
  the better; with ``[objective] speed_with_falls`` = w > 0, plus w times the survivors' terms
  below averaged over the candidate's walkers that stayed up (at most 4.9), so a search whose
  every candidate loses a walker (hard pushes) still scores the speed of the walkers that stand;
- with ``[objective] bar_miss_as_fall`` = m > 0, a walker that stands but misses its speed bar
  counts as lost ``m * speed_bar_miss`` of the scenario (in [0, 1]), as if it had fallen that
  late: a candidate whose tracking walkers leave the bar ranks with those that lose walkers, so
  a push tune cannot buy survival with the speed regulation (a case with ``bar = [1, 1]``, such as a
  pushed one, misses only past 100 % error);
- all up: ``J = w_rms * mean RMS step-speed error + w_max * mean worst-step error + w_cot * mean
  cost of transport + w_bar * mean speed_bar_miss + w_yaw * mean pelvis_yaw_max`` (each metric
  clipped to [0, 3], ``J`` kept below 10; ``speed_bar_miss``, in [0, 1] a walker, is a soft count
  of the walkers outside the speed bar; ``pelvis_yaw_max``, rad, the largest heading error of the
  pelvis in the steady window: a gait whose stance foot spins, twisting the pelvis, pays for it);
- a candidate whose gains the config refuses (``ControllerConfig.validate``): ``J = 25``.

CMA-ES searches ``u`` in the unit box per gain (``value = min + u (max - min)``, or the same on
``log``); a candidate outside the box is evaluated at the box's edge and pays ``box_penalty``
times its squared distance to it. State (the evosax CMA-ES state, the PRNG key, the generation)
is written atomically after every generation; ``--resume`` continues bit for bit, since each
generation's batch (walkers, seeds, layout) is a function of the spec and the generation alone.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from pathlib import Path
from typing import Callable

import numpy as np

from mjx_walk import configio, sweep
from mjx_walk.atomic import write_atomic, write_text_atomic
from mjx_walk.provenance import git_revision, versions
from mjx_walk.config import Config
from mjx_walk.sweep.store import now
from mjx_walk.tune.spec import FALLS_KEY, FORMAT, MANIFEST, MISS_KEY, OBJECTIVE_TERMS, STATE_FILE, Gain, TuneError, TuneSpec

J_FALL = 10.0  # objective floor of a candidate that loses a walker
J_INVALID = 25.0  # objective of a candidate whose gains the config refuses
TERM_CLIP = 3.0  # each survivor term clipped to [0, 3]
FALLS_TERMS_MAX = 4.9  # speed_with_falls: the most its part adds to J_FALL + 10 lost (<= 20), so J < J_INVALID

# ------------------------------------------------------------------------------ evaluation
def generation_walkers(spec: TuneSpec, generation: int, draw: int | None = None) -> list[tuple[int, Config]]:
    """The walkers each candidate runs in ``generation``: (case index, config) with its seed and
    random settings; the same for every candidate (common random numbers). ``draw`` picks the
    draw of seeds and random settings instead (default: the generation's when ``resample``, else
    draw 0)."""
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


def walker_lost(results, duration: float) -> np.ndarray:
    """Share of the scenario each walker did not walk (0: stayed up; diverged counts as fallen)."""
    t = np.where(results["diverged"], results["t_diverged"], np.nan)
    t = np.where(results["fell"], np.fmin(t, results["t_fall"]), t)
    return np.where(np.isnan(t), 0.0, np.clip(1.0 - t / duration, 1e-6, 1.0))


def speed_bar_miss(rms, worst, bar_rms, bar_max):
    """How far each walker misses the speed bar, in [0, 1]: half of its RMS step-speed error's
    excess over ``bar_rms`` plus half of its worst step's over ``bar_max``, each relative to the bar
    and clipped to [0, 1] (0: within the bar; 1: at least twice the bar on both). A soft count of
    the walkers outside the bar: a walker far outside counts 1 however far, so the cases no gain
    set brings near the bar do not outweigh the ones it nearly meets."""
    def excess(e, b):
        return np.clip(np.asarray(e, np.float64) / b - 1.0, 0.0, 1.0)
    return 0.5 * excess(rms, bar_rms) + 0.5 * excess(worst, bar_max)


def objective(spec: TuneSpec, results, valid: np.ndarray, penalty: np.ndarray) -> dict:
    """Staged objective per candidate (see the module docstring) and its parts, arrays (P,);
    ``results``: the generation's ``metrics.Results`` (candidate-major)."""
    pop, w = spec.population, spec.walkers_per_candidate
    lost = walker_lost(results, spec.duration).reshape(pop, w)

    def col(key):
        a = np.asarray(results[key], np.float64)
        return np.clip(np.where(np.isfinite(a), a, TERM_CLIP), 0.0, TERM_CLIP).reshape(pop, w)

    per_walker = {k: col(k) for k in OBJECTIVE_TERMS if k != "speed_bar_miss"}
    bar_rms, bar_max = spec.walker_bars()  # per walker: its case's bar, else the spec's
    per_walker["speed_bar_miss"] = speed_bar_miss(per_walker["speed_err_rms"], per_walker["speed_err_max"],
                                                  bar_rms[None, :], bar_max[None, :])
    terms = {k: v.mean(axis=1) for k, v in per_walker.items()}
    surv = sum(spec.weights.get(k, 0.0) * terms[k] for k in OBJECTIVE_TERMS)
    standing = lost == 0  # (P, W): neither fell nor diverged
    w_miss = spec.weights.get(MISS_KEY, 0.0)
    if w_miss > 0.0:  # a standing walker outside its bar: lost as much as it misses (a fall keeps its time)
        lost = np.where(standing, np.clip(w_miss * per_walker["speed_bar_miss"], 0.0, 1.0), lost)
    stayed = lost == 0  # (P, W): stood (and, with bar_miss_as_fall, tracked within its bar)
    up = stayed.all(axis=1)
    j_fall = J_FALL + 10.0 * lost.mean(axis=1)
    w_falls = spec.weights.get(FALLS_KEY, 0.0)
    if w_falls > 0.0:  # the survivors' own terms, averaged over the walkers that stayed up
        n_up = np.maximum(stayed.sum(axis=1), 1)
        surv_up = sum(spec.weights.get(k, 0.0) * np.where(stayed, v, 0.0).sum(axis=1) / n_up
                      for k, v in per_walker.items())
        j_fall = j_fall + np.clip(w_falls * surv_up, 0.0, FALLS_TERMS_MAX)
    j = np.where(up, np.minimum(surv, J_FALL - 1e-3), j_fall)
    j = np.where(valid, j, J_INVALID) + penalty
    return {"objective": j, "lost": lost.mean(axis=1), "all_up": up,
            "walkers_up": standing.sum(axis=1), **terms}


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
    pop = spec.population
    vals = {g.name: np.full(pop, g.init) for g in spec.gains}
    draws = [generation_walkers(spec, p, draw=p) for p in range(pop)]
    t0 = time.perf_counter()
    res = eng.run(batch_params(eng, spec, draws, vals), spec.duration, record=0, stage=rep.stage)
    obj = objective(spec, res.metrics, np.ones(pop, bool), np.zeros(pop))
    table = _generation_table(spec, -1, vals, obj, res.metrics, draws)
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


def _generation_table(spec: TuneSpec, g: int, vals: dict, obj: dict, results, walkers):
    """One row per evaluated walker: generation, candidate, gains, case, seed, objective, metrics
    (non-finite values as nulls).

    ``walkers``: the (case, config) list every candidate ran, or one such list per candidate."""
    import pyarrow as pa

    w, n = spec.walkers_per_candidate, len(results)
    per = walkers if walkers and isinstance(walkers[0], list) else None
    cand = np.arange(n) // w
    pairs = [(per[p] if per is not None else walkers)[i % w] for i, p in enumerate(cand)]
    cols = {"generation": pa.array(np.full(n, g), pa.int64()), "candidate": pa.array(cand, pa.int64()),
            "case": pa.array([spec.cases[ci].name for ci, _ in pairs], pa.string()),
            "seed": pa.array([cfg.scenario.seed for _, cfg in pairs], pa.int64())}
    for gname, v in vals.items():
        cols[gname] = pa.array(np.asarray(v, np.float64)[cand])
    cols["objective"] = pa.array(np.asarray(obj["objective"], np.float64)[cand])
    for f, arr in zip(*results.arrow_columns(skip=("walker", "missing"), nonfinite_null=True)):
        cols[f.name] = arr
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
    rdir = sweep.RunDir(out, MANIFEST, TuneError, "tune")
    lock = rdir.lock()
    try:
        if resume:
            man = rdir.read_manifest()
            why = spec.resume_mismatch(man)
            if why:
                raise TuneError(f"{out} holds another tune ({why}); use another --out")
            man.setdefault("base_fields", spec.base_fields())
        else:
            man = {"format": FORMAT, "name": spec.name, "description": spec.description,
                   "digest": digest, "spec": spec.text, "base_path": spec.base_path,
                   "base_fields": spec.base_fields(),
                   "overrides": list(spec.overrides),
                   "gains": [dataclasses.asdict(g) for g in spec.gains],
                   "cases": [{"name": c.name, "seeds": c.seeds, "set": c.settings,
                              "random": {k: list(v) for k, v in c.random.items()}} for c in spec.cases],
                   "population": spec.population, "generations": spec.generations,
                   "walkers_per_candidate": spec.walkers_per_candidate, "batch": spec.batch,
                   "duration_s": spec.duration, "versions": versions(),
                   "git": git_revision(), "sessions": []}
        man["sessions"].append({"started": now(), "pid": os.getpid(),
                                "device": [str(d) for d in jax.devices()], "resume": resume})
        rdir.write_manifest(man)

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
            man["baseline"] = base_row
            rdir.write_manifest(man)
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
            obj = objective(spec, res.metrics, valid, penalty)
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
            sweep.write_parquet_atomic(_generation_table(spec, g, vals, obj, res.metrics, walkers),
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
        man["status"] = "complete"
        man["best"] = {"objective": best["objective"], "generation": best["generation"],
                       "values": {x.name: float(x.from_unit(best["u"][i])) for i, x in enumerate(spec.gains)}}
        rdir.write_manifest(man)
    finally:
        lock.close()
    bvals = {x.name: float(x.from_unit(best["u"][i])) for i, x in enumerate(spec.gains)}
    return TuneResult(out=out, generations_run=ran, history=hist, best={**best, "values": bvals},
                      config_path=out / "tuned.toml", wall_s=time.perf_counter() - t_start)
