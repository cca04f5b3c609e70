// relume-inspect: info, verify, trees, thumbs, coverage and export-vdb on a
// cache (inspect.h; docs/inspect.md). OpenVDB code is in vdb_io.cpp.
#include "relume/tools/inspect.h"
#include "relume/core/stopwatch.h"

#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <numeric>
#include <set>

#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <nlohmann/json.hpp>

#include "relume/cache_format/compact.h"
#include "relume/cache_format/directory.h"
#include "relume/cache_format/errors.h"
#include "relume/cache_format/reader.h"
#include "relume/cache_format/rgbe.h"
#include "relume/cache_format/verify.h"
#include "relume/core/cli.h"
#include "relume/core/error.h"
#include "relume/core/file.h"
#include "relume/core/frame_path.h"
#include "relume/core/image.h"
#include "relume/core/log.h"
#include "relume/core/parse.h"
#include "relume/player/player.h"
#include "relume/scene/camera.h"
#include "relume/scene/limits.h"
#include "relume/scene/scene.h"
#include "relume/tools/plot.h"
#include "relume/tools/vdb_io.h"

namespace relume {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::string hex64(uint64_t v) {
    return fmt::format("{:016x}", v);
}

std::string mib(uint64_t bytes) {
    return fmt::format("{:.2f} MiB", static_cast<double>(bytes) / (1024.0 * 1024.0));
}

std::string fmtG(double v) {
    return fmt::format("{:.4g}", v);
}

std::string vecText(const float* v) {
    return fmt::format("{:.4g},{:.4g},{:.4g}", v[0], v[1], v[2]);
}

json vecJson(const float* v) {
    return {v[0], v[1], v[2]};
}

cache::CacheReader openUnverified(const std::string& dir) {
    cache::ReaderOptions options;
    options.verifyChecksums = false;  // inspection reads chunks itself (verify checks them all)
    options.adviseSequential = true;
    return cache::CacheReader(dir, options);
}

// Calls visit(tree, planar RGB of its chunk) for every stored chunk, tile by tile.
template <typename Visit>
void forEachChunk(const cache::CacheReader& reader, Visit&& visit) {
    std::vector<float> planar(3 * cache::kPixelsPerTile);
    for (uint32_t t = 0; t < reader.tileCount(); ++t) {
        for (const cache::TileRun& run : reader.tile(t))
            for (uint32_t c = 0; c < run.chunkCount; ++c) {
                cache::decodeRgbeChunk(run.chunk(c), planar.data());
                visit(run.treeIndices[c], t, planar.data());
            }
        reader.releaseTile(t);
    }
}

struct Summary {
    uint64_t hitTrees = 0, missedTrees = 0, zeroDTrees = 0, chunks = 0;
    uint32_t pointKeys = 0, spotKeys = 0;
    double dMin = 0, dMedian = 0, dMax = 0;
    float keyMin[3] = {0, 0, 0}, keyMax[3] = {0, 0, 0};
    uint64_t manifestBytes = 0, segmentBytes = 0;
};

Summary summarise(const cache::CacheReader& reader) {
    Summary s;
    std::vector<double> d;
    for (const cache::TreeRecord& t : reader.trees()) {
        if (t.flags & cache::kTreeFlagMissed) {
            ++s.missedTrees;
            continue;
        }
        ++s.hitTrees;
        if (!(t.denominator > 0)) ++s.zeroDTrees;
        d.push_back(t.denominator);
    }
    if (!d.empty()) {
        std::sort(d.begin(), d.end());
        s.dMin = d.front(), s.dMax = d.back(), s.dMedian = d[d.size() / 2];
    }
    bool first = true;
    for (const cache::KeyRecord& k : reader.keys()) {
        (k.profile == static_cast<uint32_t>(cache::EmissionProfile::Spot) ? s.spotKeys
                                                                          : s.pointKeys)++;
        for (int a = 0; a < 3; ++a) {
            s.keyMin[a] = first ? k.positionWorld[a] : std::min(s.keyMin[a], k.positionWorld[a]);
            s.keyMax[a] = first ? k.positionWorld[a] : std::max(s.keyMax[a], k.positionWorld[a]);
        }
        first = false;
    }
    for (uint32_t t = 0; t < reader.tileCount(); ++t) s.chunks += reader.tile(t).chunkCount();
    std::error_code ec;
    s.manifestBytes = fs::file_size(fs::path(reader.directory()) / cache::kManifestFileName, ec);
    s.segmentBytes = reader.segmentFileBytes();
    return s;
}

json layerSettingsJson(const cache::CacheReader& reader, uint32_t layer) {
    const std::string text = reader.manifest().layerSettings(layer);
    json parsed = json::parse(text, nullptr, false);
    return parsed.is_discarded() ? json(text) : parsed;
}

// What `info` says of the compact part: state, size, ranks and the errors
// relume-compact measured. Throws CorruptCacheError for a damaged one.
struct CompactSummary {
    std::string state = "absent";
    uint64_t bytes = 0;
    cache::CompactHeader header{};
    double meanRank = 0;
};

CompactSummary compactSummary(const cache::CacheReader& reader) {
    CompactSummary c;
    const cache::CompactFile file(reader.directory(), reader.manifest());
    if (file.state() == cache::CompactState::Absent) return c;
    c.bytes = file.fileBytes();
    c.header = file.view().header;
    if (file.state() == cache::CompactState::Stale) {
        c.state = "stale";
        return c;
    }
    c.state = "current";
    uint64_t ranks = 0, tiles = 0;
    for (const cache::CompactTileEntry& e : file.view().tiles)
        if (e.rank > 0) ranks += e.rank, ++tiles;
    c.meanRank = tiles ? static_cast<double>(ranks) / static_cast<double>(tiles) : 0;
    return c;
}

int runInfo(const cache::CacheReader& reader, bool asJson) {
    const cache::InfoRecord& info = reader.info();
    const Summary s = summarise(reader);
    const CompactSummary compact = compactSummary(reader);
    const uint64_t rgbeBytes = s.chunks * cache::kChunkBytes;
    const uint64_t tiles = reader.tileCount();
    const double density =
        s.hitTrees && tiles ? static_cast<double>(s.chunks) / (double(s.hitTrees) * double(tiles))
                            : 0;
    if (asJson) {
        json j = {
            {"cache", reader.directory()},
            {"formatVersion", reader.manifest().header.formatVersion},
            {"generation", reader.generation()},
            {"cacheId", hex64(info.cacheId)},
            {"sceneHash", hex64(info.sceneHash)},
            {"resolution", {info.width, info.height}},
            {"samplesPerPixel", info.samplesPerPixel},
            {"tiles", {{"x", info.tilesX}, {"y", info.tilesY}, {"total", tiles}}},
            {"keys",
             {{"count", reader.keys().size()},
              {"point", s.pointKeys},
              {"spot", s.spotKeys},
              {"min", vecJson(s.keyMin)},
              {"max", vecJson(s.keyMax)}}},
            {"trees",
             {{"count", reader.trees().size()},
              {"hit", s.hitTrees},
              {"missed", s.missedTrees},
              {"zeroD", s.zeroDTrees},
              {"dMin", s.dMin},
              {"dMedian", s.dMedian},
              {"dMax", s.dMax}}},
            {"chunks", s.chunks},
            {"chunkDensity", density},
            {"segments", {{"count", reader.manifest().segments.size()}, {"bytes", s.segmentBytes}}},
            {"manifestBytes", s.manifestBytes},
            {"bytesOnDisk", s.manifestBytes + s.segmentBytes},
            {"complete", reader.isComplete()},
            {"layers", json::array()}};
        if (const cache::AtlasRecord* atlas = reader.manifest().atlas)
            j["surface"] = {{"charts", atlas->chartCount},
                            {"texelSize", atlas->texelSizeWorld},
                            {"paddingTexels", atlas->paddingTexels},
                            {"uvsFromFile", (atlas->flags & cache::kAtlasFlagUvsFromFile) != 0}};
        json cj = {{"state", compact.state}};
        if (compact.state != "absent") {
            const cache::CompactHeader& h = compact.header;
            cj["bytes"] = compact.bytes;
            cj["ofRgbe"] = rgbeBytes ? static_cast<double>(compact.bytes) / rgbeBytes : 0.0;
            cj["tolerance"] = h.tolerance;
            cj["maxRank"] = h.maxRank;
            cj["worstTileResidual"] = h.worstTileResidual;
            cj["overallResidual"] = h.overallResidual;
            cj["checkFrames"] = h.checkFrames;
            cj["checkWorstRelativeRmse"] = h.checkWorstRelativeRmse;
            cj["checkWorstMeanError"] = h.checkWorstMeanError;
            if (compact.state == "current") cj["meanRank"] = compact.meanRank;
        }
        j["compact"] = cj;
        for (uint32_t l = 0; l < reader.layers().size(); ++l) {
            const cache::LayerRecord& layer = reader.layers()[l];
            j["layers"].push_back({{"seed", layer.seed},
                                   {"firstKey", layer.firstKey},
                                   {"keyCount", layer.keyCount},
                                   {"firstTree", layer.firstTree},
                                   {"treeCount", layer.treeCount},
                                   {"tilesDone", reader.tilesDone(l)},
                                   {"settings", layerSettingsJson(reader, l)}});
        }
        std::printf("%s\n", j.dump(2).c_str());
        return 0;
    }
    std::printf("cache        %s\n", reader.directory().c_str());
    std::printf("format       version %u, generation %u, cache id %s\n",
                reader.manifest().header.formatVersion, reader.generation(),
                hex64(info.cacheId).c_str());
    std::printf("scene hash   %s (geometry and camera)\n", hex64(info.sceneHash).c_str());
    if (const cache::AtlasRecord* atlas = reader.manifest().atlas) {
        uint64_t onSurfaces = 0;
        for (const cache::GBufferSample& g : reader.gbuffer())
            onSurfaces += (g.flags & cache::kGBufferFlagHit) ? 1 : 0;
        std::printf(
            "surface      irradiance on a %ux%u-texel lightmap atlas (%s): %u charts, "
            "%.4g scene units per texel, %" PRIu64
            " texels on surfaces (%.1f %%), "
            "%u padding rings; %ux%u tiles of %ux%u; any camera (relume-player --camera)\n",
            info.width, info.height,
            (atlas->flags & cache::kAtlasFlagUvsFromFile) ? "the file's TEXCOORD_1"
                                                          : "relume's charts",
            atlas->chartCount, static_cast<double>(atlas->texelSizeWorld), onSurfaces,
            100.0 * static_cast<double>(onSurfaces) /
                static_cast<double>(uint64_t{info.width} * info.height),
            atlas->paddingTexels, info.tilesX, info.tilesY, info.tileSize, info.tileSize);
    } else {
        std::printf("resolution   %ux%u, %u G-buffer samples per pixel, %ux%u tiles of %ux%u\n",
                    info.width, info.height, info.samplesPerPixel, info.tilesX, info.tilesY,
                    info.tileSize, info.tileSize);
    }
    std::printf("keys         %zu (%u point, %u spot), positions within (%s)..(%s)\n",
                reader.keys().size(), s.pointKeys, s.spotKeys, vecText(s.keyMin).c_str(),
                vecText(s.keyMax).c_str());
    std::printf("trees        %zu (%" PRIu64 " hit, %" PRIu64
                " missed); D min %.4g, median %.4g, max %.4g 1/(sr m^2)%s\n",
                reader.trees().size(), s.hitTrees, s.missedTrees, s.dMin, s.dMedian, s.dMax,
                s.zeroDTrees
                    ? (", " + std::to_string(s.zeroDTrees) + " hit trees with D = 0").c_str()
                    : "");
    std::printf("tiles        %s\n", reader.isComplete()
                                         ? (std::to_string(tiles) + " of " + std::to_string(tiles) +
                                            " stored by every layer: complete")
                                               .c_str()
                                         : "incomplete (see layers)");
    std::printf("chunks       %" PRIu64 " stored (%.1f %% of hit trees x tiles), %s of RGBE\n",
                s.chunks, 100.0 * density, mib(s.chunks * cache::kChunkBytes).c_str());
    std::printf("segments     %zu, %s\n", reader.manifest().segments.size(),
                mib(s.segmentBytes).c_str());
    std::printf("on disk      %s (manifest %s + segments)\n",
                mib(s.manifestBytes + s.segmentBytes).c_str(), mib(s.manifestBytes).c_str());
    if (compact.state == "absent") {
        std::printf("compact      none (relume-compact builds one; the player then uses it)\n");
    } else {
        const cache::CompactHeader& h = compact.header;
        std::printf(
            "compact      %s%s, %s = 1/%.1f of the RGBE; tolerance %.3g per tile, "
            "residual at most %.4f per tile, %.4f overall\n",
            compact.state == "stale" ? "STALE (the images changed since: rerun "
                                       "relume-compact; the player ignores it), "
                                     : "",
            cache::kCompactFileName, mib(compact.bytes).c_str(),
            compact.bytes ? static_cast<double>(rgbeBytes) / compact.bytes : 0.0,
            double(h.tolerance), double(h.worstTileResidual), double(h.overallResidual));
        if (compact.state == "current")
            std::printf(
                "             rank mean %.1f, max %u; %u key frames checked: indirect "
                "RMSE at most %.4f of the mean, mean within %.4f\n",
                compact.meanRank, h.maxRank, h.checkFrames, double(h.checkWorstRelativeRmse),
                double(h.checkWorstMeanError));
    }
    for (uint32_t l = 0; l < reader.layers().size(); ++l) {
        const cache::LayerRecord& layer = reader.layers()[l];
        std::printf(
            "layer %-6u seed %" PRIu64 ", keys %u..%u, trees %u..%u, tiles %u of %" PRIu64 "\n", l,
            layer.seed, layer.firstKey, layer.firstKey + layer.keyCount - (layer.keyCount ? 1 : 0),
            layer.firstTree, layer.firstTree + layer.treeCount - (layer.treeCount ? 1 : 0),
            reader.tilesDone(l), tiles);
        std::printf("  settings   %s\n", reader.manifest().layerSettings(l).c_str());
    }
    return 0;
}

}  // namespace

