"""Parameter sweeps: a TOML spec (:mod:`.spec`) expands to walkers; :mod:`.run` runs chunks of
them through one compiled rollout into a results directory (:mod:`.store`: one Parquet row per
walker, a manifest, resumable); :mod:`.select` chooses rows of it again (``view``)."""

from mjx_walk.sweep.run import DEFAULT_BATCH, SweepResult, chunk_params, run_sweep
from mjx_walk.sweep.spec import (PSEUDO, Axis, Spec, SpecError, Walker, apply_values,
                                 check_axis_name, flatten, load_base, load_spec, parse_spec,
                                 spec_header, uses_variations)
from mjx_walk.sweep.store import (COMMIT_DELAY_ENV, LOCK_NAME, QUARANTINE, RunDir, SweepError,
                                  SweepStore, new_manifest, read_rows, rows_table,
                                  write_parquet_atomic)

__all__ = ["DEFAULT_BATCH", "SweepResult", "chunk_params", "run_sweep", "PSEUDO", "Axis", "Spec",
           "SpecError", "Walker", "apply_values", "check_axis_name", "flatten", "load_base",
           "load_spec", "parse_spec", "spec_header", "uses_variations", "COMMIT_DELAY_ENV",
           "LOCK_NAME", "QUARANTINE", "RunDir", "SweepError", "SweepStore", "new_manifest",
           "read_rows", "rows_table", "write_parquet_atomic"]
