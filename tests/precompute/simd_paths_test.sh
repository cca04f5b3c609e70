#!/usr/bin/env bash
# simd_paths_test.sh BIN_DIR SCENE WORK: relume's own kernels agree bit for bit
# on every path they dispatch to (core/include/relume/core/simd.h): a bake
# with interleaving and compensation chains made with RELUME_SIMD=scalar (the
# baseline geometry-term loop, scalar RGBE) plays exactly like one made on
# this CPU's best path, and a cache played with the scalar combine gives the
# same frames as with the AVX2 one. Embree's ISA is left as the caller set it.
set -u
bin=$1 scene=$2 work=$3
fail() { echo "FAIL: $*"; exit 1; }
rm -rf "$work" && mkdir -p "$work"
build=("$scene" --resolution 40x36 --frames 3 --trees-per-key 3 --spp 2 --discontinuity 2
       --compensation 2 --seed 5 --no-sync --quiet)
RELUME_SIMD=native "$bin/relume-precompute" "${build[@]}" -o "$work/native" || fail "the native build"
RELUME_SIMD=scalar "$bin/relume-precompute" "${build[@]}" -o "$work/scalar" || fail "the scalar build"
diff -rq "$work/native" "$work/scalar" > /dev/null ||
  fail "the caches differ: $(diff -rq "$work/native" "$work/scalar" | head -3)"
echo "the scalar and native bakes are the same bytes"
# Played once with each combine kernel: the same frames.
RELUME_SIMD=scalar "$bin/relume-player" "$work/native" -o "$work/s_%02d.exr" --quiet || fail "scalar play"
RELUME_SIMD=native "$bin/relume-player" "$work/native" -o "$work/n_%02d.exr" --quiet || fail "native play"
worst=$("$bin/relume-compare" "$work/s_%02d.exr" "$work/n_%02d.exr" --json |
        jq '[.. | objects | select(has("maxError")) | .maxError] | max') || fail "compare"
[ "$worst" = 0 ] || fail "the scalar and native combines differ (max error $worst)"
echo "the scalar and native combines give the same frames"
