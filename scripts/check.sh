#!/usr/bin/env bash
# The whole test suite, as CI runs it (.ci/run calls the README's test command,
# which is `./scripts/install-deps.sh && ./scripts/check.sh`):
#   1. Release build in build/ (warnings as errors, every ray checked before
#      Embree sees it: RELUME_CHECK_RAYS) and every ctest case but the flag
#      sweeps, on this CPU's own ISA;
#   2. the tests that trace rays again, with Embree and relume's own kernels
#      forced to AVX2 (the path of most users' CPUs: no native 16-wide
#      packets, Embree's ray assertion on, the compact combine's AVX2 kernel
#      instead of its AVX-512 one) and the flag sweeps there; and once more
#      with Embree forced to SSE4.2 and relume's own kernels to their scalar
#      paths (RELUME_SIMD);
#   3. Valgrind's memcheck over the packet paths (uninitialised lanes);
#   4. an AddressSanitizer + UBSan build in build-asan/ and its ctest cases
#      (bad-input parsing above all);
#   5. a ThreadSanitizer build of the view's and the live engine's tests in
#      build-tsan/ and their threaded cases (relume-view: concurrent clients,
#      passes, growth, which reach the player's direct layer, weights and
#      coverages from several threads; the engine's window and its writer
#      thread);
#   6. the libFuzzer targets for a bounded time, when clang is available.
# The builds of 4, 5 and 6 run behind the tests before them (behind(), below).
# Runs from any directory; stops at the first failure.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=${RELUME_JOBS:-$(nproc)}
start=$(date +%s)
stamp() { echo "== check: $1 ($(( $(date +%s) - start )) s)"; }
# The sanitizer and fuzzing builds run behind the test passes, at the lowest
# priority (nice 19): they take the cycles the tests leave idle (sleeps,
# sockets, Slurm's scheduling, process starts: about a fifth of the two cores)
# and almost none of the tests' own. behind NAME LOG COMMAND...: starts COMMAND
# in the background, its output in LOG; built NAME LOG waits for it and stops
# the check with the log's end if it failed.
behind() {
  local name=$1 log=$2
  shift 2
  mkdir -p "$(dirname "$log")"
  ( b0=$(date +%s)
    rc=0
    nice -n 19 "$@" > "$log" 2>&1 || rc=$?
    echo "built in $(( $(date +%s) - b0 )) s behind the tests, exit status $rc" >> "$log"
    exit $rc ) &
  eval "behind_$name=\$!"
}
built() {
  local name=$1 log=$2 pid_var="behind_$1"
  if ! wait "${!pid_var}"; then
    tail -n 60 "$log"
    echo "== check: $name failed (its output: $log)"
    exit 1
  fi
  unset "$pid_var"
  tail -n 1 "$log"
}
# A check that stops early takes its background builds with it.
kill_tree() {
  local child
  for child in $(pgrep -P "$1" 2>/dev/null); do kill_tree "$child"; done
  kill "$1" 2>/dev/null || true
}
stop_behind() {
  local v
  for v in ${!behind_*}; do kill_tree "${!v}"; done
}
trap stop_behind EXIT

stamp "release build"
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DRELUME_WERROR=ON -DRELUME_CHECK_RAYS=ON > /dev/null
cmake --build build -j "$jobs"

stamp "sanitizer build (ASan + UBSan) started behind the Release tests"
# No benchmarks here: no test runs them (RELUME_BUILD_BENCHMARKS).
# -O1 and line tables (-g1), and vdb_io.cpp uninstrumented (tools/CMakeLists.txt):
# the build took 395 s on a fresh clone against 1348 s at -O2 -g with it
# instrumented (its tests took no longer), and ASan's reports keep file:line stacks.
cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DRELUME_SANITIZE=ON -DRELUME_WERROR=ON -DRELUME_CHECK_RAYS=ON \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" -DRELUME_BUILD_BENCHMARKS=OFF > /dev/null
behind asan build-asan/build.log cmake --build build-asan -j "$jobs"
# Which Embree ISAs this CPU runs: where it has AVX-512 (native 16-wide
# packets, the compact combine's AVX-512 kernel), the AVX2 pass below is a path
# of its own; where it has AVX2 and no AVX-512 (most users' CPUs), the native
# pass is that path already.
cpu_flags=$(grep -m1 '^flags' /proc/cpuinfo || true)
has() { [[ " $cpu_flags " == *" $1 "* ]]; }
if has avx512f && has avx2; then avx2_pass=1; else avx2_pass=0; fi
# The flag sweeps run once, on AVX2 where the CPU has it: what they check
# (exit status, one error line, sound outputs) does not depend on the ISA, and
# on AVX2 Embree itself also refuses a bad ray.
native_excludes='^$'
[ "$avx2_pass" = 1 ] && native_excludes='^cli\.fuzz_flags\.'
stamp "release tests (Embree and relume's kernels on this CPU's best ISA)"
ctest --test-dir build --output-on-failure -j "$jobs" -E "$native_excludes"

