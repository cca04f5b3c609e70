#include "relume/precompute/precompute.h"

#include <chrono>
#include <cstring>
#include <filesystem>

#include <tbb/parallel_pipeline.h>
#include <tbb/task_arena.h>
#include <nlohmann/json.hpp>

#include "relume/cache_format/reader.h"
#include "relume/cache_format/rgbe.h"
#include "relume/cache_format/writer.h"
#include "relume/core/error.h"
#include "relume/core/log.h"
#include "relume/core/progress.h"
#include "relume/precompute/gather.h"
#include "relume/precompute/gbuffer.h"
#include "relume/precompute/trees.h"
#include "relume/scene/emission.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/scene.h"

namespace relume {

static_assert(kTileSize == static_cast<int>(cache::kTileSize), "gather tiles are cache tiles");

std::atomic<bool> gPrecomputeInterrupt{false};

float defaultClampDistance(const Scene& scene) {
    return 0.01f * scene.bounds.diagonal();
}

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) {
    return std::chrono::duration<double>(Clock::now() - t).count();
}

void copy3(float* out, const glm::vec3& v) {
    out[0] = v.x, out[1] = v.y, out[2] = v.z;
}

cache::CameraRecord cameraRecord(const Camera& c) {
    cache::CameraRecord r{};
    copy3(r.eyeWorld, c.eyeWorld);
    for (int col = 0; col < 3; ++col)
        for (int row = 0; row < 3; ++row)
            r.worldFromCamera[col * 3 + row] = c.worldFromCamera[col][row];
    r.yfovRad = c.yfovRad;
    return r;
}

cache::KeyRecord keyRecord(const Key& k) {
    cache::KeyRecord r{};
    copy3(r.positionWorld, k.light.positionWorld);
    copy3(r.directionWorld, k.light.directionWorld);
    bool spot = k.light.type == PunctualLight::Type::Spot;
    r.profile =
        static_cast<uint32_t>(spot ? cache::EmissionProfile::Spot : cache::EmissionProfile::Point);
    r.treesShot = k.trees;
    r.innerConeRad = spot ? k.light.innerConeRad : 0.0f;
    r.outerConeRad = spot ? k.light.outerConeRad : 0.0f;
    r.densityPeakPerSr = static_cast<float>(1.0 / emissionSolidAngle(k.light));
    copy3(r.powerWatts, k.light.totalPowerWatts());
    return r;
}

cache::TreeRecord treeRecord(const Tree& t) {
    cache::TreeRecord r{};
    r.keyIndex = t.key;
    r.flags = t.hit ? 0 : cache::kTreeFlagMissed;
    copy3(r.x1World, t.x1);
    copy3(r.n1World, t.n1);
    copy3(r.rho1, t.rho1);
    r.denominator = t.denominator;
    return r;
}

std::vector<cache::GBufferSample> gbufferRecords(const GBuffer& g) {
    std::vector<cache::GBufferSample> out(g.samples.size());
    for (size_t i = 0; i < g.samples.size(); ++i) {
        const GBufferSample& s = g.samples[i];
        copy3(out[i].positionWorld, s.position);
        copy3(out[i].normalWorld, s.normal);
        copy3(out[i].albedo, s.albedo);
        out[i].flags = s.valid() ? cache::kGBufferFlagHit : 0;
    }
    return out;
}

// One tile in flight through the pipeline.
struct TileWork {
    uint32_t tileIndex = 0;
    TileImages images;
    std::vector<uint32_t> trees;  // non-black trees, ascending
    std::vector<uint8_t> chunks;  // their RGBE chunks
    cache::RgbeEncodeCounts clamped;
};

}  // namespace

