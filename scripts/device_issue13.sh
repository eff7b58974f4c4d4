#!/bin/bash
# Issue #13 on one GPU, in stages that each write their own files under $OUT (a stage cut off by
# the deadline loses only itself; the tune, stopped by SIGINT, keeps its finished generations and
# resumes from them). Through the device tool, with carry [".whl"] (evosax and its imports added to
# .whl by the commands in docs/tune.md):
#   DL=560 OUT=$OUT bash scripts/device_issue13.sh [stage ...]
# stages:
#   tune         mjx-walk tune $TUNE_SPEC (default sweeps/tune_speed_range.toml: 3904 walkers x 15 s
#                a generation) into $OUT/tune_speed, with $TUNE_SETS (e.g. --set sim.impl=warp), stopped
#                by SIGINT after TUNE_S seconds (default 400; the finished generations are kept)
#   range        sweeps/speed_range.toml for paper.toml and (--base) configs/tuned.toml
#   push         sweeps/push.toml, the same two
#   pushphase    sweeps/push_phase.toml (pushes at 8 phases of a stride, 4 directions), the same two
#   robust       sweeps/robust_*.toml (friction, masses, leg length, slope; or those named in $ROBUST),
#                the same two, one after the other (nine processes at once on one H200 finished
#                no sweep in 400 s, 2026-12-23)
#   kvf          sweeps/kvf_speed.toml, the same two
#   specs        the sweeps named in $SPECS (e.g. SPECS="yaw_slip_range"), the same two
# configs/tuned.toml: taken from $OUT/tune_speed/tuned.toml when the tune ran in this call, else
# from $TUNED (a tuned.toml brought back from an earlier call) or the committed file; its
# `extends` is pointed at the same-named file in configs/.
# IMPL=warp: the maps run on MuJoCo Warp (configs/*_warp.toml made here: the config + sim.impl),
# for which warp-lang must be installed (scripts/warp_wheel_parts.sh); WHICH="paper tuned" (default)
# names the configs a map runs for.
NEEDS_EVOSAX=1
source "$(dirname "$0")/device_prelude.sh"
use_tuned() {
  local src=${1:-}
  if [[ -n "$src" && -f "$src" ]]; then
    sed -E 's#^extends = "(.*/)?([^/"]+)"#extends = "\2"#' "$src" > configs/tuned.toml
    cp configs/tuned.toml "$OUT/tuned.toml"
  fi
}
use_tuned "${TUNED:-}"
base_of() {  # base_of SPEC paper|tuned: a map's --base arguments ("paper": the spec's own base)
  local name=$2
  [[ $name == paper ]] && name=$(sed -nE 's#^base = "\.\./configs/([^"]+)\.toml".*#\1#p' "sweeps/$1.toml")
  [[ $2 == paper && ${IMPL:-jax} != warp ]] && return 0
  local cfg=configs/$name.toml
  if [[ ${IMPL:-jax} == warp ]]; then
    printf 'extends = "%s.toml"\n[sim]\nimpl = "warp"\n' "$name" > "configs/${name}_warp.toml"; cfg=configs/${name}_warp.toml
  fi
  echo --base "$cfg"
}
for st in ${*:-tune range}; do
  if (( $(left) < 40 )); then stamp "skip $st (deadline)"; continue; fi
  stamp "start $st"
  case $st in
    tune)
      timeout -s INT $(tmo ${TUNE_S:-400}) python3 -m mjx_walk tune ${TUNE_SPEC:-sweeps/tune_speed_range.toml} \
        ${TUNE_SETS:-} --out "$OUT/tune_speed" > "$OUT/tune_speed.log" 2>&1
      tail -25 "$OUT/tune_speed.log" | tee -a "$OUT/stages.log"
      use_tuned "$OUT/tune_speed/tuned.toml" ;;
    range|push|pushphase|robust|kvf|specs)
      case $st in range) specs=speed_range ;; push) specs=push ;; pushphase) specs=push_phase ;; kvf) specs=kvf_speed ;;
        specs) specs=${SPECS:?SPECS names the sweeps of stage specs} ;;
        robust) specs=${ROBUST:-"robust_friction robust_torso_mass robust_leg_mass robust_leg_length robust_slope"} ;; esac
      for s in $specs; do
        for which in ${WHICH:-paper tuned}; do
          [[ $which == tuned && ! -f configs/tuned.toml ]] && continue
          base=($(base_of $s $which))
          timeout -s INT $(tmo ${SWEEP_S:-200}) python3 -m mjx_walk sweep sweeps/$s.toml "${base[@]}" --out "$OUT/${s}_$which" \
            --quiet > "$OUT/${s}_$which.log" 2>&1
          tail -2 "$OUT/${s}_$which.log" | tee -a "$OUT/stages.log"
        done
      done ;;
    *) stamp "unknown stage $st" ;;
  esac
  stamp "end $st rc=$?"
done
pack_out
