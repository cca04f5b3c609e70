#!/usr/bin/env bash
# valgrind-packets.sh BUILD_DIR: Valgrind's memcheck over the code that fills
# ray packets and streams and traces them (a small bake with interleaving and
# compensation chains: trees, D(s), the G-buffer, the gather's packets; its
# playback: weights' streams, direct light and compensation packets,
# coverage rays), for reads of uninitialised memory: a lane that was never
# written reaches Embree, or a result is read from one. The programs, not the
# test binaries: those that link OpenImageIO load Highway (libhwy), whose
# start-up code Valgrind 3.19 cannot execute (SIGILL).
# Under Valgrind Embree sees an AVX2 CPU (Valgrind has no AVX-512), so the
# packets take the path of most users' machines. Leak checking is off: Embree
# and TBB keep allocations alive until exit on purpose.
# MemorySanitizer is not used: it needs every library instrumented, and
# Debian's Embree, TBB and OpenImageIO are not.
set -euo pipefail
build=$1
command -v valgrind > /dev/null || { echo "valgrind-packets: no valgrind (apt-get install valgrind)"; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
vg=(valgrind --error-exitcode=99 --leak-check=no --track-origins=yes --quiet)
run() {  # run NAME COMMAND...: the command under memcheck; its log shown on failure
    local name=$1
    shift
    if ! "${vg[@]}" "$@" > "$work/$name.log" 2>&1; then
        echo "valgrind-packets: $name failed under memcheck:"
        tail -60 "$work/$name.log"
        exit 1
    fi
    echo "valgrind-packets: $name: no memcheck errors"
}
run precompute "$build/bin/relume-precompute" "$build/scenes/cornell-box.gltf" -o "$work/cache" \
    --resolution 24x20 --frames 2 --trees-per-key 2 --spp 2 --discontinuity 2 --compensation 2 \
    --quiet --no-sync
run player "$build/bin/relume-player" "$work/cache" -o "$work/frame_%04d.exr" --direct-spp 2