std::vector<TreeStats> treeStats(const cache::CacheReader& reader) {
    std::vector<TreeStats> stats(reader.trees().size());
    forEachChunk(reader, [&](uint32_t tree, uint32_t, const float* planar) {
        double sum = 0;
        for (uint32_t i = 0; i < 3 * cache::kPixelsPerTile; ++i)
            sum += static_cast<double>(planar[i]);
        stats[tree].chunks++;
        stats[tree].energy += sum / 3.0;
    });
    return stats;
}

namespace {

int runVerify(const std::string& dir, bool asJson) {
    const Stopwatch start;
    const cache::VerifyReport v = cache::verify(dir);
    const double seconds = start.seconds();
    if (asJson) {
        json j = {{"cache", dir},
                  {"intact", v.intact()},
                  {"complete", v.complete},
                  {"problems", v.problems},
                  {"notes", v.notes},
                  {"chunksChecked", v.chunksChecked},
                  {"bytesChecked", v.bytesChecked},
                  {"seconds", seconds}};
        std::printf("%s\n", j.dump(2).c_str());
    } else {
        for (const auto& n : v.notes) std::printf("note: %s\n", n.c_str());
        for (const auto& p : v.problems)
            std::fprintf(stderr, "relume-inspect: error: %s\n", p.c_str());
        if (v.intact())
            std::printf("%s: intact: every checksum and invariant holds (%" PRIu64
                        " chunks, %s, %.2f s)\n",
                        dir.c_str(), v.chunksChecked, mib(v.bytesChecked).c_str(), seconds);
        else
            std::printf("%s: DAMAGED: %zu problem(s)\n", dir.c_str(), v.problems.size());
    }
    return v.intact() ? 0 : 1;
}

int runTrees(const cache::CacheReader& reader, const std::string& sort, long limit, bool asJson) {
    const std::vector<TreeStats> stats = treeStats(reader);
    auto trees = reader.trees();
    std::vector<uint32_t> order(trees.size());
    std::iota(order.begin(), order.end(), 0u);
    if (sort == "D") {
        // Smallest D first: the trees with the largest weights (where fireflies come from).
        std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) {
            const bool ma = trees[a].flags & cache::kTreeFlagMissed,
                       mb = trees[b].flags & cache::kTreeFlagMissed;
            if (ma != mb) return mb;
            return trees[a].denominator < trees[b].denominator;
        });
    } else if (sort == "energy") {
        std::stable_sort(order.begin(), order.end(),
                         [&](uint32_t a, uint32_t b) { return stats[a].energy > stats[b].energy; });
    } else if (sort != "index") {
        throw UsageError("--sort", "expected index, D or energy, got '" + sort + "'");
    }
    if (limit > 0 && static_cast<size_t>(limit) < order.size())
        order.resize(static_cast<size_t>(limit));
    json rows = json::array();
    if (!asJson) {
        std::printf("| tree | key | hit | x1 | n1 | rho1 | D | tiles | energy |\n");
        std::printf("| ---: | ---: | --- | --- | --- | --- | ---: | ---: | ---: |\n");
    }
    for (uint32_t i : order) {
        const cache::TreeRecord& t = trees[i];
        const bool hit = !(t.flags & cache::kTreeFlagMissed);
        if (asJson) {
            rows.push_back({{"tree", i},
                            {"key", t.keyIndex},
                            {"hit", hit},
                            {"x1", vecJson(t.x1World)},
                            {"n1", vecJson(t.n1World)},
                            {"rho1", vecJson(t.rho1)},
                            {"D", t.denominator},
                            {"tiles", stats[i].chunks},
                            {"energy", stats[i].energy}});
        } else {
            std::printf("| %u | %u | %s | %s | %s | %s | %.6g | %u | %.6g |\n", i, t.keyIndex,
                        hit ? "yes" : "missed", hit ? vecText(t.x1World).c_str() : "-",
                        hit ? vecText(t.n1World).c_str() : "-", hit ? vecText(t.rho1).c_str() : "-",
                        t.denominator, stats[i].chunks, stats[i].energy);
        }
    }
    if (asJson)
        std::printf("%s\n", json({{"cache", reader.directory()}, {"trees", rows}}).dump(2).c_str());
    return 0;
}

