#!/bin/bash
# Issue #15 on one GPU, in stages that each write their own files under $OUT (a stage cut off by
# the deadline loses only itself). Through the device tool, with carry [".whl"] the first time;
# Warp stages need warp-lang, brought in parts before (scripts/warp_wheel_parts.sh: one call per
# part, back to back, then `install`):
#   DL=560 OUT=$OUT bash scripts/device_issue15.sh [stage ...]
# stages (each `mjx-walk bench` row: physics alone, the whole walker, the stock MJX humanoid):
#   jax        the JAX backend at 4096 (with mujoco.batch on every CPU core) and 32768,65536
#              (jax4096, jaxbig: one of the two; jaxphys: physics alone + stock at 8k/32k/65k)
#   warp       the same on MuJoCo Warp (sim.impl = "warp"; warp4096, warpbig, warpphys)
# The Warp wheel in three calls (WHL=.whl-bench: the wheels less pyarrow, 18-21 MiB, beside part 1;
# made here by `mkdir -p .whl-bench && cp .whl/*.whl .whl-bench/ && rm .whl-bench/pyarrow-*`):
#   bash scripts/warp_wheel_parts.sh split WHEEL 36      (here: parts of 36, 53, 53 MiB)
#   carry [".whl-bench", ".warp/p1"]: bash scripts/warp_wheel_parts.sh stash 1 && WHL=.whl-bench ... jax4096
#   carry [".warp/p2"]: bash scripts/warp_wheel_parts.sh stash 2
#   carry [".warp/p3"] (alone: with .whl-bench it is over the 64 MiB a call carries; .whl-bench stays on
#   the machine from the first call): bash scripts/warp_wheel_parts.sh stash 3 && \
#                       bash scripts/warp_wheel_parts.sh install && WHL=.whl-bench ... warp jaxbig
# Done so on 2026-12-20 (H200): warpphys with WALKERS_PHYS=8192, then 32768,65536, then warpbig with
# WALKERS_BIG=32768 (docs/benchmarks.md, "MuJoCo Warp on the GPU").
#   levers     scripts/bench_variants.py: base, the stacked levers (combo), unroll 2/4, at 4096;
#              then base and combo with XLA command buffers and Triton GEMM
#   scenario   the paper's 200 s scenario, 4096 walkers, on Warp ($SCEN_SETS adds --set's)
#   warm       first control tick of four fresh processes (JAX cache, stored executables), 4096
#              ($WARM_RUNS: some of first,jax_cache,exec_store,exec_cache)
# $WALKERS_BIG (default 32768,65536): the large batch sizes of jax/warp.
source "$(dirname "$0")/device_prelude.sh"
# The timed rows run paper.toml's walk from the kick (paper_kick.toml: the start of every earlier
# row in docs/benchmarks.md; paper.toml starts standing since 2026-12-18), so the ratios compare.
BENCH_CFG=${BENCH_CFG:-configs/paper_kick.toml}
WARP=(--set 'sim.impl="warp"')
bench_small() {  # bench_small NAME [--set ...]: 4096 walkers, with mujoco.batch on every CPU core
  local name=$1; shift          # (CPU_PEER=0: without it, when an earlier stage of the call timed it)
  local peer=--cpu-peer; [[ ${CPU_PEER:-1} == 0 ]] && peer=
  timeout -s INT $(tmo 200) python3 -m mjx_walk bench $BENCH_CFG "$@" --walkers 4096 --steps 200 \
    --repeats 5 $peer --no-warm --json "$OUT/${name}_4096.json" > "$OUT/${name}_4096.log" 2>&1
  stamp "$name 4096 rc=$?"; grep -A3 "walkers  " "$OUT/${name}_4096.log" | tee -a "$OUT/stages.log"
}
bench_big() {  # bench_big NAME [--set ...]: the large batches ($WALKERS_BIG)
  local name=$1; shift
  timeout -s INT $(tmo 300) python3 -m mjx_walk bench $BENCH_CFG "$@" --walkers ${WALKERS_BIG:-32768,65536} \
    --steps 50 --repeats 3 --no-warm --json "$OUT/${name}_big.json" > "$OUT/${name}_big.log" 2>&1
  stamp "$name big rc=$?"; grep -A3 "walkers  " "$OUT/${name}_big.log" | tee -a "$OUT/stages.log"
}
bench_phys() {  # bench_phys NAME [--set ...]: physics alone and the stock humanoid, 8192/32768/65536
  local name=$1; shift
  timeout -s INT $(tmo 300) python3 -m mjx_walk bench $BENCH_CFG "$@" --physics-only \
    --walkers ${WALKERS_PHYS:-8192,32768,65536} --steps 100 --repeats 3 --no-warm \
    --json "$OUT/${name}_phys.json" > "$OUT/${name}_phys.log" 2>&1
  stamp "$name phys rc=$?"; grep -A4 "walkers  " "$OUT/${name}_phys.log" | tee -a "$OUT/stages.log"
}
warp_version() { python3 -c "import warp; print('warp', warp.__version__)" 2>&1 | tail -1 | tee -a "$OUT/card.txt"; }
for st in ${*:-jax}; do
  if (( $(left) < 40 )); then stamp "skip $st (deadline)"; continue; fi
  stamp "start $st"
  case $st in
    jax) bench_small jax; bench_big jax ;;
    jax4096) bench_small jax ;;
    jaxphys) bench_phys jax ;;
    warpphys) warp_version; bench_phys warp "${WARP[@]}" ;;
    jaxbig) bench_big jax ;;
    warp) warp_version; bench_small warp "${WARP[@]}"; bench_big warp "${WARP[@]}" ;;
    warp4096) warp_version; bench_small warp "${WARP[@]}" ;;
    warpbig) warp_version; bench_big warp "${WARP[@]}" ;;
    levers)
      timeout -s INT $(tmo 300) python3 scripts/bench_variants.py $BENCH_CFG --walkers 4096 --steps 200 \
        --repeats 5 --only base,combo,unroll2 --json "$OUT/levers.json" > "$OUT/levers.log" 2>&1
      tail -6 "$OUT/levers.log" | tee -a "$OUT/stages.log"
      timeout -s INT $(tmo 200) python3 scripts/bench_variants.py $BENCH_CFG --walkers 4096 --steps 200 \
        --repeats 5 --only base,combo \
        --xla-flags="--xla_gpu_enable_command_buffer=FUSION,CUBLAS,CUSTOM_CALL,WHILE,CONDITIONAL --xla_gpu_graph_min_graph_size=1 --xla_gpu_triton_gemm_any=true" \
        --json "$OUT/levers_flags.json" > "$OUT/levers_flags.log" 2>&1
      tail -4 "$OUT/levers_flags.log" | tee -a "$OUT/stages.log" ;;
    scenario)
      timeout -s INT $(tmo 480) python3 -m mjx_walk run configs/paper.toml --walkers 4096 "${WARP[@]}" \
        --set scenario.init_noise=0.01 ${SCEN_SETS:-} --quiet --out "$OUT/paper_warp_4096" \
        > "$OUT/paper_warp_4096.log" 2>&1
      stamp "scenario rc=$?"; tail -6 "$OUT/paper_warp_4096.log" | tee -a "$OUT/stages.log" ;;
    warm)
      timeout -s INT $(tmo 400) python3 -c "from mjx_walk import bench; import json
runs = {'first': False, 'jax_cache': False, 'exec_store': True, 'exec_cache': True}  # name: stored executables on
for name in '${WARM_RUNS:-first,jax_cache,exec_store,exec_cache}'.split(','):
    print(json.dumps({name: bench.warm_start_seconds('configs/paper.toml', [], 4096, exec_cache=runs[name])}), flush=True)" \
        > "$OUT/warm.log" 2>&1
      stamp "warm rc=$?"; cat "$OUT/warm.log" | cut -c1-400 | tee -a "$OUT/stages.log" ;;
    *) stamp "unknown stage $st" ;;
  esac
  stamp "end $st"
done
find "$OUT" -name trajectory.npz -size +40M -delete
pack_out
