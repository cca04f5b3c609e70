// The tables of relume-bench-player, the player benchmarks of
// docs/benchmarks.md. Each prints a Markdown section to stdout:
//
//  1. Combine throughput (bytes of RGBE per second, every tree weighted)
//     next to a plain streaming read of the same mapped bytes in the same run
//     (the machine's own limit), as a ratio; on caches that fit in the last-
//     level cache and on ones that do not.
//  2. The latency of one new arbitrary-light frame at 256×256 from 256 trees
//     (the paper's interactive setting), split into visibility, direct and
//     combine.
//  3. Playback frames per second of the 100-key cornell-moving-light cache at
//     300×300 (combine + direct; no files written).
//  4. The progressive combine's first pass on the caches of 1 and 2: its time
//     and its RMSE against the exact combine, and the weight fraction it read.
//  5. Writing those 100 frames as multi-layer EXR (the player's layers and
//     header), per compression, float and half, against the time to render
//     them (--exr-only runs this section alone).
//  6. --goal NAME=CACHE (repeatable; alone, nothing else runs): the compact
//     part's goal rows on caches built beforehand (docs/benchmarks.md gives the commands):
//     relume-compact's time and size, and for random lights the exact frame,
//     the progressive first pass and the compact frame, with their errors
//     against the exact one. The cache's compact part is rebuilt.
//  7. --direct NAME=CACHE (repeatable; alone): the direct layer's shadow rays
//     on a prebuilt cache: direct(lights) and directPreview through the
//     player, in Mrays/s, against the same rays replayed bare through
//     occluded16 in packets of 16 (rows of 2 and the player's 4 × 4 blocks).
//  8. --walk NAME=CACHE (repeatable; alone) with --trajectory: a walk-through
//     on a surface cache (a JSON trajectory whose every frame has a camera),
//     SurfaceFrames' camera pass and shadow rays per frame (FrameTiming's
//     visibility and direct: a walk's frames make and shade each row in one
//     task, split between the two by the tasks' own time) against the same
//     frame's camera rays (intersect16) and shadow rays (occluded16) traced
//     bare in packets of 16, a row per task; once with the camera pass's
//     raster, once with its Embree packets (PrimaryVisibility).
// Caches are built with relume-precompute's library into --scratch and deleted.
// Not thread-safe (they print); each uses `threads` threads.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace relume::bench_player {

// 6: the goal rows of each NAME=CACHE of `specs`, once per relume-compact
// tolerance (UsageError for a spec without '=').
void goalTable(const std::vector<std::string>& specs, const std::vector<double>& tolerances,
               int threads);
// 7: the direct layer's rays of each NAME=CACHE of `specs` (UsageError for a
// spec without '=').
void directTable(const std::vector<std::string>& specs, int threads);
// 8: the walk of `trajectory` at width × height and `spp` on each NAME=CACHE
// of `specs` (UsageError for a spec without '='; FileError for a frame
// without a camera).
void walkTable(const std::vector<std::string>& specs, const std::string& trajectory, int width,
               int height, int spp, int threads);
// 1, 4 and 2 on caches of the bundled scene built under `scratch` (the large
// one with `largeTrees` trees per key), deleted after.
void interactiveTables(const std::string& bundled, const std::string& scratch, int threads,
                       uint32_t largeTrees);
// 3: playback of the cornell-moving-light scene at `cornell`, if it exists.
void playbackTable(const std::string& cornell, const std::string& scratch, int threads);
// 5: EXR writing of the 100 frames of the scene at `scenePath`.
void exrTable(const std::string& scenePath, const std::string& scratch, int threads);

}  // namespace relume::bench_player
