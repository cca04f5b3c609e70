// The overnight job: keys → trees → D(s) → G-buffer → tile-major gathering →
// a cache on disk (cache_format). Resumable: a build interrupted at any point
// (Ctrl-C, kill -9, power loss) continues from its committed tiles when run
// again with the same settings, and ends bit-identical to an uninterrupted run.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "relume/precompute/keys.h"

namespace relume {

class Scene;
struct Camera;

struct PrecomputeSettings {
    int width = 300, height = 300;
    int samplesPerPixel = 1;     // G-buffer samples per pixel, stratified
    uint32_t split = 10;         // S
    uint32_t maxDepth = 0;       // 0 = unlimited
    float clampDistance = 0.0f;  // G_max = 1 / clampDistance²; 0 = the default (see docs)
    int discontinuity = 0;       // n×n interleaved gathering; 0 = off
    uint64_t seed = 1;
    bool dependent = false;
    int threads = 0;
    uint64_t segmentBytes = uint64_t{64} << 20;  // segment size at which a commit happens
    bool quiet = false;
    bool syncToDisk = true;
};

// Default clamp distance: 1 % of the scene's bounding-box diagonal.
float defaultClampDistance(const Scene& scene);

struct PhaseTimes {
    double load = 0, shoot = 0, denominators = 0, gbuffer = 0, gather = 0, total = 0;
};

struct PrecomputeReport {
    PhaseTimes seconds;
    uint64_t shootRays = 0, denominatorRays = 0, gbufferRays = 0, gatherRays = 0;
    uint64_t tilesGathered = 0, tilesTotal = 0, tilesResumed = 0;
    uint64_t cacheBytes = 0;
    uint64_t rgbeClamped = 0;
    bool interrupted = false;
};

// Set from a signal handler to stop after the tiles in flight (nothing of an
// uncommitted segment is kept: the next run redoes them).
extern std::atomic<bool> gPrecomputeInterrupt;

// Builds (or resumes) the cache at `cacheDir`. `settingsJson` describes the
// command that built it; a resume must match it. Throws on any error.
PrecomputeReport runPrecompute(const Scene& scene, const Camera& camera,
                               const std::vector<Key>& keys, const PrecomputeSettings& settings,
                               const std::string& cacheDir, const std::string& settingsJson,
                               bool resume);

// The command-line program relume-precompute; returns the exit code.
int precomputeMain(int argc, const char* const* argv);

}  // namespace relume
