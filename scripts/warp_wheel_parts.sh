#!/bin/bash
# warp-lang (MuJoCo Warp's runtime, ~142 MiB) onto the GPU machine, whose commands each receive at
# most 64 MiB of carried files (issue #15): split it here into parts, carry one part a command
# (back to back, while the machine stays up), reassemble and install it there.
#   here:   bash scripts/warp_wheel_parts.sh split WHEEL [MIB ...] -> .warp/p1 .warp/p2 .warp/p3 (+ SHA256)
#           (MIB: the sizes of the first parts, e.g. 38 to ride with a 24 MiB wheel folder; the
#           rest of the wheel is split evenly over the remaining parts)
#   device: bash scripts/warp_wheel_parts.sh stash N          (carry [".warp/pN"]: keeps part N in /tmp/warp_parts)
#   device: bash scripts/warp_wheel_parts.sh install [TARGET] (after every part: checks the SHA-256,
#           pip-installs into TARGET, default /tmp/site, the device prelude's PYTHONPATH entry)
# .warp/ is git-ignored. The wheel: pip download warp-lang==1.18.0 --no-deps -d DIR
set -euo pipefail
PARTS=${WARP_PARTS:-3}
STASH=${WARP_STASH:-/tmp/warp_parts}
case ${1:-} in
  split)
    whl=${2:?wheel path}; shift 2
    rm -rf .warp && mkdir -p .warp
    size=$(stat -c %s "$whl")
    sizes=(); for mib in "$@"; do sizes+=($(( mib * 1024 * 1024 ))); done
    (( ${#sizes[@]} < PARTS )) || { echo "at most $(( PARTS - 1 )) part sizes for $PARTS parts" >&2; exit 2; }
    fixed=0; for b in "${sizes[@]}"; do fixed=$(( fixed + b )); done
    rest=$(( PARTS - ${#sizes[@]} ))
    chunk=$(( (size - fixed + rest - 1) / rest ))
    (( chunk > 0 )) || { echo "the part sizes given exceed the wheel" >&2; exit 2; }
    while (( ${#sizes[@]} < PARTS )); do sizes+=("$chunk"); done
    for b in "${sizes[@]}"; do
      (( b < 60 * 1024 * 1024 )) || { echo "a part of $b bytes exceeds 60 MiB: raise WARP_PARTS" >&2; exit 2; }
    done
    name=$(basename "$whl")
    off=0
    for i in $(seq 1 "$PARTS"); do
      mkdir -p ".warp/p$i"
      dd if="$whl" of=".warp/p$i/part" bs=1M iflag=skip_bytes,count_bytes skip="$off" \
        count="${sizes[$(( i - 1 ))]}" status=none
      off=$(( off + ${sizes[$(( i - 1 ))]} ))
      echo "$name" > ".warp/p$i/name"
    done
    (cd "$(dirname "$whl")" && sha256sum "$name") | awk '{print $1}' | tee .warp/p1/sha256 > /dev/null
    for i in $(seq 2 "$PARTS"); do cp .warp/p1/sha256 ".warp/p$i/sha256"; done
    ls -la .warp/p*/part ;;
  stash)
    i=${2:?part number}
    mkdir -p "$STASH"
    cp ".warp/p$i/part" "$STASH/part$i"
    cp ".warp/p$i/name" ".warp/p$i/sha256" "$STASH/"
    ls -la "$STASH" ;;
  install)
    target=${2:-/tmp/site}
    name=$(cat "$STASH/name")
    for i in $(seq 1 "$PARTS"); do [[ -f "$STASH/part$i" ]] || { echo "part $i missing in $STASH" >&2; exit 2; }; done
    for i in $(seq 1 "$PARTS"); do cat "$STASH/part$i"; done > "$STASH/$name"
    echo "$(cat "$STASH/sha256")  $STASH/$name" | sha256sum -c -
    python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target "$target" "$STASH/$name"
    PYTHONPATH="$target${PYTHONPATH:+:$PYTHONPATH}" python3 -c "import warp; print('warp', warp.__version__)" ;;
  *) sed -n 2,12p "$0"; exit 2 ;;
esac
