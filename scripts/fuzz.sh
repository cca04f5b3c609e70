#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (ASan + UBSan) in build-fuzz/ and runs
# them for a bounded time (RELUME_FUZZ_SECONDS, default 60, split evenly between
# the two targets, which run side by side: 30 s of wall time each), each corpus
# seeded from the test files. Exit status non-zero on any finding. With
# --build it builds the targets and stops.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=$(( ${RELUME_FUZZ_SECONDS:-60} / 2 ))
jobs=${RELUME_JOBS:-$(nproc)}
# -O1 and line tables, as the sanitizer build (libFuzzer's own advice is -O1 or
# more with debug information; this keeps the build short).
CC=clang-14 CXX=clang++-14 cmake -S . -B build-fuzz -G Ninja -DRELUME_FUZZ=ON -DRELUME_SANITIZE=ON \
  -DRELUME_BUILD_TESTS=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" \
  -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" > /dev/null
cmake --build build-fuzz --target relume-fuzz-cache-metadata relume-fuzz-gltf-loader -j "$jobs"
# --build: the targets only (scripts/check.sh builds them behind its tests).
[ "${1:-}" = --build ] && exit 0
corpus=$(mktemp -d)
trap 'rm -rf "$corpus"' EXIT
mkdir "$corpus"/cache "$corpus"/gltf
cp tests/cache_format/data/golden.relume/* "$corpus"/cache/
cp tests/data/*.gltf tests/data/bad-scenes/*.gltf "$corpus"/gltf/
# The two targets side by side (one core each where there are two), each for
# the whole time; a finding in either fails the run.
build-fuzz/bin/relume-fuzz-cache-metadata -max_total_time="$seconds" -max_len=20000 -timeout=10 \
  -rss_limit_mb=2048 -artifact_prefix=build-fuzz/ "$corpus"/cache > "$corpus"/cache.log 2>&1 &
cache_pid=$!
build-fuzz/bin/relume-fuzz-gltf-loader -max_total_time="$seconds" -max_len=20000 -timeout=10 \
  -rss_limit_mb=2048 -dict=tools/fuzz/gltf.dict -artifact_prefix=build-fuzz/gltf- "$corpus"/gltf \
  > "$corpus"/gltf.log 2>&1 &
gltf_pid=$!
status=0
wait "$cache_pid" || status=1
tail -n 5 "$corpus"/cache.log
wait "$gltf_pid" || status=1
tail -n 5 "$corpus"/gltf.log
exit "$status"
