#!/usr/bin/env bash
# A pyarrow wheel for the GPU machine (Python 3.12, no registry there) small enough to travel in
# the device tool's 64 MiB `carry` beside the MuJoCo/MJX wheels: downloads pyarrow for cp312 and
# drops what `mjx-walk sweep` never loads (Flight, S3/GCS/Azure/HDFS, ORC, C++ tests, headers,
# Cython sources). libarrow_substrait stays: pyarrow.lib links it. 55 MB -> 33 MB.
#   scripts/device_pyarrow_wheel.sh [.whl]
set -euo pipefail
dest=$(realpath "${1:-.whl}")
ver=${PYARROW_VERSION:-26.0.1}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 \
  --platform manylinux_2_28_x86_64 "pyarrow==$ver" -d "$work/dl"
mkdir "$work/x" && cd "$work/x" && unzip -q "$work"/dl/pyarrow-*.whl
rm -f pyarrow/libarrow_flight* pyarrow/libarrow_python_flight* pyarrow/_flight*.so \
  pyarrow/libarrow_s3* pyarrow/_s3fs*.so pyarrow/_azurefs*.so pyarrow/_gcsfs*.so pyarrow/_hdfs*.so \
  pyarrow/_orc*.so pyarrow/_dataset_orc*.so pyarrow/_pyarrow_cpp_tests*.so \
  pyarrow/libarrow_python.so pyarrow/libarrow_python.so.*.*.* \
  pyarrow/libarrow_python_parquet_encryption.so pyarrow/libarrow_python_parquet_encryption.so.*.*.*
rm -rf pyarrow/include pyarrow/tests pyarrow/src
find pyarrow \( -name '*.pyx' -o -name '*.pxd' -o -name '*.pxi' -o -name '*.h' \) -delete
python3 - <<'EOF'
import glob, os
rec = glob.glob("pyarrow-*.dist-info/RECORD")[0]
keep = [l for l in open(rec) if os.path.exists(l.split(",")[0])]
open(rec, "w").writelines(keep)
EOF
name=$(basename "$work"/dl/pyarrow-*.whl)
mkdir -p "$dest" && rm -f "$dest"/pyarrow-*.whl
zip -q -r -9 "$dest/$name" pyarrow pyarrow-*.dist-info
ls -la "$dest/$name"
