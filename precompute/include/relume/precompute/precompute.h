// The overnight job: keys → trees → D(s) → G-buffer → tile-major gathering →
// a cache on disk (cache_format). Resumable: a build interrupted at any point
// (Ctrl-C, kill -9, power loss) continues from its committed tiles when run
// again with the same settings, and ends bit-identical to an uninterrupted run.
#pragma once

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "relume/estimator/build_settings.h"
#include "relume/transport/keys.h"
#include "relume/transport/transport.h"

namespace relume {

class Scene;
struct Camera;

// A build's parameters (estimator/build_settings.h; the clamp distance is
// used rounded to float) and how this run does its work.
struct PrecomputeSettings : BuildParameters {
    int threads = 0;
    uint64_t segmentBytes = uint64_t{64} << 20;  // segment size at which a commit happens
    bool quiet = false;
    bool syncToDisk = true;
    // A distributed build (--shard I/N): build shard shardIndex of shardCount,
    // the trees [T·I/N, T·(I+1)/N) of the T trees of one build, into a
    // directory of its own (relume-merge joins them). 0 of 0: the whole build.
    uint32_t shardIndex = 0, shardCount = 0;
};

// The first tree of shard `shard` of `shards` among `trees` trees; shard
// `shards` gives `trees`.
uint32_t shardFirstTree(uint32_t trees, uint32_t shard, uint32_t shards);

// relume-precompute --quality NAME: the defaults of the flags a user would
// otherwise tune (docs/precompute.md, "Quality presets", has the measurements
// they come from). Flags given explicitly override them.
struct QualityPreset {
    const char* name;
    int samplesPerPixel;        // --spp
    uint32_t treesPerKey;       // --trees-per-key
    float clampFraction;        // --clamp, as a fraction of the scene's diagonal
    uint32_t compensationRays;  // --compensation
    bool stratified;            // --stratify
    int directSamplesPerPixel;  // --direct-spp (recorded for the player; 0: the G-buffer's)
    int discontinuity;          // --discontinuity
};
// "preview" (the plain defaults) or "final"; null for any other name.
const QualityPreset* qualityPreset(const std::string& name);

struct PhaseTimes {
    double load = 0, shoot = 0, denominators = 0, gbuffer = 0, compensation = 0, gather = 0,
           total = 0;
};

struct PrecomputeReport {
    PhaseTimes seconds;
    uint64_t shootRays = 0, denominatorRays = 0, gbufferRays = 0, gatherRays = 0;
    uint64_t compensationPoints = 0;  // chain points gathered as extra receivers
    uint64_t tilesGathered = 0, tilesTotal = 0, tilesResumed = 0;
    uint64_t cacheBytes = 0;
    uint64_t rgbeClamped = 0;
    bool interrupted = false;
};

// The memory a build holds at its peak, in bytes, known before anything is
// allocated (the programs refuse a build that exceeds memoryBudgetBytes()):
//   G-buffer: W·H·spp samples, in memory and as cache records;
//   trees: their records and VPLs, at least 1 + S per tree (x1 and every
//     child's x2; deeper vertices come on top: an estimate, not a bound);
//   tiles in flight: 2 × threads tiles, each with every tree's 32² RGB floats
//     and RGBE chunks (the gather's per-tile images).
struct MemoryEstimate {
    uint64_t gbuffer = 0, trees = 0, tilesInFlight = 0;
    uint64_t total() const { return gbuffer + trees + tilesInFlight; }
};
MemoryEstimate estimateMemory(const PrecomputeSettings& settings, uint64_t treeCount);

// The settings recorded in the cache for a build of `keys` from the scene file
// `scenePath` (stored absolute): program, format version, the fields of
// PrecomputeSettings, n_k when every key has the same. The caller adds what
// only it knows: the keys' source, the albedo override, the clamp distance
// exactly as the user gave it.
BuildSettings recordedSettings(const PrecomputeSettings& settings, const std::vector<Key>& keys,
                               const std::string& scenePath);

// The phases before gathering (transport.h's prepareGather) on
// settings.threads threads; their times and ray counts go to `report`.
GatherInputs prepareGather(const Scene& scene, const Camera& camera, const std::vector<Key>& keys,
                           const PrecomputeSettings& settings, PrecomputeReport& report,
                           uint32_t firstKey = 0);

// Set from a signal handler to stop after the tiles in flight (nothing of an
// uncommitted segment is kept: the next run redoes them).
extern std::atomic<bool> gPrecomputeInterrupt;

// Builds (or resumes) the cache at `cacheDir`. `recorded` describes the
// command that built it and is stored in the cache; a resume must match it
// (BuildSettings::sameBuildAs). Throws on any error.
PrecomputeReport runPrecompute(const Scene& scene, const Camera& camera,
                               const std::vector<Key>& keys, const PrecomputeSettings& settings,
                               const std::string& cacheDir, const BuildSettings& recorded,
                               bool resume);

// Appends `newKeys` to the complete cache at `cacheDir` as a new layer, or
// resumes an interrupted append of the same keys (its last layer). `settings`
// must be the cache's own (layer 0's): the new trees are shot with the random
// streams their global key indices give, so the cache ends with the trees,
// D(s) and images of one build of all its keys; every existing tree's D grows
// by the new keys' terms. `recorded` describes the new layer. Throws FileError
// naming the cache when it is another scene's, incomplete but for another
// append, or was built with other settings.
PrecomputeReport appendLayer(const Scene& scene, const Camera& camera,
                             const std::vector<Key>& newKeys, const PrecomputeSettings& settings,
                             const std::string& cacheDir, const BuildSettings& recorded);

// Shard settings.shardIndex of settings.shardCount of an append of `newKeys`
// to the complete cache at `cacheDir` (read, never written), built into
// `shardDir` (new, or an interrupted shard of the same append, resumed): the
// grown build's manifest (the cache's layers with every D grown by the new
// keys, and one new layer per shard, the first with the new keys) and the
// tiles of this shard's layer, its segments numbered after the cache's.
// relume-merge joins the N shards into the cache itself as N new layers.
PrecomputeReport appendShard(const Scene& scene, const Camera& camera,
                             const std::vector<Key>& newKeys, const PrecomputeSettings& settings,
                             const std::string& cacheDir, const std::string& shardDir,
                             const BuildSettings& recorded);

// The summary relume-precompute prints after a build: the cache's size and
// tiles, the rays and times of every phase, the chain points of a build with
// `compensationRays` per G-buffer sample (`samples` of them); a warning
// through relume::log when RGBE clamped pixel values.
void printReport(std::FILE* out, const PrecomputeReport& report, const std::string& cacheDir,
                 uint32_t compensationRays, uint64_t samples);

// The command-line program relume-precompute; returns the exit code.
int precomputeMain(int argc, const char* const* argv);

}  // namespace relume
