# Sourced by scripts/device_issue*.sh: the wheels carried in .whl onto the GPU machine's Python,
# the output folder, the deadline helpers (left: seconds to DL; tmo N: min(N, left)), a stamp
# line into stages.log, and the card and versions into card.txt.
set -u
# WHL: the wheel folder (default .whl; .whl-bench: the same less pyarrow, for bench-only calls
# that carry a Warp part beside it)
python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target /tmp/site ${WHL:-.whl}/*.whl \
  2>/dev/null
# ... and the wheels packed as xz tarballs of their unpacked trees (scripts/whl_to_xz.sh: pyarrow
# 33 -> 21 MB, so the carry fits), unpacked into the same folder
for t in ${WHL:-.whl}/*.tar.xz; do
  [[ -f $t ]] && python3 -c 'import sys, tarfile; tarfile.open(sys.argv[1]).extractall(sys.argv[2], filter="data")' "$t" /tmp/site
done
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1 MJX_WALK_CACHE=/tmp/mjxcache
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
T0=$(date +%s); DL=${DL:-560}
left() { echo $(( T0 + DL - $(date +%s) )); }
tmo() { local l; l=$(left); (( l > $1 )) && l=$1; (( l < 1 )) && l=1; echo "$l"; }
stamp() { echo "[$(date +%T) +$(( $(date +%s) - T0 ))s] $*" | tee -a "$OUT/stages.log"; }
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/card.txt"
python3 -c "import importlib.metadata as m, jax; print('jax', jax.__version__, 'mujoco', m.version('mujoco'), 'evosax', (m.version('evosax') if ${NEEDS_EVOSAX:-0} and m.packages_distributions().get('evosax') else '-'), jax.devices())" \
  2>&1 | tee -a "$OUT/card.txt"
# what comes back: at most 8 files, 2 folders down: everything but the two logs in one archive
pack_out() {
  ( cd "$OUT" && items=$(ls -A | grep -v -x -e stages.log -e card.txt -e results.tgz) \
    && [[ -n "$items" ]] && tar czf results.tgz $items && rm -rf $items )
  ls -la "$OUT"
}
