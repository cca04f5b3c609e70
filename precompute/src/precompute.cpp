#include "relume/precompute/precompute.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include <fmt/format.h>
#include <tbb/task_arena.h>

#include "relume/cache_format/reader.h"
#include "relume/cache_format/rgbe.h"
#include "relume/cache_format/writer.h"
#include "relume/core/error.h"
#include "relume/core/log.h"
#include "relume/core/memory.h"
#include "relume/core/progress.h"
#include "relume/core/stopwatch.h"
#include "relume/estimator/estimator.h"
#include "relume/estimator/records.h"
#include "relume/scene/gbuffer.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/scene.h"
#include "relume/transport/surface.h"

namespace relume {

std::atomic<bool> gPrecomputeInterrupt{false};

const QualityPreset* qualityPreset(const std::string& name) {
    static const QualityPreset kPresets[] = {
        // The defaults: fastest to a first look.
        {"preview", 1, 1, 0.01f, 0, false, 0, 0},
        // Final frames: antialiased (4 G-buffer samples, 16 for the direct
        // light), a clamp of 5 % of the diagonal whose removed energy 16
        // compensation rays restore, stratified keys, 32 trees per key
        // gathered 2×2-interleaved (docs/precompute.md, "Quality presets,
        // measured").
        {"final", 4, 32, 0.05f, 16, true, 16, 2},
    };
    for (const QualityPreset& p : kPresets)
        if (name == p.name) return &p;
    return nullptr;
}

uint32_t shardFirstTree(uint32_t trees, uint32_t shard, uint32_t shards) {
    return static_cast<uint32_t>(uint64_t{trees} * shard / shards);
}

namespace {

// The layers of `shards` shards (one when shards is 1 and recorded is not a
// shard) of `forest`'s trees: shard j's settings say "shard": [j, N], the
// first layer adds `keys`.
std::vector<cache::LayerSetup> shardLayers(const BuildSettings& recorded, uint64_t seed,
                                           const std::vector<Key>& keys, const Forest& forest,
                                           uint32_t shards) {
    const auto trees = static_cast<uint32_t>(forest.trees.size());
    std::vector<cache::LayerSetup> layers;
    for (uint32_t j = 0; j < shards; ++j) {
        cache::LayerSetup layer;
        layer.seed = seed;
        BuildSettings part = recorded;
        if (recorded.shardCount > 0) part.shardIndex = j;
        layer.settings = toJson(part);
        if (j == 0)
            for (const Key& k : keys) layer.keys.push_back(estimator::keyRecord(k));
        for (uint32_t t = shardFirstTree(trees, j, shards);
             t < shardFirstTree(trees, j + 1, shards); ++t)
            layer.trees.push_back(estimator::treeRecord(forest.trees[t]));
        layers.push_back(std::move(layer));
    }
    return layers;
}

// Keeps shard `shard` of `shards` of the forest's trees (their VPLs stay where
// they are), the first of them the cache's tree `cacheFirstTree + first`.
// Returns that cache index.
uint32_t keepShardTrees(Forest& forest, uint32_t shard, uint32_t shards, uint32_t cacheFirstTree) {
    const auto trees = static_cast<uint32_t>(forest.trees.size());
    const uint32_t begin = shardFirstTree(trees, shard, shards);
    const uint32_t end = shardFirstTree(trees, shard + 1, shards);
    forest.trees.erase(forest.trees.begin() + end, forest.trees.end());
    forest.trees.erase(forest.trees.begin(), forest.trees.begin() + begin);
    forest.firstTree = cacheFirstTree + begin;
    return forest.firstTree;
}

}  // namespace

MemoryEstimate estimateMemory(const PrecomputeSettings& s, uint64_t treeCount) {
    MemoryEstimate m;
    // Sizes up to 2^16 × 2^16 × 2^10 samples and 2^40 trees cannot overflow
    // 64 bits with these per-item sizes; the callers check those ranges first.
    const uint64_t samples = static_cast<uint64_t>(s.width) * static_cast<uint64_t>(s.height) *
                             static_cast<uint64_t>(s.samplesPerPixel);
    m.gbuffer = samples * (sizeof(GBufferSample) + sizeof(cache::GBufferSample));
    m.trees = treeCount * (sizeof(Tree) + sizeof(cache::TreeRecord) +
                           (1 + static_cast<uint64_t>(s.split)) * sizeof(Vpl));
    const uint64_t threads = static_cast<uint64_t>(workerThreads(s.threads));
    const uint64_t tilesX = (static_cast<uint64_t>(s.width) + kTileSize - 1) / kTileSize,
                   tilesY = (static_cast<uint64_t>(s.height) + kTileSize - 1) / kTileSize;
    const uint64_t inFlight = std::min(2 * threads, tilesX * tilesY);
    m.tilesInFlight =
        inFlight * treeCount *
        (cache::kPixelsPerTile * sizeof(glm::vec3) + cache::kChunkBytes + 1 + sizeof(uint32_t));
    return m;
}

BuildSettings recordedSettings(const PrecomputeSettings& s, const std::vector<Key>& keys,
                               const std::string& scenePath) {
    BuildSettings b;
    b.program = "relume-precompute";
    b.formatVersion = cache::kFormatVersion;
    static_cast<BuildParameters&>(b) = s;
    b.treesPerKey = keys.empty() ? 0 : keys.front().trees;
    for (const Key& k : keys)
        if (k.trees != b.treesPerKey) b.treesPerKey = 0;  // mixed: see the key records
    if (!(static_cast<float>(s.clampDistance) > 0.0f)) b.compensationRays = 0;
    b.scenePath = std::filesystem::absolute(scenePath).lexically_normal().string();
    return b;
}

GatherInputs prepareGather(const Scene& scene, const Camera& camera, const std::vector<Key>& keys,
                           const PrecomputeSettings& s, PrecomputeReport& report,
                           uint32_t firstKey) {
    PreparePhases phases;
    GatherInputs in = prepareGather(scene, camera, keys, s, s.threads, phases, firstKey);
    report.seconds.load = phases.load;
    report.seconds.shoot = phases.shoot;
    report.seconds.denominators = phases.denominators;
    report.seconds.gbuffer = phases.gbuffer;
    report.seconds.compensation = phases.compensation;
    report.shootRays = phases.shootRays;
    report.denominatorRays = phases.denominatorRays;
    report.gbufferRays = phases.gbufferRays;
    report.compensationPoints = phases.compensationPoints;
    return in;
}

namespace {

// Gathers tiles `todo` of the trees in `in.forest` (the cache's trees
// treeOffset.. of the writer's last layer) and writes them, tile-major, on
// s.threads threads; stops early on gPrecomputeInterrupt.
void gatherIntoCache(cache::CacheWriter& writer, const GatherInputs& in,
                     const std::vector<uint32_t>& todo, const PrecomputeSettings& s,
                     uint32_t treeOffset, PrecomputeReport& report) {
    Stopwatch t;
    Progress progress("gather", todo.size(), "tiles", s.quiet);
    const GatherTotals totals = relume::gatherTiles(
        in, s.width, todo, treeOffset, s.threads, &gPrecomputeInterrupt, [&](GatheredTile& tile) {
            writer.writeTile(tile.tileIndex, tile.trees.data(), tile.chunks.data(),
                             tile.trees.size());
            progress.advance();
        });
    progress.finish();
    report.tilesGathered += totals.tiles;
    report.seconds.gather = t.seconds();
    report.gatherRays = totals.occlusionRays;
    report.rgbeClamped = totals.clamped.total();
}

// Commits what was gathered unless interrupted (the writer's destructor
// then drops the uncommitted segment), and sizes the cache.
void finish(std::unique_ptr<cache::CacheWriter> writer, const std::string& cacheDir,
            const Stopwatch& start, PrecomputeReport& report) {
    if (gPrecomputeInterrupt.load())
        report.interrupted = true;
    else
        writer->commit();
    writer.reset();
    for (const auto& entry : std::filesystem::directory_iterator(cacheDir))
        if (entry.is_regular_file()) report.cacheBytes += entry.file_size();
    report.seconds.total = start.seconds();
}

}  // namespace

PrecomputeReport runPrecompute(const Scene& scene, const Camera& camera,
                               const std::vector<Key>& keys, const PrecomputeSettings& s,
                               const std::string& cacheDir, const BuildSettings& recorded,
                               bool resume) {
    PrecomputeReport report;
    const Stopwatch start;
    GatherInputs in = prepareGather(scene, camera, keys, s, report);
    const Forest& forest = in.forest;
    const std::string settingsJson = toJson(recorded);

    cache::WriterOptions wopt;
    wopt.maxSegmentBytes = s.segmentBytes;
    wopt.syncToDisk = s.syncToDisk;
    if (s.shardCount > 0) {
        // Shard I numbers its segments I, I + N, ...: distinct across the shards.
        wopt.segmentNumberFirst = s.shardIndex;
        wopt.segmentNumberStride = s.shardCount;
        wopt.layerToWrite = s.shardIndex;
    }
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
            // A shard I of N holds the N layers' records and builds layer I.
            const size_t layers = existing.layers().size();
            if (layers != (s.shardCount > 0 ? s.shardCount : 1) ||
                !buildSettingsFromJson(existing.manifest().layerSettings(s.shardIndex), cacheDir)
                     .sameBuildAs(recorded))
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
        setup.camera = estimator::cameraRecord(camera);
        setup.sceneHash = hash;
        if (in.surface) setup.surface = surfaceAtlasRecords(*in.surface);
        // One layer; a shard I of N the N shards' layers (their keys, trees and
        // settings: the same in every shard), of which it builds layer I.
        std::vector<cache::LayerSetup> layers =
            shardLayers(recorded, s.seed, keys, forest, s.shardCount > 0 ? s.shardCount : 1);
        writer = std::make_unique<cache::CacheWriter>(cache::CacheWriter::create(
            cacheDir, setup, estimator::gbufferRecords(in.gbuffer), std::move(layers), wopt));
    }