std::pair<uint32_t, uint32_t> parseRange(const std::string& text, const std::string& option,
                                         uint32_t count) {
    const long hi = std::max<long>(0, static_cast<long>(count) - 1);
    const parse::InclusiveRange range = parse::inclusiveRange(text, option, 0, hi);
    return {static_cast<uint32_t>(range.first), static_cast<uint32_t>(range.last)};
}

int runThumbs(const cache::CacheReader& reader, const cli::Args& args) {
    if (!args.has("-o")) throw UsageError("-o", "an output PNG is required (thumbs -o sheet.png)");
    if (fs::path(args.get("-o")).extension() == ".svg")
        throw UsageError("-o", "the sheet is a PNG (its labels go to an .svg beside it)");
    const uint32_t treeCount = static_cast<uint32_t>(reader.trees().size());
    if (treeCount == 0) throw UsageError("thumbs", reader.directory() + " has no trees");
    auto [first, last] = args.has("--trees") ? parseRange(args.get("--trees"), "--trees", treeCount)
                                             : std::pair<uint32_t, uint32_t>{0, treeCount - 1};
    const int size = static_cast<int>(args.integer("--size", 96, 8, 1024));
    const bool perTree = args.has("--per-tree");
    const float exposure = static_cast<float>(args.number("--exposure", 0.0, -64.0, 64.0));
    const int width = static_cast<int>(reader.info().width),
              height = static_cast<int>(reader.info().height);
    const int step = std::max(
        1, (std::max(width, height) + size - 1) / size);  // source pixels per thumbnail pixel
    const int tw = (width + step - 1) / step, th = (height + step - 1) / step;
    const uint32_t n = last - first + 1;
    std::vector<ImageRGB> thumbs(n, ImageRGB(tw, th));
    // Box filter: sum the decoded pixels of each step × step block, then divide by the pixels it
    // covers.
    forEachChunk(reader, [&](uint32_t tree, uint32_t tile, const float* planar) {
        if (tree < first || tree > last) return;
        ImageRGB& thumb = thumbs[tree - first];
        const cache::TileRect rect = reader.tileRect(tile);
        for (uint32_t y = 0; y < rect.height; ++y)
            for (uint32_t x = 0; x < rect.width; ++x) {
                const uint32_t i = y * cache::kTileSize + x;
                glm::vec3& p = thumb.at(static_cast<int>(rect.x0 + x) / step,
                                        static_cast<int>(rect.y0 + y) / step);
                p += glm::vec3(planar[i], planar[i + cache::kPixelsPerTile],
                               planar[i + 2 * cache::kPixelsPerTile]);
            }
    });
    for (ImageRGB& thumb : thumbs)
        for (int y = 0; y < th; ++y)
            for (int x = 0; x < tw; ++x) {
                const int cw = std::min(step, width - x * step),
                          ch = std::min(step, height - y * step);
                thumb.at(x, y) /= static_cast<float>(cw * ch);
            }
    // Exposure: the 99th percentile of the non-black pixel values (mean of RGB) maps to 1,
    // over all thumbnails (one scale, so trees compare) or per tree with --per-tree.
    auto percentile99 = [](std::vector<float>& v) {
        if (v.empty()) return 0.0f;
        const size_t k =
            std::min(v.size() - 1, static_cast<size_t>(0.99 * static_cast<double>(v.size())));
        std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
        return v[k];
    };
    auto values = [](const ImageRGB& image, std::vector<float>& out) {
        for (const glm::vec3& p : image.pixels) {
            const float m = (p.x + p.y + p.z) / 3.0f;
            if (m > 0) out.push_back(m);
        }
    };
    std::vector<float> scales(n, 1.0f);
    if (!perTree) {
        std::vector<float> all;
        for (const ImageRGB& t : thumbs) values(t, all);
        const float p = percentile99(all);
        std::fill(scales.begin(), scales.end(), p > 0 ? 1.0f / p : 1.0f);
    } else {
        for (uint32_t i = 0; i < n; ++i) {
            std::vector<float> v;
            values(thumbs[i], v);
            const float p = percentile99(v);
            scales[i] = p > 0 ? 1.0f / p : 1.0f;
        }
    }
    const float gain = std::exp2(exposure);
    // Layout: cells of the thumbnail plus two label lines (9 px each, drawn into the PNG and
    // again, scalable, by the SVG beside it), a 4 px gutter.
    const int gutter = 4, labelHeight = 20;
    const int columns = static_cast<int>(args.integer(
        "--columns", std::max(1L, static_cast<long>(std::ceil(std::sqrt(double(n))))), 1, 4096));
    const int rows =
        static_cast<int>((n + static_cast<uint32_t>(columns) - 1) / static_cast<uint32_t>(columns));
    const int cellW = std::max(tw, 66) + gutter, cellH = th + labelHeight + gutter;
    ImageRGB sheet(columns * cellW + gutter, rows * cellH + gutter);
    for (glm::vec3& p : sheet.pixels) p = glm::vec3(0.02f);
    auto trees = reader.trees();
    std::string labels;
    std::vector<TextLabel> burntIn;
    for (uint32_t i = 0; i < n; ++i) {
        const int cx = gutter + static_cast<int>(i % static_cast<uint32_t>(columns)) * cellW;
        const int cy = gutter + static_cast<int>(i / static_cast<uint32_t>(columns)) * cellH;
        for (int y = 0; y < th; ++y)
            for (int x = 0; x < tw; ++x)
                sheet.at(cx + x, cy + y) = thumbs[i].at(x, y) * (scales[i] * gain);
        const uint32_t tree = first + i;
        const cache::TreeRecord& t = trees[tree];
        const std::string line1 = fmt::format("T{} K{}", tree, t.keyIndex);
        const std::string line2 = (t.flags & cache::kTreeFlagMissed)
                                      ? std::string("MISSED")
                                      : fmt::format("D={:.3G}", t.denominator);
        labels += fmt::format("<text x=\"{}\" y=\"{}\">{}</text>\n", cx, cy + th + 9, line1);
        labels += fmt::format("<text x=\"{}\" y=\"{}\" fill=\"#b3d9ff\">{}</text>\n", cx,
                              cy + th + 18, line2);
        burntIn.push_back({cx, cy + th + 9, line1, glm::vec3(1.0f), 9});
        burntIn.push_back({cx, cy + th + 18, line2, glm::vec3(0.70f, 0.85f, 1.0f), 9});
    }
    const std::string out = args.get("-o");
    const fs::path dir = fs::path(out).parent_path();
    if (!dir.empty()) {
        std::error_code ec;
        fs::create_directories(dir, ec);
        if (ec) throw IoError(dir.string(), "cannot create the output directory: " + ec.message());
    }
    if (!writePngPreview(out, sheet, 0.0f, burntIn))
        log::warn(out + ": labels only in the .svg beside it (the PNG needs the font " +
                  "DejaVu Sans Mono, Debian package fonts-dejavu-core)");
    // The labels again: an SVG that shows the PNG and draws them as text (scalable, searchable).
    const std::string svgPath = withExtension(out, ".svg");
    const std::string href = xmlEscape(fs::path(out).filename().string());
    // Written as the PNG is: never through a link at the name (relume/core/file.h).
    writeFileAtomically(
        svgPath,
        fmt::format("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
                    "<svg xmlns=\"http://www.w3.org/2000/svg\" "
                    "xmlns:xlink=\"http://www.w3.org/1999/xlink\" viewBox=\"0 0 {0} {1}\" "
                    "width=\"{0}\" height=\"{1}\" font-family=\"monospace\" font-size=\"8\" "
                    "fill=\"white\">\n"
                    "<image x=\"0\" y=\"0\" width=\"{0}\" height=\"{1}\" href=\"{2}\" "
                    "xlink:href=\"{2}\" style=\"image-rendering:pixelated\"/>\n{3}</svg>\n",
                    sheet.width, sheet.height, href, labels));
    std::printf(
        "%s: %u trees (%u..%u), %dx%d thumbnails (1 pixel = %dx%d), %s exposure%s, sheet %dx%d; "
        "labels %s\n",
        out.c_str(), n, first, last, tw, th, step, step, perTree ? "per-tree" : "common",
        perTree ? "" : (": x" + fmtG(static_cast<double>(scales[0] * gain))).c_str(), sheet.width,
        sheet.height, svgPath.c_str());
    return 0;
}

