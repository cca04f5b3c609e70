// The tables of relume-bench-precompute, the precompute benchmarks of
// docs/benchmarks.md. Each prints the rows of a Markdown table to stdout
// (main prints the headings and headers):
//
//  1. Gather throughput against the machine's own limit: the occlusion rays
//     of the gather loop (shading, accumulation and all) per second, next to
//     the very same rays traced by a bare loop through Embree in the same run
//     (recorded packets; as rtcOccluded16 coherent and incoherent packets,
//     rtcOccluded1M streams and single rtcOccluded1 rays), as a ratio.
//  2. The paper's setting (cornell-moving-light, 100 keys, 300×300, one tree
//     per key, split 10), with and without the 4×4 discontinuity buffer:
//     seconds per phase, writing a real cache.
//  3. The bias of the default clamp: the indirect image's mean with and
//     without it (many trees, no reuse).
// Not thread-safe (they print); each uses `threads` threads.
#pragma once

#include <string>
#include <vector>

#include "relume/estimator/key.h"
#include "relume/scene/scene.h"

namespace relume::bench_precompute {

// A scene to measure: its name in the tables, its camera, keys and image size.
struct Setup {
    std::string name;
    Scene scene;
    Camera camera;
    std::vector<Key> keys;
    int width, height;
};

// 1: one row for `s`: triangles, tiles timed, the recorded rays (M), the
// gather's Mrays/s, the bare loops' Mrays/s (occluded16 coherent and
// incoherent, rtcOccluded1M, rtcOccluded1), and gather / bare coherent (%).
void gatherTable(const Setup& s, int threads);
// 2: one row per discontinuity setting (off, 4×4): seconds of load, shoot,
// D(s), G-buffer, gather and total, gather rays (M) and cache MiB; the cache
// is written under `scratch` and deleted.
void paperTable(const Setup& s, int threads, const std::string& scratch);
// 3: one row for `s`: the clamp distance (m) and the indirect energy lost to
// the clamp (%).
void clampTable(const Setup& s, int threads);

}  // namespace relume::bench_precompute
