// relume-precompute's flags: their declaration and help, the keys they
// choose, the shard they name, and what they ask for that cannot be built,
// refused before anything is allocated.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "relume/core/cli.h"
#include "relume/estimator/build_settings.h"
#include "relume/estimator/key.h"

namespace relume {

class Scene;
struct PrecomputeSettings;

// Declares every flag of relume-precompute, with its help, on `args`.
void declarePrecomputeOptions(cli::Args& args);

// The keys the key flags ask for (--keys-box/--keys, --keys-json, --light,
// --frames or the scene light's keyframes) and how they were chosen.
struct KeyChoice {
    std::vector<Key> keys;
    KeySource source;
};

// The keys, each checked like every light (scene/limits.h) against the
// scene's region; the UsageError, FileError or SceneError names where the
// key came from.
KeyChoice chooseKeys(const Scene& scene, const cli::Args& args, uint32_t treesPerKey);

// The tree count and the memory the build would take (estimateMemory),
// refused with a UsageError naming the flag that asked for them.
void requireTreeBudget(const cli::Args& args, const KeyChoice& keys, uint32_t treesPerKey,
                       const PrecomputeSettings& settings);

// --shard I/N: 0 ≤ I < N ≤ 65536, else a UsageError naming --shard.
void parseShard(const std::string& text, uint32_t& index, uint32_t& count);

// --clamp DIST (scene units) or `fallback`: at least 0 and at most
// kMaxCoordinate, else a UsageError naming --clamp.
double clampFromArgs(const cli::Args& args, double fallback);

}  // namespace relume