PlayerOptions playerOptions(const cli::Args& args) {
    PlayerOptions o;
    o.scenePath = args.get("--scene");
    o.threads = static_cast<int>(args.integer("--threads", 0, 0, 1024));
    o.verifyChecksums = false;  // coverage reads no chunk
    o.coverageProbes = static_cast<int>(args.integer("--probes", 256, 1, 1 << 20));
    return o;
}

PunctualLight probeLight(const glm::vec3& at) {
    PunctualLight l;
    l.name = "probe";
    l.positionWorld = at;
    l.intensityWattsPerSr = glm::vec3(1.0f);
    return l;
}

int runCoverage(const std::string& dir, const cli::Args& args) {
    if (args.has("--at") == args.has("--grid"))
        throw UsageError("coverage", "give --at x,y,z or --grid -o FILE.vdb");
    const PlayerOptions options = playerOptions(args);
    if (args.has("--at")) {
        const glm::vec3 at = parsePosition(args.get("--at"), "--at");
        const std::vector<double> p = {at.x, at.y, at.z};
        CachePlayer player(dir, options);
        const std::string why = unusableLight(probeLight(at), &player.scene());
        if (!why.empty()) throw UsageError("--at", why);
        const double c = player.coverage(probeLight(at));
        const double se = std::sqrt(c * (1 - c) / options.coverageProbes);
        if (args.has("--json"))
            std::printf("%s\n", json({{"at", p},
                                      {"coverage", c},
                                      {"standardError", se},
                                      {"probes", options.coverageProbes}})
                                    .dump(2)
                                    .c_str());
        else
            std::printf("coverage at (%.4g, %.4g, %.4g): %.1f %% (+-%.1f %%, %d probe rays)\n",
                        p[0], p[1], p[2], 100.0 * c, 100.0 * se, options.coverageProbes);
        return 0;
    }
    if (!args.has("-o"))
        throw UsageError("-o", "coverage --grid needs an output file (-o coverage.vdb)");
    const int voxels = static_cast<int>(args.integer("--voxels", 24, 1, 512));
    CachePlayer player(dir, options);
    auto keys = player.reader().keys();
    glm::dvec3 lo(1e300), hi(-1e300);
    for (const cache::KeyRecord& k : keys) {
        const glm::dvec3 z(k.positionWorld[0], k.positionWorld[1], k.positionWorld[2]);
        lo = glm::min(lo, z), hi = glm::max(hi, z);
    }
    // The keys' bounding box padded by 10 % of its longest side (5 % of the scene's
    // diagonal when the keys are one point), voxel centres symmetric about its centre.
    if (keys.empty()) throw UsageError("coverage", dir + " has no keys");
    const glm::dvec3 extent = hi - lo;
    double longest = std::max({extent.x, extent.y, extent.z});
    const double pad =
        longest > 0 ? 0.1 * longest : 0.05 * static_cast<double>(player.scene().bounds.diagonal());
    longest += 2 * pad;
    const double voxel = longest / voxels;
    int n[3];
    glm::dvec3 origin;
    for (int a = 0; a < 3; ++a) {
        // At least 3 voxels, so that a flat key region (a light circling in a plane) has a
        // layer of voxels on it and one to each side.
        n[a] = std::max(3, static_cast<int>(std::ceil((extent[a] + 2 * pad) / voxel - 1e-9)));
        origin[a] = 0.5 * (lo[a] + hi[a]) - 0.5 * (n[a] - 1) * voxel;
    }
    vdb::DenseFloatGrid grid;
    grid.name = "coverage";
    grid.originWorld = origin;
    grid.voxelSize = voxel;
    grid.nx = n[0], grid.ny = n[1], grid.nz = n[2];
    grid.values.assign(static_cast<size_t>(n[0]) * n[1] * n[2], 0.0f);
    const Stopwatch start;
    tbb::task_arena arena(options.threads > 0 ? options.threads
                                              : tbb::this_task_arena::max_concurrency());
    arena.execute([&] {
        tbb::parallel_for(
            tbb::blocked_range<size_t>(0, grid.values.size(), 16),
            [&](const tbb::blocked_range<size_t>& r) {
                for (size_t i = r.begin(); i < r.end(); ++i) {
                    const size_t x = i % static_cast<size_t>(n[0]),
                                 y = (i / static_cast<size_t>(n[0])) % static_cast<size_t>(n[1]),
                                 z = i / (static_cast<size_t>(n[0]) * static_cast<size_t>(n[1]));
                    const glm::dvec3 p =
                        origin + voxel * glm::dvec3(double(x), double(y), double(z));
                    // Its own probe stream per voxel: the grid does not depend on the thread count.
                    grid.values[i] =
                        static_cast<float>(player.coverage(probeLight(glm::vec3(p)), i + 1));
                }
            });
    });
    const double seconds = start.seconds();
    grid.metadata = {{"relume:cache", dir},
                     {"relume:quantity",
                      "coverage: fraction of the power of an isotropic point light at the voxel "
                      "centre whose first "
                      "hit has D > 0"},
                     {"relume:probes", std::to_string(options.coverageProbes)}};
    vdb::writeFloatGrid(args.get("-o"), grid);
    double sum = 0;
    float minimum = 1;
    for (float v : grid.values) sum += static_cast<double>(v), minimum = std::min(minimum, v);
    std::printf(
        "%s: grid 'coverage', %dx%dx%d voxels of %.4g m from (%.4g, %.4g, %.4g), %d probes each, "
        "%.1f s; "
        "mean %.1f %%, min %.1f %%\n",
        args.get("-o").c_str(), n[0], n[1], n[2], voxel, origin.x, origin.y, origin.z,
        options.coverageProbes, seconds, 100.0 * sum / static_cast<double>(grid.values.size()),
        100.0 * static_cast<double>(minimum));
    return 0;
}