PrecomputeReport runPrecompute(const Scene& scene, const Camera& camera,
                               const std::vector<Key>& keys, const PrecomputeSettings& s,
                               const std::string& cacheDir, const std::string& settingsJson,
                               bool resume) {
    PrecomputeReport report;
    const auto start = Clock::now();
    const int threads = s.threads > 0 ? s.threads : tbb::this_task_arena::max_concurrency();
    tbb::task_arena arena(threads);

    auto t = Clock::now();
    RayTracer tracer(scene);
    report.seconds.load = since(t);

    t = Clock::now();
    ShootSettings shoot;
    shoot.split = s.split;
    shoot.maxDepth = s.maxDepth;
    shoot.seed = s.seed;
    shoot.dependent = s.dependent;
    shoot.threads = threads;
    Forest forest = shootForest(scene, tracer, keys, shoot);
    report.shootRays = forest.raysTraced;
    report.seconds.shoot = since(t);

    t = Clock::now();
    computeDenominators(forest, keys, tracer, threads);
    for (const Tree& tree : forest.trees) report.denominatorRays += tree.hit ? keys.size() : 0;
    report.seconds.denominators = since(t);

    t = Clock::now();
    GBuffer gbuffer;
    arena.execute([&] {
        gbuffer =
            renderGBuffer(scene, tracer, camera, s.width, s.height, s.samplesPerPixel, s.seed);
    });
    report.gbufferRays = gbuffer.samples.size();
    report.seconds.gbuffer = since(t);

    cache::WriterOptions wopt;
    wopt.maxSegmentBytes = s.segmentBytes;
    wopt.syncToDisk = s.syncToDisk;
    const uint64_t hash = sceneHash(scene, camera);
    std::unique_ptr<cache::CacheWriter> writer;
    if (resume) {
        {
            cache::CacheReader existing(cacheDir, {});
            if (existing.info().sceneHash != hash)
                throw FileError(cacheDir, "cache",
                                "was built for another scene or camera (scene hash differs); use "
                                "--force to rebuild");
            // The scene's path may differ (run from elsewhere): its hash was checked above.
            auto withoutScene = [](const std::string& text) {
                nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
                if (j.is_object()) j.erase("scene");
                return j.dump();
            };
            if (existing.layers().size() != 1 ||
                withoutScene(existing.manifest().layerSettings(0)) != withoutScene(settingsJson))
                throw FileError(
                    cacheDir, "cache",
                    "was built with other settings, so it cannot be resumed; use --force to "
                    "rebuild. Its settings: " +
                        existing.manifest().layerSettings(existing.layers().size() - 1));
        }
        writer = std::make_unique<cache::CacheWriter>(cache::CacheWriter::open(cacheDir, wopt));
    } else {
        cache::CacheSetup setup;
        setup.width = static_cast<uint32_t>(s.width);
        setup.height = static_cast<uint32_t>(s.height);
        setup.samplesPerPixel = static_cast<uint32_t>(s.samplesPerPixel);
        setup.camera = cameraRecord(camera);
        setup.sceneHash = hash;
        cache::LayerSetup layer;
        layer.seed = s.seed;
        layer.settings = settingsJson;
        for (const Key& k : keys) layer.keys.push_back(keyRecord(k));
        for (const Tree& tree : forest.trees) layer.trees.push_back(treeRecord(tree));
        writer = std::make_unique<cache::CacheWriter>(cache::CacheWriter::create(
            cacheDir, setup, gbufferRecords(gbuffer), std::move(layer), wopt));
    }

    std::vector<uint32_t> todo = writer->tilesToDo();
    report.tilesTotal = writer->tileCount();
    report.tilesResumed = report.tilesTotal - todo.size();
    if (report.tilesResumed > 0 && !s.quiet)
        log::info("resuming: " + std::to_string(report.tilesResumed) + " of " +
                  std::to_string(report.tilesTotal) + " tiles are already in the cache");

    GatherSettings gather;
    gather.maxGeometryTerm = 1.0f / (s.clampDistance * s.clampDistance);
    gather.discontinuity = s.discontinuity;
    const uint32_t tilesX =
        (static_cast<uint32_t>(s.width) + cache::kTileSize - 1) / cache::kTileSize;
    t = Clock::now();
    Progress progress("gather", todo.size(), "tiles", s.quiet);
    size_t next = 0;
    std::atomic<uint64_t> gatherRays{0};
    cache::RgbeEncodeCounts clamped;
    arena.execute([&] {
        tbb::parallel_pipeline(
            static_cast<size_t>(2 * threads),
            tbb::make_filter<void, TileWork*>(tbb::filter_mode::serial_in_order,
                                              [&](tbb::flow_control& fc) -> TileWork* {
                                                  if (next >= todo.size() ||
                                                      gPrecomputeInterrupt.load()) {
                                                      fc.stop();
                                                      return nullptr;
                                                  }
                                                  auto* w = new TileWork;
                                                  w->tileIndex = todo[next++];
                                                  return w;
                                              }) &
                tbb::make_filter<TileWork*, TileWork*>(
                    tbb::filter_mode::parallel,
                    [&](TileWork* w) {
                        int tx = static_cast<int>(w->tileIndex % tilesX),
                            ty = static_cast<int>(w->tileIndex / tilesX);
                        gatherTile(forest, gbuffer, tracer, gather, tx, ty, w->images);
                        gatherRays += w->images.occlusionRays;
                        for (uint32_t tree = 0; tree < forest.trees.size(); ++tree) {
                            if (!w->images.nonBlack[tree]) continue;
                            size_t at = w->chunks.size();
                            w->chunks.resize(at + cache::kChunkBytes);
                            cache::encodeRgbeChunk(
                                &w->images.rgb[static_cast<size_t>(tree) * cache::kPixelsPerTile].x,
                                w->chunks.data() + at, &w->clamped);
                            w->trees.push_back(tree);
                        }
                        return w;
                    }) &
                tbb::make_filter<TileWork*, void>(
                    tbb::filter_mode::serial_in_order, [&](TileWork* w) {
                        std::unique_ptr<TileWork> owned(w);
                        writer->writeTile(w->tileIndex, w->trees.data(), w->chunks.data(),
                                          w->trees.size());
                        clamped.negative += w->clamped.negative;
                        clamped.notANumber += w->clamped.notANumber;
                        clamped.overflow += w->clamped.overflow;
                        ++report.tilesGathered;
                        progress.advance();
                    }));
    });
    progress.finish();
    report.seconds.gather = since(t);
    report.gatherRays = gatherRays.load();
    report.rgbeClamped = clamped.total();
    if (gPrecomputeInterrupt.load()) {
        report.interrupted = true;  // the writer's destructor drops the uncommitted segment
    } else {
        writer->commit();
    }
    writer.reset();
    for (const auto& entry : std::filesystem::directory_iterator(cacheDir))
        if (entry.is_regular_file()) report.cacheBytes += entry.file_size();
    report.seconds.total = since(start);
    return report;
}

}  // namespace relume
