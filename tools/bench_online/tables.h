// The tables of relume-bench-online, the online mode's benchmarks of
// docs/benchmarks.md ("The online mode"). Each prints a Markdown section to
// stdout:
//
//  1. The paper's setting through the live engine (relume-player --online
//     --window's loop, without the EXR files): a 4-key cache of the bundled
//     scene at 256×256, one tree per key, then one new key of one tree per
//     frame on a circle, window 256, write-behind on with fsync; with the
//     discontinuity buffer (4×4) and without. Per frame averages (ms): the
//     shoot, D, gather and add of the new key, the window's D update (its
//     terms and sum), weights, direct, combine, coverage, the writer's queue
//     at frame end, the frame's total and the frames per second of the run.
//  2. In the same run, the machine's own Embree rate: one new key's occlusion
//     packets replayed bare through RayTracer::occluded16 (coherent, as the
//     gather calls it), against the gather's own rate over the run.
//  3. The whole command, process start to exit (relume-player --online
//     --window 256 --online-trees 1 with EXR writing), from a fresh copy of
//     each cache, `runs` times.
//  4. A viewer while the cache grows, on pandora-sauerbraten at 1280×720: one
//     thread renders frames for a light held still (CachePlayer::render under
//     a mutex) as fast as it can, another shoots keys at that light's position
//     (LiveEngine::shoot) and adds them (LiveEngine::add, under the same
//     mutex; the viewer gives way to a waiting add between two frames);
//     frames per second, trees added per second, and where the time goes on
//     each side.
// Caches are built with relume-precompute's library (its command line) into
// --scratch and deleted. Tables 1, 2 and 4 measure in a child process (this
// program again) that has built nothing, as relume-player's process has not:
// a heap grown by a build makes frames cheaper than they are there. Not
// thread-safe (they print).
#pragma once

#include <cstdint>
#include <string>

namespace relume::bench_online {

// What the tables share: where the scenes are, where caches go, threads.
struct Setup {
    std::string bundled;  // the bundled scene (glTF)
    std::string shared;   // the shared scenes folder
    std::string scratch;  // caches are built here and deleted
    std::string binDir;   // where relume-player is (table 3)
    int threads = 0;      // 0: all cores
    int frames = 60;      // positions on the circle (tables 1–3)
};

// 1 and 2: the paper's setting through the engine, with and without the
// discontinuity buffer, each measured `runs` times in a process of its own
// (measureWindow), the median run by frames per second shown.
void paperTables(const Setup& setup, int runs);
// One run of 1 and 2 on the cache at `dir` (grown by it), in this process:
// its lines, tagged "window|", "note|", "embree|" and "fps|", to stdout.
void measureWindow(const Setup& setup, const std::string& dir, const std::string& name);
// 3: the whole relume-player command, `runs` times per cache.
void commandTable(const Setup& setup, int runs);

// The cache and the growth of table 4.
struct GrowingOptions {
    uint32_t keys = 16, treesPerKey = 8;  // the cache's box keys
    uint32_t growTrees = 8;               // trees per key shot while the viewer renders
    double seconds = 10;                  // how long both threads run
};
// 4: on pandora-sauerbraten, skipped with a line when the scene is absent;
// measured in a process of its own (measureGrowing).
void growingTable(const Setup& setup, const GrowingOptions& options);
// The measurement of 4 on the cache at `dir` (grown by it), in this process.
void measureGrowing(const Setup& setup, const GrowingOptions& options, const std::string& dir);

}  // namespace relume::bench_online
