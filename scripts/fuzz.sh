#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (ASan + UBSan) in build-fuzz/ and runs
# each for a bounded time (RELUME_FUZZ_SECONDS, default 60), its corpus seeded
# from the golden test files. Exit status non-zero on any finding.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${RELUME_FUZZ_SECONDS:-60}
jobs=${RELUME_JOBS:-$(nproc)}
CC=clang-14 CXX=clang++-14 cmake -S . -B build-fuzz -G Ninja -DRELUME_FUZZ=ON -DRELUME_SANITIZE=ON \
  -DRELUME_BUILD_TESTS=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo > /dev/null
cmake --build build-fuzz --target relume-fuzz-cache-metadata -j "$jobs"
corpus=$(mktemp -d)
trap 'rm -rf "$corpus"' EXIT
cp tests/cache_format/data/golden.relume/* "$corpus"/
build-fuzz/bin/relume-fuzz-cache-metadata -max_total_time="$seconds" -max_len=20000 -timeout=10 \
  -rss_limit_mb=2048 -artifact_prefix=build-fuzz/ "$corpus" 2>&1 | tail -n 5
