// relume-precompute --dry-run: what a build would trace, write, hold and take,
// predicted from its cheap phases and one gathered tile; nothing is written.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "relume/estimator/key.h"
#include "relume/precompute/precompute.h"

namespace relume {

class Scene;
struct Camera;

// The model: the trees are shot and the G-buffer rendered (both cheap), one
// tile near the image's centre is gathered and timed, and the whole gather is
// that tile scaled by the ratio of hit G-buffer samples (image / tile).
struct DryRunModel {
    uint64_t keys = 0, trees = 0, treesHit = 0, vpls = 0;
    uint64_t samples = 0, samplesHit = 0;  // G-buffer samples
    uint64_t shootRays = 0, denominatorRays = 0, gbufferRays = 0;
    double gatherRays = 0;     // predicted
    uint64_t tiles = 0;        // 32×32 tiles of the image
    double bulkBytes = 0;      // every tree's RGBE chunk in every tile: the most the tiles take
    double occupancy = 0;      // non-black trees of the centre tile, as a fraction of all
    double metadataBytes = 0;  // the G-buffer and tree records
    MemoryEstimate memory;     // estimateMemory(settings, trees)
    uint64_t budgetBytes = 0;  // memoryBudgetBytes()
    int threads = 0;           // the workers the build would use
    double tileSeconds = 0;    // the centre tile's gather, on one thread
    uint64_t tileRays = 0;     // its occlusion rays
    double gatherSeconds = 0;  // predicted, on `threads` threads
};

// Runs the model for a build of `keys` with `settings` (settings.threads
// workers for the cheap phases).
DryRunModel modelDryRun(const Scene& scene, const Camera& camera, const std::vector<Key>& keys,
                        const PrecomputeSettings& settings);

// The lines relume-precompute --dry-run prints (each ends in a newline).
std::string dryRunText(const DryRunModel& model);

}  // namespace relume
