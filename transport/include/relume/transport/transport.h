// Light transport without a cache directory: a scene and keys in, every
// tree's image of every tile out, in memory. The phases of a build before
// anything is written (BVH, shooting, D(s), G-buffer, compensation chains)
// and tile-major gathering, each tile handed to the caller in order:
// relume-precompute writes them to a cache; a long-lived process may keep
// them. Deterministic: the images depend on the keys, the parameters, the
// camera and the scene, never on the thread count.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "relume/cache_format/rgbe.h"
#include "relume/estimator/build_settings.h"
#include "relume/estimator/compensation.h"
#include "relume/estimator/key.h"
#include "relume/scene/gbuffer.h"
#include "relume/scene/ray_tracer.h"
#include "relume/transport/gather.h"
#include "relume/transport/surface.h"
#include "relume/transport/trees.h"

namespace relume {

class Scene;
struct Camera;

// Default clamp distance: 1 % of the scene's bounding-box diagonal.
float defaultClampDistance(const Scene& scene);

// G_max of the parameters: 1 / clampDistance² in 1/m² (clampDistance rounded
// to float first), +∞ when it is 0.
float maxGeometryTerm(const BuildParameters& parameters);

// The worker count of `threads`: itself when above 0, else all cores.
int workerThreads(int threads);

// The wall-clock seconds and ray counts of the phases before gathering.
struct PreparePhases {
    double load = 0, shoot = 0, denominators = 0, gbuffer = 0, compensation = 0;
    uint64_t shootRays = 0, denominatorRays = 0, gbufferRays = 0;
    uint64_t compensationPoints = 0;  // chain points gathered as extra receivers
};

// What gathering needs, all light-independent: the BVH, the trees with their
// D(s), the G-buffer and the gather settings.
struct GatherInputs {
    std::unique_ptr<RayTracer> tracer;
    Forest forest;
    GBuffer gbuffer;
    std::unique_ptr<Compensation> compensation;  // gather.compensation points here
    GatherSettings gather;
    // Every tile prepared once (prepareTiles), by tile index; empty: each
    // gather prepares its tiles itself. The same images either way.
    std::vector<PreparedTile> preparedTiles;
    // A surface build's atlas and texels (parameters.surface): the G-buffer
    // is then one sample per texel and the images irradiance. Null otherwise.
    std::shared_ptr<const SurfaceTexels> surface;
};

// Prepares every tile of the width × height image into in.preparedTiles on
// `threads` threads (0: all cores), when they fit in `maxBytes`; returns
// whether they did (else in.preparedTiles stays empty).
bool prepareTiles(GatherInputs& in, int width, int height, int threads, size_t maxBytes);

// The phases before gathering (BVH, shooting, D(s), G-buffer, compensation
// chains) on `threads` threads (0: all cores); their times and ray counts go
// to `phases`. A surface build (parameters.surface) makes its atlas
// (makeSurfaceTexels), whose size must be parameters' width × height, and
// gathers irradiance at its texels (its compensation chains start at the
// texels, with ρ_x = π: the irradiance's share). Shoots the trees of keys[firstKey..] only (an
// appended layer), their D over every key.
GatherInputs prepareGather(const Scene& scene, const Camera& camera, const std::vector<Key>& keys,
                           const BuildParameters& parameters, int threads, PreparePhases& phases,
                           uint32_t firstKey = 0);

// One gathered tile: its images and their RGBE chunks for the non-black trees.
struct GatheredTile {
    uint32_t tileIndex = 0;  // row-major among the image's 32×32 tiles
    TileImages images;
    std::vector<uint32_t> trees;  // non-black trees, ascending, as treeOffset + forest index
    std::vector<uint8_t> chunks;  // their RGBE chunks (cache::kChunkBytes each), in that order
    cache::RgbeEncodeCounts clamped;
};

struct GatherTotals {
    uint64_t tiles = 0;  // tiles handed to the consumer
    uint64_t occlusionRays = 0;
    cache::RgbeEncodeCounts clamped;
};

// Gathers the tiles `tiles` (indices into the width-wide image's tiles) of
// every tree in in.forest on `threads` threads (0: all cores), at most
// 2 × threads tiles in flight, and hands each to `consume` in the order of
// `tiles`, one at a time on one thread. Once `stop` (may be null) reads true
// no further tile is started; those in flight are still handed over.
GatherTotals gatherTiles(const GatherInputs& in, int width, const std::vector<uint32_t>& tiles,
                         uint32_t treeOffset, int threads, const std::atomic<bool>* stop,
                         const std::function<void(GatheredTile&)>& consume);

}  // namespace relume
