#!/usr/bin/env bash
# Build ndt_omp_ref against the system PCL (Debian: libpcl-dev) and a checkout of tier4/ndt_omp.
# Usage: NDT_OMP_SRC=/path/to/ndt_omp tools/ndt_omp_ref/build.sh [BUILD_DIR]   (default: /tmp/ndt_omp_ref_build)
# The ndt_omp checkout is read at build time only; nothing of it is kept in this repository.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
SRC="${NDT_OMP_SRC:?set NDT_OMP_SRC to a checkout of https://github.com/tier4/ndt_omp}"
OUT="${1:-/tmp/ndt_omp_ref_build}"
PCL_INC="$(ls -d /usr/include/pcl-* 2>/dev/null | sort -V | tail -1)"
[[ -n "$PCL_INC" ]] || { echo "PCL headers not found: install libpcl-dev" >&2; exit 1; }
mkdir -p "$OUT"
g++ -std=c++17 -O3 -DNDEBUG -fopenmp -msse4.2 \
  -I"$SRC/include" -I"$PCL_INC" -I/usr/include/eigen3 \
  "$HERE/main.cpp" "$SRC/src/estimate_covariance/estimate_covariance.cpp" \
  -o "$OUT/ndt_omp_ref" \
  -lpcl_common -lpcl_io -lpcl_filters -lpcl_kdtree -lpcl_search -lflann_cpp -llz4
echo "built: $OUT/ndt_omp_ref"
