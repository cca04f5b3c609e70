#!/usr/bin/env bash
# The whole test suite, as CI runs it (.ci/run calls the README's test command,
# which is `./scripts/install-deps.sh && ./scripts/check.sh`):
#   1. Release build in build/ (warnings as errors) and every ctest case;
#   2. an AddressSanitizer + UBSan build in build-asan/ and its ctest cases
#      (bad-input parsing above all);
#   3. a ThreadSanitizer build of the player's tests in build-tsan/ and the
#      server's cases (relume-view: concurrent clients, passes, growth);
#   4. the libFuzzer targets for a bounded time, when clang is available.
# Runs from any directory; stops at the first failure.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=${RELUME_JOBS:-$(nproc)}
start=$(date +%s)
stamp() { echo "== check: $1 ($(( $(date +%s) - start )) s)"; }

stamp "release build"
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DRELUME_WERROR=ON > /dev/null
cmake --build build -j "$jobs"
stamp "release tests"
ctest --test-dir build --output-on-failure -j "$jobs"

stamp "sanitizer build (ASan + UBSan)"
# No benchmarks here: no test runs them (RELUME_BUILD_BENCHMARKS).
# -O1 and line tables (-g1), and vdb_io.cpp uninstrumented (tools/CMakeLists.txt):
# the build took 395 s on a fresh clone against 1348 s at -O2 -g with it
# instrumented (its tests took no longer), and ASan's reports keep file:line stacks.
cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DRELUME_SANITIZE=ON -DRELUME_WERROR=ON \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" -DRELUME_BUILD_BENCHMARKS=OFF > /dev/null
cmake --build build-asan -j "$jobs"
stamp "sanitizer tests"
# The cache format (bad-cache parsing above all) also runs with leak checking;
# Embree and TBB keep allocations alive until exit on purpose, so for the
# binaries that use them leak checking is off. Everything else is an error.
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 \
  ctest --test-dir build-asan -L relume_cache_format_tests --output-on-failure -j "$jobs"
ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 \
  ctest --test-dir build-asan -LE relume_cache_format_tests --output-on-failure -j "$jobs"

stamp "thread sanitizer build (relume-view's server)"
# Only what the server's tests need: the player's test binary and the
# relume-precompute that a growth runs as a child (about 2 minutes).
cmake -S . -B build-tsan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DRELUME_TSAN=ON -DRELUME_WERROR=ON \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" -DRELUME_BUILD_BENCHMARKS=OFF > /dev/null
cmake --build build-tsan -j "$jobs" --target relume_player_tests relume-precompute
stamp "thread sanitizer tests"
# TBB, Embree, cpp-httplib and OpenImageIO are uninstrumented Debian libraries:
# tests/player/tsan.supp says what is suppressed and why.
TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:ignore_noninstrumented_modules=1:suppressions=$PWD/tests/player/tsan.supp" \
  ctest --test-dir build-tsan -R '^View(Test|Growth|Concurrency)\.' --output-on-failure -j "$jobs"

if [ -x scripts/fuzz.sh ]; then
  stamp "fuzzing"
  scripts/fuzz.sh
fi
stamp "all checks passed"
