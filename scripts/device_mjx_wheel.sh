#!/usr/bin/env bash
# Trim the MJX wheel in a device wheel folder: drop mujoco/mjx/test_data (MJX's own test models,
# 6.5 of its 7.3 MB; mjx_walk never loads them) and their RECORD lines, so the MuJoCo/MJX, pyarrow
# and evosax wheels plus the tracked files fit the device tool's 64 MiB carry.
#   scripts/device_mjx_wheel.sh [.whl]
set -euo pipefail
dest=$(realpath "${1:-.whl}")
whl=$(ls "$dest"/mujoco_mjx-*.whl)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work" && unzip -q "$whl"
rm -rf mujoco/mjx/test_data
python3 - <<'PY'
import glob, os
rec = glob.glob("mujoco_mjx-*.dist-info/RECORD")[0]
keep = [l for l in open(rec) if os.path.exists(l.split(",")[0])]
open(rec, "w").writelines(keep)
PY
rm -f "$whl" && zip -q -r -9 "$whl" mujoco mujoco_mjx-*.dist-info
ls -la "$whl"
