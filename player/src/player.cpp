#include "relume/player/player.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>

#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "relume/cache_format/reader.h"
#include "relume/cache_format/rgbe.h"
#include "relume/core/error.h"
#include "relume/core/log.h"
#include "relume/estimator/build_settings.h"
#include "relume/estimator/estimator.h"
#include "relume/estimator/records.h"
#include "relume/scene/emission.h"
#include "relume/scene/error.h"
#include "relume/scene/limits.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"

namespace relume {

struct CachePlayer::Pool {
    explicit Pool(int threads)
        : arena(threads > 0 ? threads : tbb::this_task_arena::max_concurrency()) {}
    tbb::task_arena arena;
};

void CachePlayer::runInPool(const std::function<void()>& job) const {
    pool_->arena.execute(job);
}

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) {
    return std::chrono::duration<double>(Clock::now() - t).count();
}

glm::vec3 load3(const float* v) {
    return {v[0], v[1], v[2]};
}

}  // namespace

CachePlayer::CachePlayer(const std::string& cacheDir, const PlayerOptions& options)
    : cacheDir_(cacheDir), options_(options) {
    cache::ReaderOptions ro;
    ro.verifyChecksums = options.verifyChecksums;
    reader_ = std::make_unique<cache::CacheReader>(cacheDir, ro);
    if (!reader_->isComplete())
        log::warn(cacheDir + ": the cache is incomplete (" +
                  std::to_string(reader_->tilesDone(reader_->layers().size() - 1)) + " of " +
                  std::to_string(reader_->tileCount()) +
                  " tiles of its last build); missing tiles play black. Rerun relume-precompute to "
                  "finish it");
    const BuildSettings settings =
        buildSettingsFromJson(reader_->manifest().layerSettings(0), cacheDir);
    std::string scenePath = options.scenePath;
    if (scenePath.empty()) {
        if (settings.scenePath.empty())
            throw FileError(cacheDir, "settings",
                            "the cache does not name its scene; give it with --scene");
        scenePath = settings.scenePath;
        if (!std::filesystem::exists(scenePath))
            throw FileError(cacheDir, "settings",
                            "its scene '" + scenePath + "' is not there; give it with --scene");
    }
    LoadOptions lo;
    lo.albedoOverride = settings.albedoOverride;
    scene_ = std::make_unique<Scene>(loadGltf(scenePath, lo));
    camera_ = estimator::cameraFromRecord(reader_->camera());
    const uint64_t hash = sceneHash(*scene_, camera_);
    if (hash != reader_->info().sceneHash)
        throw SceneError(scenePath, "scene",
                         fmt::format("scene hash {:016x} differs from the cache's {:016x}: the "
                                     "cache {} was built for another scene (or camera)",
                                     hash, reader_->info().sceneHash, cacheDir));
    keys_ = estimator::keysFromRecords(reader_->keys());
    for (size_t k = 0; k < keys_.size(); ++k) {
        const std::string why = unusableLight(keys_[k].light, scene_.get());
        if (!why.empty())
            throw FileError(
                cacheDir,
                "key " + std::to_string(k + 1) + " (KEYS record " + std::to_string(k) + ")", why);
    }
    trees_ = estimator::treesFromRecords(reader_->trees());
    tracer_ = std::make_unique<RayTracer>(*scene_);
    pool_ = std::make_unique<Pool>(options.threads);
}

CachePlayer::~CachePlayer() = default;

int CachePlayer::width() const {
    return static_cast<int>(reader_->info().width);
}
int CachePlayer::height() const {
    return static_cast<int>(reader_->info().height);
}

std::vector<PunctualLight> CachePlayer::keyLights() const {
    std::vector<PunctualLight> lights;
    for (const Key& k : keys_) lights.push_back(k.light);
    return lights;
}

std::vector<float> CachePlayer::weights(const std::vector<PunctualLight>& lights) const {
    std::vector<float> w;
    pool_->arena.execute([&] { w = estimator::balanceWeights(trees_, lights, *tracer_); });
    return w;
}