# The ISA passes: every test that traces rays (all but the bad-scene loads,
# by the programs and by the loader's own cases, which stop before a tracer
# exists, about 25 s of each pass's test time; the Slurm test, which checks the
# cluster scripts around relume-precompute runs that the shard tests make
# here too; and the check of the sweeps' EXR test, which traces nothing).
# RELUME_EMBREE_ISA reaches every tracer the tests and the programs they start
# build (scene/include/relume/scene/ray_tracer.h);
# RELUME_SIMD=avx2 caps relume's own kernels at AVX2 + FMA, RELUME_SIMD=scalar
# forces every one to its portable path (core/include/relume/core/simd.h).
# Also left to the native pass: the cases that check the file system, the
# processes and the sockets around traced work (commits, locks and kills, the
# cache writer's temporaries, relume-view's connection front and page), whose
# outcome does not depend on the ISA (about 65 s of each pass's test time).
around_cases='precompute\.stuck_cache\.|precompute\.resume_after_kill|cli\.view\.(grow_kill|load|stream_load)$|cli\.player\.online_kill$|browser\.(view|stream)$|ViewHostile\.|WriterSafety\.'
bad_scene_loads='cli\.bad_scene\.|Files/BadScene\.|NearTwoTo32And64/HostileSizes\.|HostileInput\.'
isa_excludes="^($bad_scene_loads|cli\\.(slurm_bake|exr_finite)\$|$around_cases)"
if [ "$avx2_pass" = 1 ]; then
  stamp "release tests, Embree and relume's kernels forced to avx2, and the flag sweeps"
  RELUME_EMBREE_ISA=avx2 RELUME_SIMD=avx2 ctest --test-dir build --output-on-failure -j "$jobs" -E "$isa_excludes"
fi
# The SSE4.2 pass leaves out the second statistical transport case (the
# compensation in the corners, 30 s there): Transport.NoReuse* checks the same
# gathering through the same tracer on SSE4.2, and the compensation's own code
# does not depend on the ISA; and the shards' and the append's bake-and-compare
# scripts (13 s and 6 s): what they compare, bakes split and merged against one
# bake, is decided by the merge and the append, the same on every ISA (the
# native and AVX2 passes run them; RoundTrip.*Merge* here).
if has sse4_2; then
  stamp "release tests, Embree forced to sse4.2, relume's kernels to scalar"
  RELUME_EMBREE_ISA=sse4.2 RELUME_SIMD=scalar \
    ctest --test-dir build --output-on-failure -j "$jobs" \
      -E "$isa_excludes|^cli\.fuzz_flags\.|^Transport\.CompensatedIndirectMatchesTheReferenceInTheCornersToo\$|^precompute\.(shards_merge_to|append_equals)_one_build\$"
fi

stamp "valgrind over the packet paths"
scripts/valgrind-packets.sh build

stamp "waiting for the sanitizer build (ASan + UBSan)"
built asan build-asan/build.log

stamp "thread sanitizer build (relume-view's server, the live engine) started behind the sanitizer tests"
# Only what the threaded cases need: the view's and the live engine's test
# binaries (about 2 minutes).
cmake -S . -B build-tsan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DRELUME_TSAN=ON -DRELUME_WERROR=ON -DRELUME_CHECK_RAYS=ON \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" -DRELUME_BUILD_BENCHMARKS=OFF > /dev/null
behind tsan build-tsan/build.log cmake --build build-tsan -j "$jobs" --target relume_view_tests relume_live_tests

stamp "sanitizer tests"
# The cache format (bad-cache parsing above all) also runs with leak checking;
# Embree and TBB keep allocations alive until exit on purpose, so for the
# binaries that use them leak checking is off. Everything else is an error.
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 \
  ctest --test-dir build-asan -L relume_cache_format_tests --output-on-failure -j "$jobs"
# Left to the Release passes: the three long statistical cases (45 s, 19 s and
# about 15 s here; SurfaceReference.* reads the same lookups as SurfaceFrames.*,
# which run here); their code, gathering, compensation chains and the balance weights, is
# run under ASan by Transport.NoReuse*, Estimator.* and the player's cases);
# the kill, lock and page cases of the native pass's list above but the
# writers' own (WriterSafety.*, ViewHostile.*: the code they reach is run here
# by the gtest cases: the live engine's writer by GrowthTest.*, the view's
# growth by ViewGrowth.*; about 120 s of test time; browser.surface: its server
# is SurfaceViewTest.*'s); and the shards' and the
# append's bake-and-compare scripts (39 s and 21 s: the merge runs here in
# RoundTrip.*Merge*, an append's layer in RoundTrip.Appending* and the live
# engine's appended layers in GrowthTest.*; the scripts' bakes only in the
# Release passes).
asan_around='precompute\.stuck_cache\.(first-commit|first-commit-kill|two-writers)$|precompute\.resume_after_kill|precompute\.(shards_merge_to|append_equals)_one_build$|cli\.view\.grow_kill$|cli\.player\.online_kill$|browser\.(view|stream|surface)$'
ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 \
  ctest --test-dir build-asan -LE relume_cache_format_tests --output-on-failure -j "$jobs" \
    -E "^(Transport\\.CompensatedIndirectMatchesTheReferenceInTheCornersToo|PlayerStatistics\\.ReuseOffTheKeysIsUnbiased\$|SurfaceReference\\.NewViewpointsMatchThePathTracer\$|$asan_around)"

stamp "waiting for the thread sanitizer build"
built tsan build-tsan/build.log
if [ -x scripts/fuzz.sh ]; then
  stamp "fuzzing build started behind the thread sanitizer tests"
  behind fuzz build-fuzz/build.log scripts/fuzz.sh --build
fi
stamp "thread sanitizer tests"
# TBB, Embree, cpp-httplib and OpenImageIO are uninstrumented Debian libraries:
# tests/view/tsan.supp says what is suppressed and why.
TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:ignore_noninstrumented_modules=1:suppressions=$PWD/tests/view/tsan.supp" \
  ctest --test-dir build-tsan -R '^(View(Test|Hostile|Growth|Concurrency|Stream)|GrowthTest)\.' --output-on-failure -j "$jobs"

if [ -x scripts/fuzz.sh ]; then
  stamp "waiting for the fuzzing build"
  built fuzz build-fuzz/build.log
  stamp "fuzzing"
  scripts/fuzz.sh
fi
stamp "all checks passed"