int runExportVdb(const cache::CacheReader& reader, const cli::Args& args) {
    if (!args.has("-o"))
        throw UsageError("-o", "export-vdb needs an output file (-o firsthits.vdb)");
    vdb::PointSet points;
    points.name = "firsthits";
    auto trees = reader.trees();
    for (uint32_t i = 0; i < trees.size(); ++i) {
        const cache::TreeRecord& t = trees[i];
        if (t.flags & cache::kTreeFlagMissed) continue;
        points.positionsWorld.emplace_back(t.x1World[0], t.x1World[1], t.x1World[2]);
        points.key.push_back(static_cast<int32_t>(t.keyIndex));
        points.tree.push_back(static_cast<int32_t>(i));
        points.denominator.push_back(static_cast<float>(t.denominator));
    }
    points.metadata = {
        {"relume:cache", reader.directory()},
        {"relume:attributes",
         "key: index of the key the tree was shot from (0-based, KEYS table); tree: tree index; D: "
         "mixture denominator, 1/(sr m^2)"}};
    vdb::writePoints(args.get("-o"), points);
    std::printf(
        "%s: points grid 'firsthits', %zu first hits (of %zu trees) with attributes key, tree, D; "
        "float grid 'firsthits_count' (hits per voxel)\n",
        args.get("-o").c_str(), points.positionsWorld.size(), trees.size());
    return 0;
}