ImageRGB CachePlayer::combine(const std::vector<float>& weightsRgb, FrameTiming* timing) const {
    const int w = width(), h = height();
    ImageRGB image(w, h);
    const uint32_t tiles = reader_->tileCount();
    std::atomic<uint64_t> chunks{0};
    const cache::SimdPath path =
        options_.forceScalarCombine ? cache::SimdPath::Scalar : cache::bestSimdPath();
    auto start = Clock::now();
    pool_->arena.execute([&] {
        tbb::parallel_for(
            tbb::blocked_range<uint32_t>(0, tiles, 1), [&](const tbb::blocked_range<uint32_t>& r) {
                alignas(64) float acc[3 * cache::kPixelsPerTile];
                uint64_t local = 0;
                for (uint32_t t = r.begin(); t < r.end(); ++t) {
                    std::fill(std::begin(acc), std::end(acc), 0.0f);
                    cache::TileView view = reader_->tile(t);
                    for (const cache::TileRun& run : view)
                        local +=
                            cache::accumulateRgbeRun(run.chunks, run.treeIndices, run.chunkCount,
                                                     weightsRgb.data(), acc, path);
                    cache::TileRect rect = reader_->tileRect(t);
                    for (uint32_t y = 0; y < rect.height; ++y)
                        for (uint32_t x = 0; x < rect.width; ++x) {
                            uint32_t p = y * cache::kTileSize + x;
                            image.at(static_cast<int>(rect.x0 + x), static_cast<int>(rect.y0 + y)) =
                                glm::vec3(acc[p], acc[cache::kPixelsPerTile + p],
                                          acc[2 * cache::kPixelsPerTile + p]);
                        }
                }
                chunks += local;
            });
    });
    if (timing) {
        timing->combine = since(start);
        timing->chunksRead = chunks.load();
    }
    return image;
}

ImageRGB CachePlayer::direct(const std::vector<PunctualLight>& lights) const {
    const int w = width(), h = height();
    ImageRGB image(w, h);
    auto gbuffer = reader_->gbuffer();
    const uint32_t spp = reader_->info().samplesPerPixel;
    const float invSpp = 1.0f / static_cast<float>(spp);
    const RayTracer& tracer = *tracer_;
    pool_->arena.execute([&] {
        tbb::parallel_for(
            tbb::blocked_range<int>(0, h, 2), [&](const tbb::blocked_range<int>& rows) {
                // Shadow rays towards each light in packets of 16 (coherent: they
                // converge on the light); contributions wait for their lane.
                RayPacket16 packet;
                packet.reset();
                int valid[16];
                size_t lanePixel[16];
                glm::vec3 laneValue[16];
                int lanes = 0;
                auto flush = [&] {
                    for (int l = 0; l < 16; ++l) valid[l] = l < lanes ? -1 : 0;
                    tracer.occluded16(valid, packet, true);
                    for (int l = 0; l < lanes; ++l)
                        if (packet.tfar[l] >= 0.0f) image.pixels[lanePixel[l]] += laneValue[l];
                    lanes = 0;
                };
                for (const PunctualLight& light : lights)
                    for (int y = rows.begin(); y < rows.end(); ++y)
                        for (int x = 0; x < w; ++x) {
                            const size_t pixel = static_cast<size_t>(y) * static_cast<size_t>(w) +
                                                 static_cast<size_t>(x);
                            for (uint32_t k = 0; k < spp; ++k) {
                                const cache::GBufferSample& s = gbuffer[pixel * spp + k];
                                if (!(s.flags & cache::kGBufferFlagHit)) continue;
                                glm::vec3 p = load3(s.positionWorld), n = load3(s.normalWorld);
                                glm::vec3 irradiance = light.irradianceAt(p, n);
                                if (maxComponent(irradiance) <= 0.0f) continue;
                                // The sample faces the light: the ray leaves on the n side.
                                packet.set(lanes, tracer.shadowRay(p, n, light.positionWorld));
                                lanePixel[lanes] = pixel;
                                laneValue[lanes] = irradiance * (kInvPi * invSpp) * load3(s.albedo);
                                if (++lanes == 16) flush();
                            }
                        }
                if (lanes > 0) flush();
            });
    });
    return image;
}

