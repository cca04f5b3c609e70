#include "relume/precompute/dry_run.h"

#include <algorithm>
#include <cstdarg>
#include <cstdio>

#include "relume/cache_format/format.h"
#include "relume/core/memory.h"
#include "relume/core/stopwatch.h"
#include "relume/scene/gbuffer.h"
#include "relume/transport/transport.h"

namespace relume {

DryRunModel modelDryRun(const Scene& scene, const Camera& camera, const std::vector<Key>& keys,
                        const PrecomputeSettings& s) {
    PrecomputeReport phases;
    GatherInputs in = prepareGather(scene, camera, keys, s, phases);
    const Forest& forest = in.forest;
    const GBuffer& g = in.gbuffer;
    DryRunModel m;
    m.keys = keys.size();
    m.trees = forest.trees.size();
    m.vpls = forest.vpls.size();
    m.samples = g.samples.size();
    for (const auto& x : g.samples) m.samplesHit += x.valid();
    for (const Tree& t : forest.trees) m.treesHit += t.hit;
    m.shootRays = forest.raysTraced;
    m.denominatorRays = m.treesHit * keys.size();
    m.gbufferRays = g.samples.size();
    // Time one tile near the centre; scale by candidate (VPL, sample) pairs.
    int tilesX = (s.width + kTileSize - 1) / kTileSize,
        tilesY = (s.height + kTileSize - 1) / kTileSize;
    TileImages tile;
    Stopwatch watch;
    gatherTile(forest, g, *in.tracer, in.gather, tilesX / 2, tilesY / 2, tile);
    m.tileSeconds = watch.seconds();
    m.tileRays = tile.occlusionRays;
    uint64_t tileSamples = 0;
    for (int y = tilesY / 2 * kTileSize; y < std::min(s.height, (tilesY / 2 + 1) * kTileSize); ++y)
        for (int x = tilesX / 2 * kTileSize; x < std::min(s.width, (tilesX / 2 + 1) * kTileSize);
             ++x)
            for (int k = 0; k < s.samplesPerPixel; ++k) tileSamples += g.pixel(x, y)[k].valid();
    double scale =
        tileSamples ? static_cast<double>(m.samplesHit) / static_cast<double>(tileSamples) : 0.0;
    uint64_t nonBlack = 0;
    for (uint8_t b : tile.nonBlack) nonBlack += b;
    m.threads = workerThreads(s.threads);
    m.gatherRays = static_cast<double>(tile.occlusionRays) * scale;
    m.gatherSeconds = m.tileSeconds * scale / m.threads;
    m.tiles = static_cast<uint64_t>(tilesX) * static_cast<uint64_t>(tilesY);
    m.bulkBytes = static_cast<double>(m.tiles) * static_cast<double>(forest.trees.size()) *
                  cache::kChunkBytes;
    m.occupancy = forest.trees.empty()
                      ? 0.0
                      : static_cast<double>(nonBlack) / static_cast<double>(forest.trees.size());
    m.metadataBytes = static_cast<double>(g.samples.size()) * sizeof(cache::GBufferSample) +
                      static_cast<double>(forest.trees.size()) * sizeof(cache::TreeRecord);
    m.memory = estimateMemory(s, forest.trees.size());
    m.budgetBytes = memoryBudgetBytes();
    return m;
}

namespace {

[[gnu::format(printf, 2, 3)]] void appendf(std::string& out, const char* format, ...) {
    char line[1024];
    va_list args;
    va_start(args, format);
    std::vsnprintf(line, sizeof line, format, args);
    va_end(args);
    out += line;
}

}  // namespace

std::string dryRunText(const DryRunModel& m) {
    std::string out;
    appendf(out, "dry run (nothing written):\n");
    appendf(
        out, "  keys %llu, trees %llu (%llu hit), VPLs %llu, G-buffer samples %llu (%llu hit)\n",
        static_cast<unsigned long long>(m.keys), static_cast<unsigned long long>(m.trees),
        static_cast<unsigned long long>(m.treesHit), static_cast<unsigned long long>(m.vpls),
        static_cast<unsigned long long>(m.samples), static_cast<unsigned long long>(m.samplesHit));
    appendf(out, "  rays: shooting %llu, D(s) %llu, G-buffer %llu, gathering ~%.3g\n",
            static_cast<unsigned long long>(m.shootRays),
            static_cast<unsigned long long>(m.denominatorRays),
            static_cast<unsigned long long>(m.gbufferRays), m.gatherRays);
    appendf(out,
            "  cache: %llu tiles x %llu trees; bulk at most %s, ~%s at the centre tile's "
            "occupancy (%.0f %%), plus %s of metadata\n",
            static_cast<unsigned long long>(m.tiles), static_cast<unsigned long long>(m.trees),
            humanBytes(m.bulkBytes).c_str(), humanBytes(m.bulkBytes * m.occupancy).c_str(),
            100.0 * m.occupancy, humanBytes(m.metadataBytes).c_str());
    appendf(out, "  memory: ~%s (tiles in flight %s, trees %s, G-buffer %s; budget %s)\n",
            humanBytes(static_cast<double>(m.memory.total())).c_str(),
            humanBytes(static_cast<double>(m.memory.tilesInFlight)).c_str(),
            humanBytes(static_cast<double>(m.memory.trees)).c_str(),
            humanBytes(static_cast<double>(m.memory.gbuffer)).c_str(),
            humanBytes(static_cast<double>(m.budgetBytes)).c_str());
    appendf(out, "  time: gathering ~%.1f s on %d threads (from one tile: %.3f s for %llu rays)\n",
            m.gatherSeconds, m.threads, m.tileSeconds, static_cast<unsigned long long>(m.tileRays));
    return out;
}

}  // namespace relume
