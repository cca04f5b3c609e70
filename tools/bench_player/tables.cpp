// The tables of relume-bench-player (tables.h).
#include "tables.h"

#include <algorithm>
#include <array>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>
#include <tbb/task_arena.h>

#include "relume/cache_format/compact.h"
#include "relume/cache_format/reader.h"
#include "relume/compact/compact.h"
#include "relume/core/cli.h"
#include "relume/core/error.h"
#include "relume/core/image.h"
#include "relume/core/log.h"
#include "relume/core/parse.h"
#include "relume/core/stopwatch.h"
#include "relume/player/playback.h"
#include "relume/player/player.h"
#include "relume/precompute/precompute.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"

namespace relume::bench_player {
namespace {

void build(const std::string& scenePath, const std::string& dir, const std::vector<Key>& keys,
           int w, int h, int threads) {
    Scene scene = loadGltf(scenePath);
    PrecomputeSettings s;
    s.width = w, s.height = h, s.threads = threads, s.quiet = true, s.syncToDisk = false;
    s.clampDistance = defaultClampDistance(scene);
    std::filesystem::remove_all(dir);
    runPrecompute(scene, scene.camera(), keys, s, dir, recordedSettings(s, keys, scenePath), false);
}

// The scene's cache at 300×300, one tree per key of its animation, built
// into `dir`, and its player.
CachePlayer cornellPlayer(const std::string& scenePath, const std::string& dir, int threads) {
    const Scene c = loadGltf(scenePath);
    build(scenePath, dir, keysFromAnimation(c.light(), c.light().frameTimes(), 1), 300, 300,
          threads);
    PlayerOptions o;
    o.threads = threads;
    return CachePlayer(dir, o);
}

template <class F>
double median(int repeats, F&& f) {
    std::vector<double> t;
    for (int i = 0; i < repeats; ++i) {
        Stopwatch start;
        f();
        t.push_back(start.seconds());
    }
    std::sort(t.begin(), t.end());
    return t[t.size() / 2];
}

// Sums every 8-byte word of every chunk run, tile-parallel: the streaming read.
uint64_t streamRead(const cache::CacheReader& reader, tbb::task_arena& arena) {
    uint64_t total = 0;
    arena.execute([&] {
        total = tbb::parallel_reduce(
            tbb::blocked_range<uint32_t>(0, reader.tileCount(), 1), uint64_t{0},
            [&](const tbb::blocked_range<uint32_t>& r, uint64_t acc) {
                for (uint32_t t = r.begin(); t < r.end(); ++t)
                    for (const cache::TileRun& run : reader.tile(t)) {
                        const auto* words = reinterpret_cast<const uint64_t*>(run.chunks);
                        const size_t n =
                            static_cast<size_t>(run.chunkCount) * cache::kChunkBytes / 8;
                        uint64_t a = 0, b = 0, c = 0, d = 0;
                        for (size_t i = 0; i + 3 < n; i += 4)
                            a += words[i], b += words[i + 1], c += words[i + 2], d += words[i + 3];
                        acc += a + b + c + d;
                    }
                return acc;
            },
            std::plus<uint64_t>());
    });
    return total;
}

void combineRow(const std::string& name, const std::string& dir, int threads) {
    PlayerOptions o;
    o.threads = threads;
    o.verifyChecksums = false;
    CachePlayer player(dir, o);
    cache::ReaderOptions ro;
    ro.verifyChecksums = false;
    cache::CacheReader reader(dir, ro);
    tbb::task_arena arena(threads);
    uint64_t bytes = 0;
    for (uint32_t t = 0; t < reader.tileCount(); ++t)
        for (const cache::TileRun& run : reader.tile(t))
            bytes += static_cast<uint64_t>(run.chunkCount) * cache::kChunkBytes;
    std::vector<float> w(player.reader().trees().size() * 3, 1.0f);
    volatile uint64_t sink = 0;
    streamRead(reader, arena);  // warm the page cache and the mappings
    player.combine(w);
    // Alternate the two, so that drift of this shared machine hits both alike;
    // report the medians and the median of the per-pair ratios.
    std::vector<double> reads, combines, ratios;
    for (int i = 0; i < 9; ++i) {
        Stopwatch t;
        sink = sink + streamRead(reader, arena);
        reads.push_back(t.seconds());
        t.restart();
        player.combine(w);
        combines.push_back(t.seconds());
        ratios.push_back(reads.back() / combines.back());
    }
    auto med = [](std::vector<double> v) {
        std::sort(v.begin(), v.end());
        return v[v.size() / 2];
    };
    std::printf("| %s | %zu | %.1f MiB | %.2f GB/s | %.2f GB/s | **%.0f %%** |\n", name.c_str(),
                player.reader().trees().size(), static_cast<double>(bytes) / (1 << 20),
                static_cast<double>(bytes) / med(reads) * 1e-9,
                static_cast<double>(bytes) / med(combines) * 1e-9, 100.0 * med(ratios));
}

// The progressive combine against the exact one on the same cache, for 9
// random lights in the keys' region, pass by pass (automatic sizes: the first
// ceil(trees / 64), each next twice the one before): the combine time so far
// (the passes' own, the direct light and visibility apart), the weight
// fraction read, and the frame's relative RMSE against the exact combine
// (indirect layer, RMSE over the pixels' RGB divided by their mean); medians
// over the lights. With the default importance (first-hit albedo) and with
// measured tree energies.
void progressiveRows(const std::string& name, const std::string& dir, int threads, glm::vec3 boxMin,
                     glm::vec3 boxMax) {
    PlayerOptions o;
    o.threads = threads;
    o.verifyChecksums = false;
    CachePlayer player(dir, o);
    player.render({parseLightSpec("pos=1,1.5,1")});  // pages mapped
    auto med = [](std::vector<double> v) {
        std::sort(v.begin(), v.end());
        return v.empty() ? 0.0 : v[v.size() / 2];
    };
    for (bool measured : {false, true}) {
        std::string importance = "first-hit albedo";
        if (measured) {
            Stopwatch t;
            player.setTreeEnergies(player.measureTreeEnergies());
            importance = fmt::format("measured ({:.0f} ms once)", 1e3 * t.seconds());
        }
        Rng rng(11, 0);
        std::vector<double> exactMs;
        // Per pass index: combine ms so far, trees read, weight fraction, RMSE / mean.
        std::vector<std::vector<double>> ms, trees, fraction, rmse;
        for (int i = 0; i < 9; ++i) {
            PunctualLight l;
            l.positionWorld =
                boxMin + (boxMax - boxMin) * glm::vec3(rng.uniform(), rng.uniform(), rng.uniform());
            l.intensityWattsPerSr = glm::vec3(rng.uniform(), rng.uniform(), rng.uniform()) * 2.0f;
            Frame exact = player.render({l});
            exactMs.push_back(1e3 * exact.timing.combine);
            ProgressiveOptions po;
            po.seed = static_cast<uint64_t>(i + 1);
            double combineSoFar = 0;
            player.renderProgressive({l}, po, [&](const Frame& f, const ProgressivePass& p) {
                if (ms.size() <= p.index)
                    ms.resize(p.index + 1), trees.resize(p.index + 1), fraction.resize(p.index + 1),
                        rmse.resize(p.index + 1);
                combineSoFar += p.passSeconds;
                double sum = 0, sum2 = 0;
                for (size_t px = 0; px < exact.indirect.pixels.size(); ++px)
                    for (int c = 0; c < 3; ++c) {
                        const double e = exact.indirect.pixels[px][c];
                        const double d = static_cast<double>(f.indirect.pixels[px][c]) - e;
                        sum += e, sum2 += d * d;
                    }
                const double values = 3.0 * static_cast<double>(exact.indirect.pixels.size());
                ms[p.index].push_back(1e3 * combineSoFar);
                trees[p.index].push_back(static_cast<double>(p.treesRead));
                fraction[p.index].push_back(p.weightFraction);
                rmse[p.index].push_back(sum > 0 ? std::sqrt(sum2 / values) / (sum / values) : 0.0);
                return true;
            });
        }
        std::printf("| %s | %s | exact | %zu | %.2f | 100 %% | 0 |\n", name.c_str(),
                    importance.c_str(), player.reader().trees().size(), med(exactMs));
        for (size_t k = 0; k < ms.size(); ++k)
            std::printf("| | | pass %zu | %.0f | %.2f | %.1f %% | %.1f %% |\n", k, med(trees[k]),
                        med(ms[k]), 100.0 * med(fraction[k]), 100.0 * med(rmse[k]));
    }
}

// Section 6: the compact part's goals on one prebuilt cache.
struct LayerError {
    double relativeRmse = 0, meanError = 0;
};
LayerError layerError(const ImageRGB& approx, const ImageRGB& exact) {
    double se = 0, sumA = 0, sumE = 0;
    for (size_t i = 0; i < exact.pixels.size(); ++i)
        for (int c = 0; c < 3; ++c) {
            const double a = static_cast<double>(approx.pixels[i][c]),
                         e = static_cast<double>(exact.pixels[i][c]);
            se += (a - e) * (a - e), sumA += a, sumE += e;
        }
    const double n = 3.0 * static_cast<double>(exact.pixels.size());
    return {sumE > 0 ? std::sqrt(se / n) / (sumE / n) : 0.0,
            sumE > 0 ? std::abs(sumA - sumE) / sumE : 0.0};
}
ImageRGB sum(const ImageRGB& a, const ImageRGB& b) {
    ImageRGB r = a;
    for (size_t i = 0; i < r.pixels.size(); ++i) r.pixels[i] += b.pixels[i];
    return r;
}

void goalRows(const std::string& name, const std::string& dir, int threads, double tolerance) {
    PlayerOptions eo;
    eo.threads = threads;
    eo.verifyChecksums = false;
    eo.useCompact = false;
    CachePlayer exact(dir, eo);
    const uint64_t trees = exact.reader().trees().size();
    CompactBuildOptions co;
    co.tolerance = tolerance;
    const CompactBuildReport report = buildCompact(exact, dir, co);
    PlayerOptions po = eo;
    po.useCompact = true;
    CachePlayer compact(dir, po);
    glm::vec3 lo(1e30f), hi(-1e30f);
    for (const PunctualLight& k : exact.keyLights())
        lo = glm::min(lo, k.positionWorld), hi = glm::max(hi, k.positionWorld);
    exact.render({exact.keyLights().front()});  // pages mapped
    compact.render({exact.keyLights().front()});
    Rng rng(23, 0);
    std::vector<double> exactMs, exactCombineMs, firstMs, compactMs, compactCombineMs;
    std::vector<double> firstRmse, indirectRmse, combinedRmse, meanError;
    for (int i = 0; i < 9; ++i) {
        PunctualLight l = exact.keyLights().front();
        l.type = PunctualLight::Type::Point;
        l.positionWorld = lo + (hi - lo) * glm::vec3(rng.uniform(), rng.uniform(), rng.uniform());
        l.intensityWattsPerSr *= glm::vec3(0.5f + rng.uniform(), 0.5f + rng.uniform(), 1.0f);
        const Frame e = exact.render({l});
        const auto& t = e.timing;
        exactMs.push_back(1e3 * (t.visibility + t.direct + t.combine + t.coverage));
        exactCombineMs.push_back(1e3 * t.combine);
        ProgressiveOptions popt;
        popt.seed = static_cast<uint64_t>(i + 1);
        exact.renderProgressive({l}, popt, [&](const Frame& f, const ProgressivePass& p) {
            firstMs.push_back(1e3 * p.seconds);
            firstRmse.push_back(layerError(f.indirect, e.indirect).relativeRmse);
            return false;
        });
        const Frame c = compact.render({l});
        const auto& ct = c.timing;
        compactMs.push_back(1e3 * (ct.visibility + ct.direct + ct.combine + ct.coverage));
        compactCombineMs.push_back(1e3 * ct.combine);
        const LayerError ind = layerError(c.indirect, e.indirect);
        indirectRmse.push_back(ind.relativeRmse);
        meanError.push_back(ind.meanError);
        combinedRmse.push_back(
            layerError(sum(c.direct, c.indirect), sum(e.direct, e.indirect)).relativeRmse);
    }
    auto med = [](std::vector<double> v) {
        std::sort(v.begin(), v.end());
        return v[v.size() / 2];
    };
    auto worst = [](const std::vector<double>& v) { return *std::max_element(v.begin(), v.end()); };
    std::printf(
        "| %s, T = %g | %" PRIu64
        " | %.0f MiB | %.1f MiB (1/%.1f), rank %.1f | %.1f s | %.0f (%.0f) | "
        "%.1f; %.2f %% | %.1f (%.1f) = **%.0f fps** | %.2f %% (worst %.2f %%); combined %.2f %% | "
        "%.3f %% (worst %.3f %%) |\n",
        name.c_str(), tolerance, trees, static_cast<double>(report.rgbeBytes) / (1 << 20),
        static_cast<double>(report.compactBytes) / (1 << 20),
        static_cast<double>(report.rgbeBytes) / static_cast<double>(report.compactBytes),
        report.meanRank, report.seconds, med(exactMs), med(exactCombineMs), med(firstMs),
        100 * med(firstRmse), med(compactMs), med(compactCombineMs), 1e3 / med(compactMs),
        100 * med(indirectRmse), 100 * worst(indirectRmse), 100 * med(combinedRmse),
        100 * med(meanError), 100 * worst(meanError));
    std::fflush(stdout);
}

}  // namespace

// Section 5: the 100 frames rendered once into memory (best of 3 passes
// timed), then written as the player writes them, one after another on this
// thread (best of 3), per compression and channel type.
void exrTable(const std::string& scenePath, const std::string& scratch, int threads) {
    const std::string dir = scratch + "/cornell-exr";
    CachePlayer player = cornellPlayer(scenePath, dir, threads);
    std::vector<PunctualLight> keys = player.keyLights();
    std::vector<std::array<ImageRGB, 3>> frames(keys.size());
    player.render({keys[0]});
    double render = 1e30;
    for (int pass = 0; pass < 3; ++pass) {
        Stopwatch start;
        for (size_t k = 0; k < keys.size(); ++k) {
            Frame f = player.render({keys[k]});
            ImageRGB combined = combinedImage(f);
            frames[k] = {std::move(combined), std::move(f.direct), std::move(f.indirect)};
        }
        render = std::min(render, start.seconds());
    }
    const std::string out = scratch + "/exr-frames";
    std::filesystem::create_directories(out);
    std::printf(
        "\n## Writing the %zu frames of cornell-moving-light, 300×300, 3 layers (best of 3; "
        "rendering them: %.2f s, %d threads)\n\n",
        frames.size(), render, threads);
    std::printf(
        "| compression | channels | OpenEXR threads | writing 100 frames | ms per frame | bytes | "
        "writing / rendering |\n| --- | --- | --- | --- | --- | --- | --- |\n");
    struct Row {
        ExrCompression compression;
        bool half;
        int exrThreads;
    };
    std::vector<Row> rows;
    for (bool half : {false, true})
        for (ExrCompression comp : {ExrCompression::None, ExrCompression::Rle, ExrCompression::Zips,
                                    ExrCompression::Zip, ExrCompression::Piz, ExrCompression::Dwaa})
            rows.push_back({comp, half, 0});
    rows.push_back({ExrCompression::Zip, false, threads});
    rows.push_back({ExrCompression::Zip, true, threads});
    for (const Row& r : rows) {
        setExrThreads(r.exrThreads);
        double best = 1e30;
        uintmax_t bytes = 0;
        for (int rep = 0; rep < 3; ++rep) {
            bytes = 0;
            Stopwatch start;
            for (size_t k = 0; k < frames.size(); ++k) {
                const std::string path = out + "/frame_" + std::to_string(k + 1) + ".exr";
                writeExr(
                    path,
                    {{"", &frames[k][0]}, {"direct", &frames[k][1]}, {"indirect", &frames[k][2]}},
                    {{"relume:renderer", "relume-player"},
                     {"relume:cache", dir},
                     {"relume:frame", std::to_string(k + 1)}},
                    {r.compression, r.half});
                bytes += std::filesystem::file_size(path);
            }
            best = std::min(best, start.seconds());
        }
        std::printf("| %s%s | %s | %d | %.2f s | %.2f | %.1f MiB | %.2f |\n",
                    exrCompressionName(r.compression),
                    exrCompressionIsLossless(r.compression) ? "" : " (lossy)",
                    r.half ? "half" : "float", r.exrThreads, best,
                    1e3 * best / static_cast<double>(frames.size()),
                    static_cast<double>(bytes) / (1 << 20), best / render);
        std::fflush(stdout);
    }
    setExrThreads(0);
    std::filesystem::remove_all(out);
    std::filesystem::remove_all(dir);
}

void goalTable(const std::vector<std::string>& specs, const std::vector<double>& tolerances,
               int threads) {
    std::printf(
        "## Compact and progressive combine on large caches (%d threads; medians of 9 "
        "random point lights in the keys' box; errors of the indirect layer against the "
        "exact combine)\n\n"
        "| cache | trees | RGBE | compact (of RGBE), mean rank | relume-compact | exact "
        "frame ms (combine) | progressive pass 0 ms; RMSE / mean | compact frame ms "
        "(combine) | compact RMSE / mean | compact mean error |\n"
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
        threads);
    for (const std::string& spec : specs) {
        const size_t eq = spec.find('=');
        if (eq == std::string::npos)
            throw UsageError("--goal", "expected NAME=CACHE, got '" + spec + "'");
        for (double t : tolerances) goalRows(spec.substr(0, eq), spec.substr(eq + 1), threads, t);
    }
}

void interactiveTables(const std::string& bundled, const std::string& scratch, int threads,
                       uint32_t largeTrees) {
    Scene scene = loadGltf(bundled);

    // 2. One new arbitrary-light frame at 256×256 from 256 trees (32 box keys × 8 trees).
    const std::string interactive = scratch + "/interactive";
    build(bundled, interactive, keysFromBox({0.4f, 1.2f, 0.4f}, {1.6f, 1.8f, 1.6f}, 32, 1, 8), 256,
          256, threads);
    // 1. Combine throughput on that cache and on a larger one.
    const std::string large = scratch + "/large";
    build(bundled, large, keysFromAnimation(scene.light(), scene.light().frameTimes(), largeTrees),
          512, 512, threads);
    std::printf(
        "## Combine vs streaming read of the same mapped bytes (%d threads, page cache "
        "warm)\n\n",
        threads);
    std::printf(
        "| cache | trees | RGBE bytes | streaming read | combine | combine / read (median "
        "of 9 "
        "alternating pairs) |\n| --- | --- | --- | --- | --- | --- |\n");
    combineRow("bundled, 256×256, 32 box keys × 8 trees", interactive, threads);
    combineRow("bundled, 512×512, 24 keys × " + std::to_string(largeTrees) + " trees", large,
               threads);
    // 4. The progressive combine on both caches.
    std::printf(
        "\n## Progressive combine, pass by pass, against the exact combine (%d threads, "
        "medians of 9 random lights)\n\n",
        threads);
    std::printf(
        "| cache | importance | pass | trees read | combine ms so far | weight read | "
        "RMSE / mean |\n| --- | --- | --- | --- | --- | --- | --- |\n");
    progressiveRows("bundled, 256×256, 32 box keys × 8 trees", interactive, threads,
                    {0.4f, 1.2f, 0.4f}, {1.6f, 1.8f, 1.6f});
    progressiveRows("bundled, 512×512, 24 keys × " + std::to_string(largeTrees) + " trees", large,
                    threads, {0.4f, 1.2f, 0.4f}, {1.6f, 1.8f, 1.6f});
    std::filesystem::remove_all(large);

    {
        PlayerOptions o;
        o.threads = threads;
        CachePlayer player(interactive, o);
        player.render(
            {parseLightSpec("pos=1,1.5,1")});  // first use: checksums verified, pages mapped
        Rng rng(5, 0);
        std::vector<FrameTiming> timings;
        for (int i = 0; i < 21; ++i) {
            // A light anywhere in the keys' box, of any colour.
            PunctualLight l;
            l.positionWorld = glm::vec3(0.4f + 1.2f * rng.uniform(), 1.2f + 0.6f * rng.uniform(),
                                        0.4f + 1.2f * rng.uniform());
            l.intensityWattsPerSr = glm::vec3(rng.uniform(), rng.uniform(), rng.uniform()) * 2.0f;
            timings.push_back(player.render({l}).timing);
        }
        std::sort(timings.begin(), timings.end(), [](const FrameTiming& a, const FrameTiming& b) {
            return a.visibility + a.direct + a.combine + a.coverage <
                   b.visibility + b.direct + b.combine + b.coverage;
        });
        const FrameTiming& m = timings[timings.size() / 2];
        std::printf(
            "\n## One new arbitrary-light frame, 256×256 from 256 trees (median of 21 "
            "random "
            "lights, %d threads), ms\n\n",
            threads);
        std::printf(
            "| visibility | direct | combine | coverage | total |\n| --- | --- | --- | --- "
            "| "
            "--- |\n");
        std::printf("| %.2f | %.2f | %.2f | %.2f | **%.2f** |\n", 1e3 * m.visibility,
                    1e3 * m.direct, 1e3 * m.combine, 1e3 * m.coverage,
                    1e3 * (m.visibility + m.direct + m.combine + m.coverage));
    }
    std::filesystem::remove_all(interactive);
}

void playbackTable(const std::string& cornell, const std::string& scratch, int threads) {
    if (std::filesystem::exists(cornell)) {
        const std::string dir = scratch + "/cornell";
        CachePlayer player = cornellPlayer(cornell, dir, threads);
        std::vector<PunctualLight> keys = player.keyLights();
        player.render({keys[0]});
        double best = 1e30;
        FrameTiming sum;
        for (int pass = 0; pass < 3; ++pass) {
            FrameTiming s;
            Stopwatch start;
            for (const auto& k : keys) {
                FrameTiming t = player.render({k}).timing;
                s.visibility += t.visibility, s.direct += t.direct, s.combine += t.combine,
                    s.coverage += t.coverage;
            }
            double seconds = start.seconds();
            if (seconds < best) best = seconds, sum = s;
        }
        double n = static_cast<double>(keys.size());
        std::printf(
            "\n## Playback of the 100-key cornell-moving-light cache, 300×300 (%d threads, "
            "best of 3 passes)\n\n",
            threads);
        std::printf(
            "| frames | visibility | direct | combine | coverage ms/frame | frames/s (no "
            "file "
            "writing) |\n| --- | --- | --- | --- | --- | --- |\n");
        std::printf("| %zu | %.2f | %.2f | %.2f | %.2f | **%.0f** |\n", keys.size(),
                    1e3 * sum.visibility / n, 1e3 * sum.direct / n, 1e3 * sum.combine / n,
                    1e3 * sum.coverage / n, n / best);
        std::filesystem::remove_all(dir);
    }
}

}  // namespace relume::bench_player