double CachePlayer::coverage(const PunctualLight& light, uint64_t seed) const {
    const RayTracer& tracer = *tracer_;
    Rng rng(seed, 0x636f76ull);  // "cov"
    int hits = 0, covered = 0;
    for (int i = 0; i < options_.coverageProbes; ++i) {
        glm::vec3 dir = sampleEmission(light, rng.uniform(), rng.uniform(), rng.uniform());
        Hit h = tracer.intersect(light.positionWorld, dir);
        if (!h.found) continue;  // leaves the scene: lit nothing, so nothing to miss
        ++hits;
        glm::vec3 x = light.positionWorld + h.t * dir;
        glm::vec3 n =
            glm::dot(h.geometricNormal, dir) < 0.0f ? h.geometricNormal : -h.geometricNormal;
        covered += estimator::covered(x, n, keys_, tracer);
    }
    return hits ? static_cast<double>(covered) / hits : 1.0;
}

void CachePlayer::requireFinite(const Frame& f) const {
    for (const ImageRGB* image : {&f.direct, &f.indirect})
        for (size_t i = 0; i < image->pixels.size(); ++i) {
            const glm::vec3& p = image->pixels[i];
            if (std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z)) continue;
            const int x = static_cast<int>(i % static_cast<size_t>(image->width)),
                      y = static_cast<int>(i / static_cast<size_t>(image->width));
            const int tile = y / static_cast<int>(cache::kTileSize) *
                                 static_cast<int>((reader_->info().width + cache::kTileSize - 1) /
                                                  cache::kTileSize) +
                             x / static_cast<int>(cache::kTileSize);
            throw FileError(cacheDir_, fmt::format("tile {} pixel ({}, {})", tile, x, y),
                            fmt::format("the {} layer is not finite there ({}, {}, {}): the "
                                        "cache's values overflow once weighted",
                                        image == &f.direct ? "direct" : "indirect", p.x, p.y, p.z));
        }
}

Frame CachePlayer::render(const std::vector<PunctualLight>& lights) {
    Frame f;
    auto t = Clock::now();
    std::vector<float> w = weights(lights);
    f.timing.visibility = since(t);
    for (size_t i = 0; i < w.size(); i += 3)
        f.timing.treesWeighted += (w[i] != 0 || w[i + 1] != 0 || w[i + 2] != 0);
    t = Clock::now();
    f.direct = direct(lights);
    f.timing.direct = since(t);
    f.indirect = combine(w, &f.timing);
    requireFinite(f);
    t = Clock::now();
    for (const PunctualLight& l : lights) f.coverage.push_back(coverage(l));
    f.timing.coverage = since(t);
    return f;
}

Frame CachePlayer::renderNoReuse(uint32_t key) {
    if (key >= keys_.size())
        throw std::out_of_range("key " + std::to_string(key) + " is not in the cache");
    const PunctualLight& light = keys_[key].light;
    Frame f;
    auto t = Clock::now();
    // W(s) = I_f / (n_f pl_f) for the trees of key f (docs/estimator.md, "No reuse").
    std::vector<float> w(trees_.size() * 3, 0.0f);
    for (size_t i = 0; i < trees_.size(); ++i) {
        const glm::dvec3 v = estimator::noReuseWeight(trees_[i], key, keys_[key]);
        if (!(v.x > 0.0 || v.y > 0.0 || v.z > 0.0)) continue;
        for (int c = 0; c < 3; ++c) w[3 * i + static_cast<size_t>(c)] = static_cast<float>(v[c]);
        ++f.timing.treesWeighted;
    }
    f.timing.visibility = since(t);
    t = Clock::now();
    f.direct = direct({light});
    f.timing.direct = since(t);
    f.indirect = combine(w, &f.timing);
    requireFinite(f);
    f.coverage.push_back(1.0);
    return f;
}

}  // namespace relume