    std::vector<uint32_t> todo = writer->tilesToDo();
    report.tilesTotal = writer->tileCount();
    report.tilesResumed = report.tilesTotal - todo.size();
    if (report.tilesResumed > 0 && !s.quiet)
        log::info("resuming: " + std::to_string(report.tilesResumed) + " of " +
                  std::to_string(report.tilesTotal) + " tiles are already in the cache");

    // A shard gathers its own trees only.
    const uint32_t firstTree =
        s.shardCount > 0 ? keepShardTrees(in.forest, s.shardIndex, s.shardCount, 0) : 0;
    gatherIntoCache(*writer, in, todo, s, firstTree, report);
    finish(std::move(writer), cacheDir, start, report);
    return report;
}

namespace {

// An append's cache must be this scene's and camera's and built with the
// append's settings (a layer may have its own keys and trees per key; a
// merged cache's layers are shards, and an appended layer is not).
void requireAppendable(const cache::CacheReader& existing, const Scene& scene, const Camera& camera,
                       const std::string& cacheDir, const BuildSettings& recorded) {
    if (existing.info().sceneHash != sceneHash(scene, camera))
        throw FileError(cacheDir, "cache",
                        "was built for another scene or camera (scene hash differs): keys "
                        "cannot be appended to it");
    const BuildSettings base =
        buildSettingsFromJson(existing.manifest().layerSettings(0), cacheDir);
    BuildSettings mine = recorded;
    mine.keys = base.keys, mine.treesPerKey = base.treesPerKey;
    mine.scenePath = base.scenePath;
    if (!mine.sameBuildApartFromShard(base))
        throw FileError(cacheDir, "cache",
                        "was built with other settings than this append's: " +
                            existing.manifest().layerSettings(0));
}

// An append gathers on the atlas and texels this relume makes of the scene:
// they must be the cache's own, or the new trees' light would land on other
// points (an atlas made by another relume: other padding, packing or
// rasterising rules).
void requireSameAtlas(const cache::ManifestView& m, const GatherInputs& in,
                      const std::string& cacheDir) {
    if (!in.surface || !m.atlas) return;  // a screen cache: refused by its settings already
    const cache::SurfaceAtlasSetup mine = surfaceAtlasRecords(*in.surface);
    const cache::AtlasRecord& a = *m.atlas;
    std::string what;
    if (a.paddingTexels != mine.atlas.paddingTexels)
        what = fmt::format("its padding is {} texels, this relume's {}", a.paddingTexels,
                           mine.atlas.paddingTexels);
    else if (a.chartCount != mine.atlas.chartCount || a.triangleCount != mine.atlas.triangleCount ||
             m.atlasTriangles.size() != mine.triangles.size() ||
             std::memcmp(m.atlasTriangles.data(), mine.triangles.data(),
                         mine.triangles.size() * sizeof(cache::AtlasTriangleRecord)) != 0)
        what = "its charts or UVs differ from this relume's";
    else if (const std::vector<cache::GBufferSample> texels = estimator::gbufferRecords(in.gbuffer);
             m.gbuffer.size() != texels.size() ||
             std::memcmp(m.gbuffer.data(), texels.data(),
                         texels.size() * sizeof(cache::GBufferSample)) != 0)
        what = "its texels' points differ from this relume's";
    if (!what.empty())
        throw FileError(cacheDir, "ATLS",
                        "the cache's atlas is not the one this relume makes of the scene (" + what +
                            "): keys cannot be appended to it; rebuild it with --force");
}

}  // namespace

