"""``mjx-walk tune``: a tune spec (:mod:`.spec`: gains in a box, cases, CMA-ES options) and the
search (:mod:`.run`: CMA-ES from evosax, one batched rollout a generation, resumable)."""

from mjx_walk.tune.run import (BASELINE, J_FALL, J_INVALID, TERM_CLIP, TuneResult, batch_params,
                               candidate_values, evaluate_baseline, generation_walkers, load_state,
                               make_es, objective, read_history, run_tune, save_state, speed_bar_miss,
                               tuned_config_text, valid_candidates, walker_lost)
from mjx_walk.tune.spec import (FORMAT, MANIFEST, MAX_TUNE_WALKERS, STATE_FILE, Case, Gain,
                                TuneError, TuneSpec, TuneSpecError, load_tune_spec, parse_tune_spec)

__all__ = ["BASELINE", "J_FALL", "J_INVALID", "TERM_CLIP", "TuneResult", "batch_params",
           "candidate_values", "evaluate_baseline", "generation_walkers", "load_state", "make_es",
           "objective", "read_history", "run_tune", "save_state", "speed_bar_miss", "tuned_config_text",
           "valid_candidates", "walker_lost", "FORMAT", "MANIFEST", "MAX_TUNE_WALKERS",
           "STATE_FILE", "Case", "Gain", "TuneError", "TuneSpec", "TuneSpecError",
           "load_tune_spec", "parse_tune_spec"]
