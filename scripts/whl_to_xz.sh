#!/usr/bin/env bash
# A wheel as an xz tarball of its unpacked tree, for the device tool's 64 MiB carry (xz packs
# shared libraries ~30 % tighter than a wheel's deflate: pyarrow 33.2 -> 21.4 MB at -9e).
# scripts/device_prelude.sh unpacks every ${WHL:-.whl}/*.tar.xz into the same /tmp/site the
# wheels go to (pure unpacking is all pip does for these: no scripts, no compiled entry points).
#   scripts/whl_to_xz.sh .whl/pyarrow-*.whl      (replaces the wheel with .whl/pyarrow-VER.tar.xz)
set -euo pipefail
for whl in "$@"; do
  whl=$(realpath "$whl"); dir=$(dirname "$whl"); base=$(basename "$whl" .whl)
  name=$(echo "$base" | cut -d- -f1-2)
  work=$(mktemp -d)
  python3 -m zipfile -e "$whl" "$work"
  python3 - "$work" "$dir/$name.tar.xz" <<'PY'
import lzma, os, sys, tarfile
src, dst = sys.argv[1], sys.argv[2]
def owner(ti):
    ti.uid = ti.gid = 0
    ti.uname = ti.gname = "root"
    return ti
with tarfile.open(dst, "w:xz", preset=9 | lzma.PRESET_EXTREME) as t:
    for name in sorted(os.listdir(src)):
        t.add(os.path.join(src, name), arcname=name, filter=owner)
PY
  rm -rf "$work" "$whl"
  ls -la "$dir/$name.tar.xz"
done