PrecomputeReport appendLayer(const Scene& scene, const Camera& camera,
                             const std::vector<Key>& newKeys, const PrecomputeSettings& s,
                             const std::string& cacheDir, const BuildSettings& recorded) {
    PrecomputeReport report;
    const Stopwatch start;
    std::vector<Key> keys;
    std::vector<TreeFirstHit> existingTrees;
    uint32_t firstNewKey = 0, firstNewTree = 0;
    bool resume = false;
    {
        cache::CacheReader existing(cacheDir, {});
        requireAppendable(existing, scene, camera, cacheDir, recorded);
        keys = estimator::keysFromRecords(existing.keys());
        existingTrees = estimator::treesFromRecords(existing.trees());
        const auto layers = existing.layers();
        const cache::LayerRecord& last = layers[layers.size() - 1];
        if (existing.isComplete()) {
            firstNewKey = static_cast<uint32_t>(keys.size());
            firstNewTree = static_cast<uint32_t>(existingTrees.size());
            keys.insert(keys.end(), newKeys.begin(), newKeys.end());
        } else {
            // An interrupted append of these very keys continues; anything else is refused.
            bool same = layers.size() > 1 && last.keyCount == newKeys.size();
            for (size_t k = 0; same && k < newKeys.size(); ++k) {
                const cache::KeyRecord a = estimator::keyRecord(newKeys[k]);
                const cache::KeyRecord& b = existing.keys()[last.firstKey + k];
                same = std::memcmp(&a, &b, sizeof a) == 0;
            }
            if (!same)
                throw FileError(cacheDir, "layer " + std::to_string(layers.size() - 1),
                                "is incomplete and is not an append of these keys: finish it "
                                "first (run its own command again)");
            firstNewKey = last.firstKey;
            firstNewTree = last.firstTree;
            existingTrees.resize(firstNewTree);
            resume = true;
        }
    }
    GatherInputs in = prepareGather(scene, camera, keys, s, report, firstNewKey);
    {
        cache::ReaderOptions quick;
        quick.verifyChecksums = false;
        requireSameAtlas(cache::CacheReader(cacheDir, quick).manifest(), in, cacheDir);
    }
    in.forest.firstTree = firstNewTree;
    cache::WriterOptions wopt;
    wopt.maxSegmentBytes = s.segmentBytes;
    wopt.syncToDisk = s.syncToDisk;
    auto writer = std::make_unique<cache::CacheWriter>(cache::CacheWriter::open(cacheDir, wopt));
    if (!resume) {
        // D_new(s) = D_old(s) + Σ_{added keys} n_k pl_k g_k for the trees already there.
        const int threads = workerThreads(s.threads);
        tbb::task_arena arena(threads);
        const std::vector<Key> added(keys.begin() + firstNewKey, keys.end());
        arena.execute([&] { estimator::addKeysToDenominators(existingTrees, added, *in.tracer); });
        std::vector<double> grown;
        for (const TreeFirstHit& t : existingTrees) grown.push_back(t.denominator);
        cache::LayerSetup layer;
        layer.seed = s.seed;
        layer.settings = toJson(recorded);
        for (const Key& k : added) layer.keys.push_back(estimator::keyRecord(k));
        for (const Tree& tree : in.forest.trees) layer.trees.push_back(estimator::treeRecord(tree));
        writer->beginLayer(std::move(layer), grown);
    }
    std::vector<uint32_t> todo = writer->tilesToDo();
    report.tilesTotal = writer->tileCount();
    report.tilesResumed = report.tilesTotal - todo.size();
    if (report.tilesResumed > 0 && !s.quiet)
        log::info("resuming the append: " + std::to_string(report.tilesResumed) + " of " +
                  std::to_string(report.tilesTotal) + " tiles are already in the cache");
    gatherIntoCache(*writer, in, todo, s, firstNewTree, report);
    finish(std::move(writer), cacheDir, start, report);
    return report;
}

