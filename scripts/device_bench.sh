#!/usr/bin/env bash
# Issue #6 measurements on the GPU machine, in stages that each write their own files under
# $OUT (so a stage cut off by its time limit loses only itself). Run through the device tool
# with carry [".whl"] (MuJoCo/MJX wheels + scripts/device_pyarrow_wheel.sh):
#   bash scripts/device_bench.sh [stage ...]     stages: bench variants big scenario warm precision scenario1ms
# Each call stops its stages DEADLINE_S (570) seconds after it starts.
set -u
python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target /tmp/site .whl/*.whl \
  2>/dev/null
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1 MJX_WALK_CACHE=/tmp/jaxcache
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
stamp() { echo "[$(date +%T)] $*" | tee -a "$OUT/stages.log"; }
# Every stage fits the call: DEADLINE_S (default 570) seconds after the start, the rest is skipped.
T0=$(date +%s); DEADLINE_S=${DEADLINE_S:-570}
left() { echo $(( T0 + DEADLINE_S - $(date +%s) )); }
tmo() {  # tmo MAX: the smaller of MAX and the seconds left before the deadline (>= 1)
  local l; l=$(left); (( l > $1 )) && l=$1; (( l < 1 )) && l=1; echo "$l"; }
nvidia-smi --query-gpu=name,memory.total,clocks.sm --format=csv,noheader | tee "$OUT/card.txt"
stages=${*:-bench variants big}
for st in $stages; do
  if (( $(left) < 30 )); then stamp "skip $st (deadline)"; continue; fi
  stamp "start $st"
  case $st in
    bench)  # whole walker vs physics vs stock vs mujoco.batch at 4096, cold JIT (warm start: stage warm)
      timeout $(tmo 300) python3 -m mjx_walk bench configs/paper_kick.toml --walkers 4096 --steps 200 --repeats 5 \
        --cpu-peer --no-warm --json "$OUT/bench4096.json" --append "$OUT/rows.md" > "$OUT/bench4096.log" 2>&1 ;;
    variants)  # solver/engine levers as ratios to base, one process; then XLA's Triton GEMM flag
      timeout $(tmo 330) python3 scripts/bench_variants.py configs/paper_kick.toml --walkers 4096 --steps 200 \
        --repeats 5 --only base,euler_nodamp,ls2,limits_legs,combo,unroll2,dt2ms \
        --json "$OUT/variants.json" > "$OUT/variants.log" 2>&1 || stamp "variants rc=$?"
      timeout $(tmo 120) python3 scripts/bench_variants.py configs/paper_kick.toml --walkers 4096 --steps 200 \
        --repeats 5 --only base,combo --xla-flags=--xla_gpu_triton_gemm_any=true \
        --json "$OUT/variants_triton.json" > "$OUT/variants_triton.log" 2>&1 ;;
    big)  # large batches, whole walker + physics (the CLI turns XLA's autotuner off: it stalled
          # compiles at 32768; parameters are built on the host since the walker stalled there)
      for n in 32768 65536; do
        stamp "big $n"
        timeout $(tmo 200) python3 -m mjx_walk bench configs/paper_kick.toml --walkers $n --steps 50 --repeats 3 \
          --no-stock --no-warm --json "$OUT/bench$n.json" > "$OUT/bench$n.log" 2>&1 || stamp "big $n rc=$?"
      done ;;
    scenario)  # the paper's 200 s scenario, 4096 walkers (target <= 5 min), on the 2 ms model
      timeout $(tmo 400) python3 -m mjx_walk run configs/paper_2ms.toml --walkers 4096 --out "$OUT/paper2ms_4096" \
        > "$OUT/paper2ms_4096.log" 2>&1 || stamp "scenario rc=$?" ;;
    warm)  # first control tick of four fresh processes, 4096 walkers: JAX's cache filled, read;
           # stored executables written (fresh compile), loaded. One JSON line each, as it ends.
      timeout $(tmo 260) python3 -c "from mjx_walk import bench; import json
for name, ex in (('first', False), ('jax_cache', False), ('exec_store', True), ('exec_cache', True)):
    print(json.dumps({name: bench.warm_start_seconds('configs/paper_2ms.toml', [], 4096, exec_cache=ex)}), flush=True)" \
        > "$OUT/warm.log" 2>&1 || stamp "warm rc=$?" ;;
    precision)  # is TF32 what broke the GPU walk? 1024 walkers x 100 s of the 2 ms scenario, both ways
      for pr in default highest; do
        timeout $(tmo 250) python3 -m mjx_walk run configs/paper_2ms.toml --walkers 1024 --duration 100 \
          --set scenario.init_noise=0.01 --set "sim.matmul_precision=\"$pr\"" --out "$OUT/prec_$pr" \
          > "$OUT/prec_$pr.log" 2>&1 || stamp "precision $pr rc=$?"
        grep "walkers standing" "$OUT/prec_$pr.log" | tee -a "$OUT/stages.log"
      done ;;
    scenario1ms)  # the same on the 1 ms model (projected ~8 min: over the per-call limit)
      timeout $(tmo 580) python3 -m mjx_walk run configs/paper.toml --walkers 4096 --out "$OUT/paper4096" \
        > "$OUT/paper4096.log" 2>&1 ;;
    *) stamp "unknown stage $st" ;;
  esac
  stamp "end $st rc=$?"
done
grep -h "device:\|M/s\|^ *[0-9]" "$OUT"/*.log 2>/dev/null | tail -30
