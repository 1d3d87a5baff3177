#!/usr/bin/env bash
# Builds the libFuzzer harnesses (clang, ASan + UBSan, -DBASRELIEF_FUZZ=ON) in build-fuzz/ and
# runs each for a bounded time on its seed corpus (written by make_fuzz_seeds) plus what earlier
# runs found. Exits non-zero on the first crash, hang (-timeout) or blow-up (-rss_limit_mb);
# the input is left in build-fuzz/artifacts/ (add it to tests/regressions/ with a README line).
#   tests/fuzz/run.sh [SECONDS_EACH] [HARNESS...]     (default 60 s; model mesh_roundtrip normal_image depth_image
#                                                      studio_request)
set -euo pipefail
cd "$(dirname "$0")/../.."
seconds=${1:-60}
shift || true
harnesses=("$@")
[[ ${#harnesses[@]} -gt 0 ]] || harnesses=(model mesh_roundtrip normal_image depth_image studio_request)
build=${FUZZ_BUILD:-build-fuzz}
jobs=${JOBS:-$(nproc)}

launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++ \
  -DBASRELIEF_FUZZ=ON -DBASRELIEF_TESTS=OFF -DBASRELIEF_BENCH=OFF "${launcher[@]}" >/dev/null
targets=(make_fuzz_seeds)
for h in "${harnesses[@]}"; do targets+=("fuzz_$h"); done
cmake --build "$build" -j"$jobs" --target "${targets[@]}"

rm -rf "$build/seeds"
ASAN_OPTIONS=detect_leaks=0 "$build/tests/fuzz/make_fuzz_seeds" "$build/seeds"
mkdir -p "$build/artifacts"
for h in "${harnesses[@]}"; do
  mkdir -p "$build/corpus/$h"
  echo "fuzz: $h for ${seconds} s" >&2
  # Leak checks off: a leak is not an input bug, and libFuzzer's check at exit of each input
  # is slow with Embree's and OpenMP's threads.
  ASAN_OPTIONS=detect_leaks=0:halt_on_error=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
    nice -n 10 "$build/tests/fuzz/fuzz_$h" -max_total_time="$seconds" -rss_limit_mb=2048 \
    -timeout=10 -max_len=65536 -print_final_stats=1 -artifact_prefix="$build/artifacts/$h-" \
    "$build/corpus/$h" "$build/seeds/$h"
done
