#!/bin/bash
# Issue #12 on one GPU (one device call, stages write under $OUT as they finish):
#   1. A/B of the departures, 16 seeds x 200 s (scripts/ab_switches.py)
#   2. convergence: the paper scenario's first 60 s (ramp, then 20 s of hold) on 16 walkers at physics step 1 / 0.5 / 0.25 ms and
#      solver iterations 2 / 4 / 10 (five combinations, run concurrently)
# Usage on the device (after the wheel install of shared/device/README.md):
#   DL=560 bash scripts/device_issue12.sh
T0=$(date +%s); DL=${DL:-560}
el() { echo $(( $(date +%s) - T0 )); }
export MJX_WALK_CACHE=/tmp/mjxcache PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee $OUT/gpu.txt
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.12
# Stage 2 first in the background (five small batches), stage 1 beside it.
for c in "1 2 0.001" "0.5 2 0.0005" "0.25 2 0.00025" "1 4 0.001" "1 10 0.001"; do
  set -- $c; n=conv_dt${1}_it${2}
  timeout $(( DL - 10 )) python3 -m mjx_walk run configs/paper.toml --walkers 16 --duration 60 --quiet \
    --set scenario.init_noise=0.01 --set sim.timestep=$3 --set sim.iterations=$2 --out $OUT/$n > $OUT/$n.log 2>&1 &
done
timeout $(( DL - 10 )) python3 scripts/ab_switches.py configs/paper.toml --seeds 16 --duration 200 \
  --set scenario.init_noise=0.01 --out $OUT/ab200 > $OUT/ab200.log 2>&1
echo "A/B rc=$? t=$(el)"; tail -14 $OUT/ab200.log
wait; echo "convergence done t=$(el)"
for n in $OUT/conv_*; do [ -d $n ] && echo "-- $n" && tail -3 $n.log; done
