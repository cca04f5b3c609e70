#include "relume/transport/transport.h"

#include <tbb/parallel_for.h>
#include <tbb/parallel_pipeline.h>
#include <tbb/task_arena.h>

#include <fmt/format.h>

#include "relume/cache_format/format.h"
#include "relume/core/stopwatch.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"

namespace relume {

static_assert(kTileSize == static_cast<int>(cache::kTileSize), "gather tiles are cache tiles");

float defaultClampDistance(const Scene& scene) {
    return 0.01f * scene.bounds.diagonal();
}

float maxGeometryTerm(const BuildParameters& p) {
    const auto c = static_cast<float>(p.clampDistance);
    return c > 0.0f ? 1.0f / (c * c) : kInfinity;
}

int workerThreads(int threads) {
    return threads > 0 ? threads : tbb::this_task_arena::max_concurrency();
}

GatherInputs prepareGather(const Scene& scene, const Camera& camera, const std::vector<Key>& keys,
                           const BuildParameters& p, int threadCount, PreparePhases& phases,
                           uint32_t firstKey) {
    GatherInputs in;
    const int threads = workerThreads(threadCount);
    tbb::task_arena arena(threads);

    Stopwatch t;
    in.tracer = std::make_unique<RayTracer>(scene);
    phases.load = t.lap();

    ShootSettings shoot;
    static_cast<BuildParameters&>(shoot) = p;
    shoot.threads = threads;
    shoot.firstKey = firstKey;
    in.forest = shootForest(scene, *in.tracer, keys, shoot);
    phases.shootRays = in.forest.raysTraced;
    phases.shoot = t.lap();

    computeDenominators(in.forest, keys, *in.tracer, threads);
    for (const Tree& tree : in.forest.trees) phases.denominatorRays += tree.hit ? keys.size() : 0;
    phases.denominators = t.lap();

    if (p.surface) {
        auto surface =
            std::make_shared<SurfaceTexels>(makeSurfaceTexels(scene, p.texelSize, p.texelBudget));
        if (surface->atlas.width != static_cast<uint32_t>(p.width) ||
            surface->atlas.height != static_cast<uint32_t>(p.height) || p.samplesPerPixel != 1)
            throw std::invalid_argument(fmt::format(
                "the surface build's atlas is {}x{} texels at 1 sample, the parameters say {}x{} "
                "at {}",
                surface->atlas.width, surface->atlas.height, p.width, p.height, p.samplesPerPixel));
        in.gbuffer = surfaceGBuffer(scene, *surface);
        in.gather.irradiance = true;
        // Mates within the texels of an n × n block and a texel beyond.
        in.gather.maxMateDistance =
            static_cast<float>(p.discontinuity + 1) * 1.5f * surface->texelSizeWorld;
        in.surface = std::move(surface);
    } else {
        arena.execute([&] {
            in.gbuffer = renderGBuffer(scene, *in.tracer, camera, p.width, p.height,
                                       p.samplesPerPixel, p.seed);
        });
        phases.gbufferRays = in.gbuffer.samples.size();
    }
    phases.gbuffer = t.lap();

    in.gather.maxGeometryTerm = maxGeometryTerm(p);
    in.gather.discontinuity = p.discontinuity;
    const auto clampDistance = static_cast<float>(p.clampDistance);
    if (p.compensationRays > 0 && clampDistance > 0.0f) {
        const GBuffer& g = in.gbuffer;
        arena.execute([&] {
            in.compensation = std::make_unique<Compensation>(buildCompensation(
                scene, *in.tracer, g.samples.size(),
                [&](size_t i, glm::vec3& x, glm::vec3& n, glm::vec3& a) {
                    const GBufferSample& gs = g.samples[i];
                    // A texel's irradiance: ρ_x = π stands for its ρ_x/π left
                    // out (the chains' T_j carry ρ_x as their first factor).
                    x = gs.position, n = gs.normal, a = p.surface ? glm::vec3(kPi) : gs.albedo;
                    return gs.valid();
                },
                clampDistance, p.compensationRays, p.seed));
        });
        in.gather.compensation = in.compensation.get();
        phases.compensationPoints = in.compensation->points.size();
        phases.compensation = t.lap();
    }
    return in;
}

bool prepareTiles(GatherInputs& in, int width, int height, int threadCount, size_t maxBytes) {
    const int tilesX = (width + kTileSize - 1) / kTileSize;
    const int tilesY = (height + kTileSize - 1) / kTileSize;
    std::vector<PreparedTile> tiles(static_cast<size_t>(tilesX) * static_cast<size_t>(tilesY));
    std::atomic<size_t> bytes{0};
    tbb::task_arena arena(workerThreads(threadCount));
    arena.execute([&] {
        tbb::parallel_for(size_t{0}, tiles.size(), [&](size_t t) {
            if (bytes.load() > maxBytes) return;  // over budget: the rest is not needed
            prepareTile(in.gbuffer, *in.tracer, in.gather, static_cast<int>(t) % tilesX,
                        static_cast<int>(t) / tilesX, tiles[t]);
            bytes += tiles[t].bytes();
        });
    });
    if (bytes.load() > maxBytes) return false;
    in.preparedTiles = std::move(tiles);
    return true;
}

GatherTotals gatherTiles(const GatherInputs& in, int width, const std::vector<uint32_t>& tiles,
                         uint32_t treeOffset, int threadCount, const std::atomic<bool>* stop,
                         const std::function<void(GatheredTile&)>& consume) {
    const int threads = workerThreads(threadCount);
    tbb::task_arena arena(threads);
    const Forest& forest = in.forest;
    const RayTracer& tracer = *in.tracer;
    const uint32_t tilesX =
        (static_cast<uint32_t>(width) + cache::kTileSize - 1) / cache::kTileSize;
    size_t next = 0;
    std::atomic<uint64_t> rays{0};
    GatherTotals totals;
    arena.execute([&] {
        tbb::parallel_pipeline(
            static_cast<size_t>(2 * threads),
            tbb::make_filter<void, GatheredTile*>(tbb::filter_mode::serial_in_order,
                                                  [&](tbb::flow_control& fc) -> GatheredTile* {
                                                      if (next >= tiles.size() ||
                                                          (stop && stop->load())) {
                                                          fc.stop();
                                                          return nullptr;
                                                      }
                                                      auto* w = new GatheredTile;
                                                      w->tileIndex = tiles[next++];
                                                      return w;
                                                  }) &
                tbb::make_filter<GatheredTile*, GatheredTile*>(
                    tbb::filter_mode::parallel,
                    [&](GatheredTile* w) {
                        int tx = static_cast<int>(w->tileIndex % tilesX),
                            ty = static_cast<int>(w->tileIndex / tilesX);
                        if (in.preparedTiles.empty())
                            gatherTile(forest, in.gbuffer, tracer, in.gather, tx, ty, w->images);
                        else
                            gatherTile(forest, in.preparedTiles[w->tileIndex], tracer, in.gather,
                                       w->images);
                        rays += w->images.occlusionRays;
                        for (uint32_t tree = 0; tree < forest.trees.size(); ++tree) {
                            if (!w->images.nonBlack[tree]) continue;
                            size_t at = w->chunks.size();
                            w->chunks.resize(at + cache::kChunkBytes);
                            cache::encodeRgbeChunk(
                                &w->images.rgb[static_cast<size_t>(tree) * cache::kPixelsPerTile].x,
                                w->chunks.data() + at, &w->clamped);
                            w->trees.push_back(treeOffset + tree);
                        }
                        return w;
                    }) &
                tbb::make_filter<GatheredTile*, void>(
                    tbb::filter_mode::serial_in_order, [&](GatheredTile* w) {
                        std::unique_ptr<GatheredTile> owned(w);
                        totals.clamped.negative += w->clamped.negative;
                        totals.clamped.notANumber += w->clamped.notANumber;
                        totals.clamped.overflow += w->clamped.overflow;
                        ++totals.tiles;
                        consume(*w);
                    }));
    });
    totals.occlusionRays = rays.load();
    return totals;
}

}  // namespace relume
