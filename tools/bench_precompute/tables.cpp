// The tables of relume-bench-precompute (tables.h).
#include "tables.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/task_arena.h>

#include "relume/core/stopwatch.h"
#include "relume/precompute/precompute.h"
#include "relume/scene/gbuffer.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/scene.h"
#include "relume/transport/gather.h"
#include "relume/transport/trees.h"

namespace relume::bench_precompute {
namespace {

// Best of `repeats` timings of f().
template <class F>
double bestOf(int repeats, F&& f) {
    double best = 1e30;
    for (int i = 0; i < repeats; ++i) {
        Stopwatch t;
        f();
        best = std::min(best, t.seconds());
    }
    return best;
}

}  // namespace

void gatherTable(const Setup& s, int threads) {
    RayTracer tracer(s.scene);
    ShootSettings shoot;
    Forest forest = shootForest(s.scene, tracer, s.keys, shoot);
    GBuffer g = renderGBuffer(s.scene, tracer, s.camera, s.width, s.height, 1, 1);
    GatherSettings gather;
    gather.maxGeometryTerm = 1.0f / std::pow(defaultClampDistance(s.scene), 2.0f);
    const int tilesX = (s.width + kTileSize - 1) / kTileSize,
              tilesY = (s.height + kTileSize - 1) / kTileSize;
    std::vector<std::pair<int, int>> tiles;
    for (int y = 0; y < tilesY; ++y)
        for (int x = 0; x < tilesX; ++x) tiles.emplace_back(x, y);
    // Record the packets of as many tiles as fit in ~600 MB, spread over the image.
    std::vector<RayPacket16> packets;
    std::vector<std::pair<int, int>> chosen;
    const size_t cap = (600u << 20) / sizeof(RayPacket16);
    size_t stride = 1;
    {
        std::vector<RayPacket16> probe;
        collectGatherPackets(forest, g, tracer, gather, tilesX / 2, tilesY / 2, probe);
        size_t perTile = std::max<size_t>(1, probe.size());
        stride = std::max<size_t>(1, perTile * tiles.size() / cap + 1);
    }
    for (size_t i = 0; i < tiles.size(); i += stride) {
        chosen.push_back(tiles[i]);
        collectGatherPackets(forest, g, tracer, gather, tiles[i].first, tiles[i].second, packets);
    }
    uint64_t rays = 0;
    for (const auto& p : packets)
        for (int l = 0; l < 16; ++l) rays += p.tnear[l] <= p.tfar[l];
    tbb::task_arena arena(threads);
    double gatherSeconds = 0, coherent = 0, incoherent = 0, stream = 0, single = 0;
    uint64_t gatherRays = 0;
    arena.execute([&] {
        gatherSeconds = bestOf(3, [&] {
            gatherRays = tbb::parallel_reduce(
                tbb::blocked_range<size_t>(0, chosen.size(), 1), uint64_t{0},
                [&](const tbb::blocked_range<size_t>& r, uint64_t acc) {
                    TileImages out;
                    for (size_t i = r.begin(); i < r.end(); ++i) {
                        gatherTile(forest, g, tracer, gather, chosen[i].first, chosen[i].second,
                                   out);
                        acc += out.occlusionRays;
                    }
                    return acc;
                },
                std::plus<uint64_t>());
        });
        auto packetLoop = [&](bool isCoherent) {
            return bestOf(3, [&] {
                tbb::parallel_for(tbb::blocked_range<size_t>(0, packets.size(), 256),
                                  [&](const tbb::blocked_range<size_t>& r) {
                                      alignas(64) int valid[16];
                                      for (int l = 0; l < 16; ++l) valid[l] = -1;
                                      for (size_t i = r.begin(); i < r.end(); ++i) {
                                          RayPacket16 p = packets[i];
                                          tracer.occluded16(valid, p, isCoherent);
                                      }
                                  });
            });
        };
        coherent = packetLoop(true);
        incoherent = packetLoop(false);
        stream = bestOf(3, [&] {
            tbb::parallel_for(
                tbb::blocked_range<size_t>(0, packets.size(), 64),
                [&](const tbb::blocked_range<size_t>& r) {
                    std::vector<Ray> batch;
                    for (size_t i = r.begin(); i < r.end(); ++i)
                        for (int l = 0; l < 16; ++l) {
                            const RayPacket16& p = packets[i];
                            if (p.tnear[l] > p.tfar[l]) continue;
                            batch.push_back(Ray{p.orgX[l], p.orgY[l], p.orgZ[l], p.tnear[l],
                                                p.dirX[l], p.dirY[l], p.dirZ[l], 0.0f, p.tfar[l],
                                                ~0u, 0, 0});
                        }
                    tracer.occludedStream(batch.data(), batch.size(), true);
                });
        });
        single = bestOf(1, [&] {
            tbb::parallel_for(tbb::blocked_range<size_t>(0, packets.size(), 256),
                              [&](const tbb::blocked_range<size_t>& r) {
                                  for (size_t i = r.begin(); i < r.end(); ++i)
                                      for (int l = 0; l < 16; ++l) {
                                          const RayPacket16& p = packets[i];
                                          if (p.tnear[l] > p.tfar[l]) continue;
                                          tracer.occluded({p.orgX[l], p.orgY[l], p.orgZ[l]},
                                                          {p.dirX[l], p.dirY[l], p.dirZ[l]},
                                                          p.tfar[l]);
                                      }
                              });
        });
    });
    auto mrays = [&](double seconds) { return static_cast<double>(rays) * 1e-6 / seconds; };
    std::printf(
        "| %s | %zu | %zu of %zu | %.2f M | %.1f | %.1f | %.1f | %.1f | %.1f | **%.0f %%** |\n",
        s.name.c_str(), s.scene.triangleCount(), chosen.size(), tiles.size(),
        static_cast<double>(rays) * 1e-6, static_cast<double>(gatherRays) * 1e-6 / gatherSeconds,
        mrays(coherent), mrays(incoherent), mrays(stream), mrays(single),
        100.0 * (static_cast<double>(gatherRays) / gatherSeconds) /
            (static_cast<double>(rays) / coherent));
}

void paperTable(const Setup& s, int threads, const std::string& scratch) {
    for (int disc : {0, 4}) {
        PrecomputeSettings p;
        p.width = s.width;
        p.height = s.height;
        p.threads = threads;
        p.discontinuity = disc;
        p.clampDistance = defaultClampDistance(s.scene);
        p.quiet = true;
        std::string dir = scratch + "/paper-" + std::to_string(disc);
        std::filesystem::remove_all(dir);
        PrecomputeReport r = runPrecompute(s.scene, s.camera, s.keys, p, dir,
                                           recordedSettings(p, s.keys, s.scene.sourcePath), false);
        std::filesystem::remove_all(dir);
        std::printf("| %s | %s | %.3f | %.3f | %.3f | %.3f | %.3f | **%.2f** | %.1f M | %.1f |\n",
                    s.name.c_str(), disc ? "4×4" : "off", r.seconds.load, r.seconds.shoot,
                    r.seconds.denominators, r.seconds.gbuffer, r.seconds.gather, r.seconds.total,
                    static_cast<double>(r.gatherRays) * 1e-6,
                    static_cast<double>(r.cacheBytes) / (1 << 20));
    }
}

void clampTable(const Setup& s, int threads) {
    RayTracer tracer(s.scene);
    std::vector<Key> keys = {s.keys.front()};
    keys[0].trees = 2000;
    ShootSettings shoot;
    shoot.threads = threads;
    Forest forest = shootForest(s.scene, tracer, keys, shoot);
    const int res = 96;
    GBuffer g = renderGBuffer(s.scene, tracer, s.camera, res, res, 1, 1);
    double energy[2] = {0, 0};
    float d = defaultClampDistance(s.scene);
    for (int c = 0; c < 2; ++c) {
        GatherSettings gather;
        gather.maxGeometryTerm = c == 0 ? 1.0f / (d * d) : 1e30f;
        tbb::task_arena arena(threads);
        arena.execute([&] {
            energy[c] = tbb::parallel_reduce(
                tbb::blocked_range<int>(0, 9, 1), 0.0,
                [&](const tbb::blocked_range<int>& r, double acc) {
                    TileImages out;
                    for (int t = r.begin(); t < r.end(); ++t) {
                        gatherTile(forest, g, tracer, gather, t % 3, t / 3, out);
                        for (const auto& v : out.rgb) acc += static_cast<double>(v.x + v.y + v.z);
                    }
                    return acc;
                },
                std::plus<double>());
        });
    }
    std::printf("| %s | %.3g m (1 %% of the diagonal) | %.1f %% |\n", s.name.c_str(),
                static_cast<double>(d), 100.0 * (1.0 - energy[0] / energy[1]));
}

}  // namespace relume::bench_precompute
