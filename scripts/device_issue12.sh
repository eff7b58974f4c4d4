#!/bin/bash
# Issue #12 on one GPU, in stages that each write their own files under $OUT (a stage cut off by
# the deadline loses only itself; a `run` stopped by SIGINT keeps the metrics so far).
# Through the device tool, with carry [".whl"] (scripts/device_pyarrow_wheel.sh for `sweep`):
#   DL=560 bash scripts/device_issue12.sh [stage ...]
# stages:
#   paper2ms   configs/paper_2ms.toml (paper-faithful, 2 ms), 4096 walkers x the 200 s scenario, timed
#   fast2ms    configs/paper_2ms_fast.toml (the same + the solver levers), the same run, timed
#   loops      scripts/bench_variants.py on paper_2ms_fast.toml at 4096: the tick loop's chunk as
#              99 + 1 ticks (peel) or one scan of 100 (scan); compile time and rate of each
#   fastbest   the fast2ms run with the loop that loops.json predicts fastest for the whole command
#              (compile + 100 000 ticks), from an empty program store: the first command's time
#   fastrerun  the same command again, loading the programs fastbest stored (in .mjxcache_run, kept
#              between commands while the machine stays up): a rerun's time
#   loops2     the same bench: scan unrolled by 2, and scan under XLA command buffers
#   k1k2       sweeps/k1k2.toml: 16 x 16 push gains x 16 seeds = 4096 walkers x 40 s (paper.toml, 1 ms;
#              from standing still with the hand, as paper.toml starts since 2026-12-18)
#   k1k2kick   the same map from the 0.69 m/s kick (the start of the earlier maps)
#   paper1ms   configs/paper.toml (1 ms), 4096 walkers x the 200 s scenario
#   ab         scripts/ab_switches.py: every variant x 16 seeds x the 200 s scenario (paper.toml)
source "$(dirname "$0")/device_prelude.sh"
for st in ${*:-paper2ms k1k2}; do
  if (( $(left) < 40 )); then stamp "skip $st (deadline)"; continue; fi
  stamp "start $st"
  case $st in
    paper2ms)
      timeout -s INT $(tmo 480) python3 -m mjx_walk run configs/paper_2ms.toml --walkers 4096 \
        --set scenario.init_noise=0.01 --quiet --out "$OUT/paper2ms_4096" > "$OUT/paper2ms_4096.log" 2>&1
      tail -4 "$OUT/paper2ms_4096.log" | tee -a "$OUT/stages.log" ;;
    fast2ms)
      timeout -s INT $(tmo 480) python3 -m mjx_walk run configs/paper_2ms_fast.toml --walkers 4096 \
        --set scenario.init_noise=0.01 --quiet --out "$OUT/fast2ms_4096" > "$OUT/fast2ms_4096.log" 2>&1
      tail -4 "$OUT/fast2ms_4096.log" | tee -a "$OUT/stages.log" ;;
    loops)
      timeout -s INT $(tmo 300) python3 scripts/bench_variants.py configs/paper_2ms_fast.toml --walkers 4096 \
        --steps 1000 --repeats 3 --only scan,peel --json "$OUT/loops.json" > "$OUT/loops.log" 2>&1
      tail -4 "$OUT/loops.log" | tee -a "$OUT/stages.log" ;;
    fastbest|fastrerun)
      # the loop with the least predicted command time (compile + the run's 100 000 ticks)
      # (BEST, if set, names the --set flags instead: fastrerun in a later command has no loops.json)
      best=${BEST:-$(python3 -c "
import json, sys
try: rows = json.load(open('$OUT/loops.json'))['rows']
except Exception: rows = []
rows.sort(key=lambda r: r['compile_s'] + 4096 * 100000 / r['rate'])
print(' '.join('--set ' + s for s in rows[0]['sets']) if rows else '--set sim.tick_loop=\"scan\"')")}
      stamp "$st: $best"
      eval timeout -s INT $(tmo 480) env MJX_WALK_CACHE=$PWD/.mjxcache_run python3 -m mjx_walk run \
        configs/paper_2ms_fast.toml --walkers 4096 --set scenario.init_noise=0.01 $best --quiet \
        --out "$OUT/${st}_4096" > "$OUT/${st}_4096.log" 2>&1
      tail -4 "$OUT/${st}_4096.log" | tee -a "$OUT/stages.log" ;;
    loops2)
      timeout -s INT $(tmo 200) python3 scripts/bench_variants.py configs/paper_2ms_fast.toml --walkers 4096 \
        --steps 1000 --repeats 3 --only scan,scan_unroll2 --json "$OUT/loops2.json" > "$OUT/loops2.log" 2>&1
      tail -4 "$OUT/loops2.log" | tee -a "$OUT/stages.log"
      timeout -s INT $(tmo 150) python3 scripts/bench_variants.py configs/paper_2ms_fast.toml --walkers 4096 \
        --steps 1000 --repeats 3 --only scan \
        --xla-flags="--xla_gpu_enable_command_buffer=FUSION,CUBLAS,CUSTOM_CALL,WHILE,CONDITIONAL --xla_gpu_graph_min_graph_size=1" \
        --json "$OUT/loops_cmdbuf.json" > "$OUT/loops_cmdbuf.log" 2>&1
      tail -4 "$OUT/loops_cmdbuf.log" | tee -a "$OUT/stages.log" ;;
    paper1ms)
      timeout -s INT $(tmo 560) python3 -m mjx_walk run configs/paper.toml --walkers 4096 \
        --set scenario.init_noise=0.01 --quiet --out "$OUT/paper1ms_4096" > "$OUT/paper1ms_4096.log" 2>&1
      tail -4 "$OUT/paper1ms_4096.log" | tee -a "$OUT/stages.log" ;;
    k1k2)
      timeout -s INT $(tmo 400) python3 -m mjx_walk sweep sweeps/k1k2.toml --out "$OUT/k1k2" --quiet \
        > "$OUT/k1k2.log" 2>&1
      tail -3 "$OUT/k1k2.log" | tee -a "$OUT/stages.log" ;;
    k1k2kick)
      timeout -s INT $(tmo 400) python3 -m mjx_walk sweep sweeps/k1k2.toml --base configs/paper_kick.toml \
        --out "$OUT/k1k2_kick" --quiet > "$OUT/k1k2_kick.log" 2>&1
      tail -3 "$OUT/k1k2_kick.log" | tee -a "$OUT/stages.log" ;;
    ab)
      timeout -s INT $(tmo 560) python3 scripts/ab_switches.py configs/paper.toml --seeds 16 --duration 200 \
        --set scenario.init_noise=0.01 --progress --out "$OUT/ab_200s" > "$OUT/ab.log" 2>&1
      tail -3 "$OUT/ab.log" | tee -a "$OUT/stages.log" ;;
    *) stamp "unknown stage $st" ;;
  esac
  stamp "end $st rc=$?"
done
find "$OUT" -name trajectory.npz -size +40M -delete
pack_out