PrecomputeReport appendShard(const Scene& scene, const Camera& camera,
                             const std::vector<Key>& newKeys, const PrecomputeSettings& s,
                             const std::string& cacheDir, const std::string& shardDir,
                             const BuildSettings& recorded) {
    PrecomputeReport report;
    const Stopwatch start;
    cache::ReaderOptions quick;
    quick.verifyChecksums = false;
    cache::CacheReader existing(cacheDir, quick);
    requireAppendable(existing, scene, camera, cacheDir, recorded);
    if (!existing.isComplete())
        throw FileError(cacheDir, "cache",
                        "is incomplete: finish it before a distributed append (run its own "
                        "command again)");
    const cache::ManifestView& view = existing.manifest();
    std::vector<Key> keys = estimator::keysFromRecords(existing.keys());
    std::vector<TreeFirstHit> existingTrees = estimator::treesFromRecords(existing.trees());
    const auto firstNewKey = static_cast<uint32_t>(keys.size());
    const auto firstNewTree = static_cast<uint32_t>(existingTrees.size());
    keys.insert(keys.end(), newKeys.begin(), newKeys.end());
    GatherInputs in = prepareGather(scene, camera, keys, s, report, firstNewKey);
    requireSameAtlas(view, in, cacheDir);
    {
        // D_new(s) = D_old(s) + Σ_{added keys} n_k pl_k g_k for the cache's trees.
        const int threads = workerThreads(s.threads);
        tbb::task_arena arena(threads);
        arena.execute(
            [&] { estimator::addKeysToDenominators(existingTrees, newKeys, *in.tracer); });
    }
    // The grown build's layers: the cache's, then one per shard.
    std::vector<cache::LayerSetup> layers;
    for (uint32_t l = 0; l < view.layers.size(); ++l) {
        const cache::LayerRecord& r = view.layers[l];
        cache::LayerSetup layer;
        layer.seed = r.seed;
        layer.settings = view.layerSettings(l);
        layer.keys.assign(view.keys.data() + r.firstKey,
                          view.keys.data() + r.firstKey + r.keyCount);
        for (uint32_t t = r.firstTree; t < r.firstTree + r.treeCount; ++t)
            layer.trees.push_back(estimator::treeRecord(existingTrees[t]));
        layers.push_back(std::move(layer));
    }
    const auto cacheLayers = static_cast<uint32_t>(layers.size());
    for (cache::LayerSetup& layer : shardLayers(recorded, s.seed, newKeys, in.forest, s.shardCount))
        layers.push_back(std::move(layer));
    // Segment numbers after every number the cache has: nothing collides when
    // the shards' files are linked into it.
    uint32_t after = 0;
    for (const cache::SegmentRecord& r : view.segments) after = std::max(after, r.segmentIndex + 1);
    cache::WriterOptions wopt;
    wopt.maxSegmentBytes = s.segmentBytes;
    wopt.syncToDisk = s.syncToDisk;
    wopt.segmentNumberFirst = after + s.shardIndex;
    wopt.segmentNumberStride = s.shardCount;
    wopt.layerToWrite = cacheLayers + s.shardIndex;
    std::unique_ptr<cache::CacheWriter> writer;
    namespace fs = std::filesystem;
    if (fs::exists(fs::path(shardDir) / cache::kManifestFileName)) {
        {
            cache::CacheReader mine(shardDir, quick);
            const size_t count = mine.layers().size();
            if (count != layers.size() ||
                !buildSettingsFromJson(mine.manifest().layerSettings(wopt.layerToWrite), shardDir)
                     .sameBuildAs(recorded) ||
                mine.info().cacheId != existing.info().cacheId)
                throw FileError(shardDir, "cache",
                                "is not this append's shard, so it cannot be resumed; remove it");
        }
        writer = std::make_unique<cache::CacheWriter>(cache::CacheWriter::open(shardDir, wopt));
    } else {
        cache::CacheSetup setup;
        setup.width = existing.info().width;
        setup.height = existing.info().height;
        setup.samplesPerPixel = existing.info().samplesPerPixel;
        setup.camera = *view.camera;
        setup.sceneHash = existing.info().sceneHash;
        std::vector<cache::GBufferSample> gbuffer(view.gbuffer.data(),
                                                  view.gbuffer.data() + view.gbuffer.size());
        writer = std::make_unique<cache::CacheWriter>(cache::CacheWriter::create(
            shardDir, setup, std::move(gbuffer), std::move(layers), wopt));
    }
    std::vector<uint32_t> todo = writer->tilesToDo();
    report.tilesTotal = writer->tileCount();
    report.tilesResumed = report.tilesTotal - todo.size();
    const uint32_t first = keepShardTrees(in.forest, s.shardIndex, s.shardCount, firstNewTree);
    gatherIntoCache(*writer, in, todo, s, first, report);
    finish(std::move(writer), shardDir, start, report);
    return report;
}