const char* kOverview =
    "usage: relume-inspect CACHE COMMAND [options]\n\n"
    "What is in a relume cache, is it intact, where is it trustworthy. Commands:\n"
    "  info        keys, trees, resolution, segments, bytes on disk, tiles present, build "
    "settings, seeds, scene hash\n"
    "  verify      every checksum and invariant; exit status 0 when intact, 1 when damaged\n"
    "  trees       per-tree records (--sort index|D|energy, --limit N)\n"
    "  thumbs      a labelled contact sheet of per-tree images (-o sheet.png)\n"
    "  coverage    coverage of a light at --at x,y,z, or --grid -o coverage.vdb over the key "
    "region\n"
    "  export-vdb  the trees' first hits as an OpenVDB points grid (-o firsthits.vdb)\n\n"
    "relume-inspect CACHE COMMAND --help lists a command's options.\n";

}  // namespace

int inspectMain(int argc, const char* const* argv) {
    return cli::guardedMain("relume-inspect", [&]() -> int {
        if (argc >= 2 && (std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h")) {
            std::printf("%s", kOverview);
            return 0;
        }
        if (argc < 3 || argv[1][0] == '-' || argv[2][0] == '-')
            throw UsageError("arguments",
                             "expected CACHE COMMAND [options] (see relume-inspect --help)");
        const std::string dir = argv[1], command = argv[2];
        const std::set<std::string> commands = {"info",   "verify",   "trees",
                                                "thumbs", "coverage", "export-vdb"};
        if (!commands.count(command))
            throw UsageError(
                command,
                "unknown command (expected info, verify, trees, thumbs, coverage or export-vdb)");
        const std::map<std::string, std::string> synopsis = {
            {"info",
             "Keys, trees, resolution, segments, bytes on disk, tiles present, the build settings, "
             "seeds and\n"
             "the scene hash of a cache."},
            {"verify",
             "Checks every checksum and invariant of a cache. Exit status 0: intact; 1: damaged "
             "(each\n"
             "problem is one line on stderr naming the file and the chunk)."},
            {"trees",
             "The per-tree records: key, first hit x1, n1, rho1, D, tiles stored and image "
             "energy."},
            {"thumbs",
             "A contact sheet of the per-tree images, each labelled with tree, key and D."},
            {"coverage",
             "Coverage (the fraction of a light's power whose first hit has D > 0) of an "
             "isotropic\n"
             "point light at one position, or sampled over the key region into an OpenVDB float "
             "grid."},
            {"export-vdb",
             "The trees' first hits as an OpenVDB points grid with attributes key, tree and D."}};
        cli::Args args("relume-inspect CACHE " + command, synopsis.at(command));
        if (command != "thumbs" && command != "export-vdb")
            args.flag("--json", "print JSON instead of text");
        if (command == "trees") {
            args.value("--sort", "KEY",
                       "index (default), D (smallest first: the largest weights) or energy "
                       "(largest first)");
            args.value("--limit", "N", "only the first N rows");
        }
        if (command == "thumbs" || command == "export-vdb" || command == "coverage")
            args.value(
                "-o", "FILE",
                command == "thumbs" ? "the contact sheet, PNG" : "the OpenVDB file to write");
        if (command == "thumbs") {
            args.value("--size", "PX", "longest side of a thumbnail in pixels (default 96)");
            args.value("--trees", "A:B", "only trees A..B (0-based, inclusive)");
            args.value("--columns", "C", "thumbnails per row (default: a square sheet)");
            args.flag(
                "--per-tree",
                "tone-map each thumbnail by its own 99th percentile (default: one scale for all)");
            args.value("--exposure", "STOPS", "extra exposure in stops (default 0)");
        }
        if (command == "coverage") {
            args.value("--at", "x,y,z", "the coverage of an isotropic point light there");
            args.flag("--grid",
                      "sample coverage over the keys' bounding box (padded 10 %) into an OpenVDB "
                      "float grid");
            args.value("--voxels", "N", "grid voxels along the longest axis (default 24)");
            args.value("--probes", "N", "probe rays per position (default 256)");
            args.value("--scene", "FILE",
                       "the scene the cache was built from (default: the path the cache records)");
            args.value("--threads", "T", "worker threads (default: all cores)");
        }
        if (!args.parse(argc - 2, argv + 2)) return 0;
        const bool asJson = args.has("--json");
        if (command == "verify") return runVerify(dir, asJson);
        if (command == "coverage") return runCoverage(dir, args);
        const cache::CacheReader reader = openUnverified(dir);
        if (command == "info") return runInfo(reader, asJson);
        if (command == "trees")
            return runTrees(reader, args.get("--sort", "index"),
                            args.integer("--limit", 0, 0, 1L << 40), asJson);
        if (command == "thumbs") return runThumbs(reader, args);
        return runExportVdb(reader, args);
    });
}

}  // namespace relume
