// Section 7 of relume-bench-player (tables.h): the direct layer's shadow rays
// through the player against the same rays replayed bare through Embree.
#include <algorithm>
#include <cinttypes>
#include <cstdio>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "relume/cache_format/reader.h"
#include "relume/core/error.h"
#include "relume/core/stopwatch.h"
#include "relume/player/player.h"
#include "relume/scene/ray_tracer.h"
#include "tables.h"

namespace relume::bench_player {
namespace {

// How the replay groups a layer's rays into packets of 16 (lanes filled in
// this order, unlit samples skipped, as the player fills them).
enum class Order {
    Rows,    // per light, pairs of image rows, pixel by pixel, every sample of a pixel
    Blocks,  // per 4 × 4 pixel block, per sample, per light: the player's order
};

// The layer's shadow rays of `lights` on the G-buffer samples `g` (S per
// pixel), one packet list per task (a pair of rows or a row of 4 × 4 blocks,
// the player's task grain).
std::vector<std::vector<RayPacket16>> packets(const CachePlayer& player,
                                              const cache::GBufferSample* g, uint32_t S,
                                              const std::vector<PunctualLight>& lights, Order order,
                                              uint64_t& rays) {
    const int w = player.width(), h = player.height();
    const RayTracer& tracer = player.tracer();
    std::vector<std::vector<RayPacket16>> tasks;
    rays = 0;
    RayPacket16 p;
    int lanes = 0;
    auto add = [&](std::vector<RayPacket16>& out, const PunctualLight& l, int x, int y,
                   uint32_t k) {
        const cache::GBufferSample& s =
            g[(static_cast<size_t>(y) * static_cast<size_t>(w) + static_cast<size_t>(x)) * S + k];
        if (!(s.flags & cache::kGBufferFlagHit)) return;
        const glm::vec3 at(s.positionWorld[0], s.positionWorld[1], s.positionWorld[2]);
        const glm::vec3 n(s.normalWorld[0], s.normalWorld[1], s.normalWorld[2]);
        const glm::vec3 e = l.irradianceAt(at, n);
        if (!(std::max({e.x, e.y, e.z}) > 0.0f)) return;
        if (lanes == 0) p.reset();
        p.set(lanes, tracer.shadowRay(at, n, l.positionWorld));
        ++rays;
        if (++lanes == 16) out.push_back(p), lanes = 0;
    };
    auto close = [&](std::vector<RayPacket16>& out) {
        if (lanes > 0) {
            for (int l = lanes; l < 16; ++l) p.tnear[l] = kEmptyRayTnear, p.tfar[l] = kEmptyRayTfar;
            out.push_back(p);
        }
        lanes = 0;
    };
    if (order == Order::Rows) {
        for (int y0 = 0; y0 < h; y0 += 2) {
            tasks.emplace_back();
            for (const PunctualLight& l : lights)
                for (int y = y0; y < std::min(h, y0 + 2); ++y)
                    for (int x = 0; x < w; ++x)
                        for (uint32_t k = 0; k < S; ++k) add(tasks.back(), l, x, y, k);
            close(tasks.back());
        }
    } else {
        for (int y0 = 0; y0 < h; y0 += 4) {
            tasks.emplace_back();
            for (int x0 = 0; x0 < w; x0 += 4)
                for (uint32_t k = 0; k < S; ++k)
                    for (const PunctualLight& l : lights)
                        for (int y = y0; y < std::min(h, y0 + 4); ++y)
                            for (int x = x0; x < std::min(w, x0 + 4); ++x)
                                add(tasks.back(), l, x, y, k);
            close(tasks.back());
        }
    }
    return tasks;
}

// Seconds to trace every packet of `tasks` (coherent hint, all lanes active
// but the padding, which is the empty ray): best of 3.
double replay(const RayTracer& tracer, std::vector<std::vector<RayPacket16>> tasks,
              tbb::task_arena& arena) {
    double best = 1e30;
    int valid[16];
    std::fill(valid, valid + 16, -1);
    for (int r = 0; r < 3; ++r) {
        std::vector<std::vector<RayPacket16>> copy = tasks;  // occlusion writes tfar
        Stopwatch t;
        arena.execute([&] {
            tbb::parallel_for(tbb::blocked_range<size_t>(0, copy.size(), 1),
                              [&](const tbb::blocked_range<size_t>& range) {
                                  for (size_t i = range.begin(); i < range.end(); ++i)
                                      for (RayPacket16& p : copy[i])
                                          tracer.occluded16(valid, p, true);
                              });
        });
        best = std::min(best, t.seconds());
    }
    return best;
}

template <class F>
double bestOf(int repeats, F&& f) {
    double best = 1e30;
    for (int i = 0; i < repeats; ++i) {
        Stopwatch t;
        f(i);
        best = std::min(best, t.seconds());
    }
    return best;
}

// A row of the table for the cache at `dir`.
void directRows(const std::string& name, const std::string& dir, int threads) {
    PlayerOptions options;
    options.verifyChecksums = false;  // the layer reads the G-buffer, never a chunk
    options.threads = threads;
    const CachePlayer player(dir, options);
    const uint32_t S = player.directSamplesPerPixel();
    // The G-buffer samples the player lights: its own (traced like the
    // player's, from the same seed) only for S other than the cache's.
    if (S != player.reader().info().samplesPerPixel) {
        std::printf("| %s | %dx%d | %u (own) | (replay needs the cache's samples) |\n",
                    name.c_str(), player.width(), player.height(), S);
        return;
    }
    const cache::GBufferSample* g = player.reader().gbuffer().data();
    const std::vector<PunctualLight> keys = player.keyLights();
    // A key light per run (the direct layer is memoised per light set).
    auto light = [&](int i) {
        return std::vector<PunctualLight>{keys[static_cast<size_t>(i) * 7 % keys.size()]};
    };
    player.direct(light(0));
    const double directSeconds = bestOf(5, [&](int i) { player.direct(light(i + 1)); });
    const double previewSeconds =
        bestOf(5, [&](int i) { player.directPreview(light(i + 1), static_cast<uint64_t>(i)); });
    uint64_t rays = 0, rowRays = 0;
    tbb::task_arena arena(threads);
    const double blocks =
        replay(player.tracer(), packets(player, g, S, light(1), Order::Blocks, rays), arena);
    const double rows =
        replay(player.tracer(), packets(player, g, S, light(1), Order::Rows, rowRays), arena);
    const double r = static_cast<double>(rays) * 1e-6;
    std::printf(
        "| %s | %dx%d | %u | %.2f M | %.1f ms = %.1f Mrays/s | %.1f ms | %.1f Mrays/s | "
        "%.1f Mrays/s | %.0f %% |\n",
        name.c_str(), player.width(), player.height(), S, r, 1e3 * directSeconds, r / directSeconds,
        1e3 * previewSeconds, r / rows, r / blocks, 100.0 * blocks / directSeconds);
    std::fflush(stdout);
}

}  // namespace

void directTable(const std::vector<std::string>& specs, int threads) {
    std::printf(
        "## The direct layer's shadow rays (%d threads; one key light; best of 5 layers, "
        "best of 3 replays)\n\n"
        "| cache | image | S | shadow rays | direct(lights) | directPreview (1 sample) | "
        "bare occluded16, rows of 2 | bare occluded16, 4x4 blocks | bare / direct |\n"
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n",
        threads);
    for (const std::string& spec : specs) {
        const auto eq = std::find(spec.begin(), spec.end(), '=');
        if (eq == spec.end())
            throw UsageError("--direct", "expected NAME=CACHE, got '" + spec + "'");
        directRows(std::string(spec.begin(), eq), std::string(eq + 1, spec.end()), threads);
    }
}

}  // namespace relume::bench_player