void printReport(std::FILE* out, const PrecomputeReport& r, const std::string& cacheDir,
                 uint32_t compensationRays, uint64_t samples) {
    if (r.rgbeClamped > 0)
        log::warn(std::to_string(r.rgbeClamped) +
                  " pixel values were negative, NaN or too large for RGBE and were clamped");
    uint64_t rays = r.shootRays + r.denominatorRays + r.gbufferRays + r.gatherRays;
    double raySeconds =
        r.seconds.shoot + r.seconds.denominators + r.seconds.gbuffer + r.seconds.gather;
    std::fprintf(
        out,
        "relume-precompute: wrote %s (%s, %llu tiles%s)\n"
        "  rays: %.1f M (shoot %.2f M, D %.2f M, G-buffer %.2f M, gather %.1f M), %.1f "
        "Mrays/s\n"
        "  time: load %.2f s, shoot %.2f s, D %.2f s, G-buffer %.2f s, gather %.2f s, total "
        "%.2f s\n",
        cacheDir.c_str(), humanBytes(static_cast<double>(r.cacheBytes)).c_str(),
        static_cast<unsigned long long>(r.tilesTotal),
        r.tilesResumed ? (", " + std::to_string(r.tilesResumed) + " resumed").c_str() : "",
        static_cast<double>(rays) * 1e-6, static_cast<double>(r.shootRays) * 1e-6,
        static_cast<double>(r.denominatorRays) * 1e-6, static_cast<double>(r.gbufferRays) * 1e-6,
        static_cast<double>(r.gatherRays) * 1e-6,
        raySeconds > 0 ? static_cast<double>(rays) * 1e-6 / raySeconds : 0.0, r.seconds.load,
        r.seconds.shoot, r.seconds.denominators, r.seconds.gbuffer, r.seconds.gather,
        r.seconds.total);
    if (compensationRays > 0)
        std::fprintf(out,
                     "  compensation: %d ray(s) per G-buffer sample, %llu chain points "
                     "(%.2f per sample) in %.2f s\n",
                     static_cast<int>(compensationRays),
                     static_cast<unsigned long long>(r.compensationPoints),
                     samples
                         ? static_cast<double>(r.compensationPoints) / static_cast<double>(samples)
                         : 0.0,
                     r.seconds.compensation);
}

}  // namespace relume
