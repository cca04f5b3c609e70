#include "relume/player/player.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/task_arena.h>
#include <nlohmann/json.hpp>

#include "relume/cache_format/reader.h"
#include "relume/cache_format/rgbe.h"
#include "relume/core/error.h"
#include "relume/core/log.h"
#include "relume/scene/emission.h"
#include "relume/scene/error.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"

namespace relume {

struct CachePlayer::Pool {
    explicit Pool(int threads)
        : arena(threads > 0 ? threads : tbb::this_task_arena::max_concurrency()) {}
    tbb::task_arena arena;
};

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) {
    return std::chrono::duration<double>(Clock::now() - t).count();
}

glm::vec3 vec3(const float* v) {
    return {v[0], v[1], v[2]};
}

Camera cameraFromRecord(const cache::CameraRecord& r) {
    Camera c;
    c.name = "cache camera";
    c.eyeWorld = vec3(r.eyeWorld);
    for (int col = 0; col < 3; ++col)
        for (int row = 0; row < 3; ++row)
            c.worldFromCamera[col][row] = r.worldFromCamera[col * 3 + row];
    c.yfovRad = r.yfovRad;
    return c;
}

PunctualLight lightFromKey(const cache::KeyRecord& k, uint32_t index) {
    PunctualLight l;
    l.name = "key " + std::to_string(index + 1);
    l.positionWorld = vec3(k.positionWorld);
    l.directionWorld = vec3(k.directionWorld);
    if (k.profile == static_cast<uint32_t>(cache::EmissionProfile::Spot)) {
        l.type = PunctualLight::Type::Spot;
        l.innerConeRad = k.innerConeRad;
        l.outerConeRad = k.outerConeRad;
    }
    // Peak intensity = power × pl along the axis (power / 4π for a point).
    l.intensityWattsPerSr = vec3(k.powerWatts) * k.densityPeakPerSr;
    return l;
}

}  // namespace

CachePlayer::CachePlayer(const std::string& cacheDir, const PlayerOptions& options)
    : options_(options) {
    cache::ReaderOptions ro;
    ro.verifyChecksums = options.verifyChecksums;
    reader_ = std::make_unique<cache::CacheReader>(cacheDir, ro);
    if (!reader_->isComplete())
        log::warn(cacheDir + ": the cache is incomplete (" +
                  std::to_string(reader_->tilesDone(reader_->layers().size() - 1)) + " of " +
                  std::to_string(reader_->tileCount()) +
                  " tiles of its last build); missing tiles play black. Rerun relume-precompute to "
                  "finish it");
    nlohmann::json settings =
        nlohmann::json::parse(reader_->manifest().layerSettings(0), nullptr, false);
    std::string scenePath = options.scenePath;
    if (scenePath.empty()) {
        if (!settings.is_object() || !settings.contains("scene") || !settings["scene"].is_string())
            throw FileError(cacheDir, "settings",
                            "the cache does not name its scene; give it with --scene");
        scenePath = settings["scene"].get<std::string>();
        if (!std::filesystem::exists(scenePath))
            throw FileError(cacheDir, "settings",
                            "its scene '" + scenePath + "' is not there; give it with --scene");
    }
    LoadOptions lo;
    if (settings.is_object() && settings.contains("albedo") && settings["albedo"].is_array() &&
        settings["albedo"].size() == 3)
        lo.albedoOverride =
            glm::vec3(settings["albedo"][0].get<float>(), settings["albedo"][1].get<float>(),
                      settings["albedo"][2].get<float>());
    scene_ = std::make_unique<Scene>(loadGltf(scenePath, lo));
    camera_ = cameraFromRecord(reader_->camera());
    uint64_t hash = sceneHash(*scene_, camera_);
    if (hash != reader_->info().sceneHash) {
        char buf[160];
        std::snprintf(buf, sizeof buf, "scene hash %016llx differs from the cache's %016llx",
                      static_cast<unsigned long long>(hash),
                      static_cast<unsigned long long>(reader_->info().sceneHash));
        throw SceneError(scenePath, "scene",
                         std::string(buf) + ": the cache " + cacheDir +
                             " was built for another scene (or camera)");
    }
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
    auto keys = reader_->keys();
    for (uint32_t k = 0; k < keys.size(); ++k) lights.push_back(lightFromKey(keys[k], k));
    return lights;
}

std::vector<float> CachePlayer::weights(const std::vector<PunctualLight>& lights) const {
    auto trees = reader_->trees();
    std::vector<float> w(trees.size() * 3, 0.0f);
    const RayTracer& tracer = *tracer_;
    pool_->arena.execute([&] {
        tbb::parallel_for(
            tbb::blocked_range<size_t>(0, trees.size(), 256),
            [&](const tbb::blocked_range<size_t>& r) {
                std::vector<Ray> rays;
                std::vector<std::pair<uint32_t, glm::vec3>>
                    pending;  // (tree, I·g/D) awaiting visibility
                for (const PunctualLight& light : lights) {
                    rays.clear();
                    pending.clear();
                    for (size_t i = r.begin(); i < r.end(); ++i) {
                        const cache::TreeRecord& t = trees[i];
                        if ((t.flags & cache::kTreeFlagMissed) || !(t.denominator > 0.0)) continue;
                        glm::vec3 x1 = vec3(t.x1World), n1 = vec3(t.n1World);
                        // W(s) = I · g / D: the irradiance at x1 is I·g.
                        glm::vec3 irradiance = light.irradianceAt(x1, n1);
                        if (maxComponent(irradiance) <= 0.0f) continue;
                        glm::vec3 value = irradiance * static_cast<float>(1.0 / t.denominator);
                        glm::vec3 origin = x1 + tracer.epsilon() * n1;
                        glm::vec3 seg = light.positionWorld - origin;
                        float len = glm::length(seg);
                        glm::vec3 dir = seg / len;
                        rays.push_back(Ray{origin.x, origin.y, origin.z, 0.0f, dir.x, dir.y, dir.z,
                                           0.0f, len - tracer.epsilon(), ~0u, 0, 0});
                        pending.emplace_back(static_cast<uint32_t>(i), value);
                    }
                    if (rays.empty()) continue;
                    tracer.occludedStream(rays.data(), rays.size(), false);
                    for (size_t k = 0; k < rays.size(); ++k) {
                        if (rays[k].tfar < 0.0f) continue;
                        float* out = &w[3 * static_cast<size_t>(pending[k].first)];
                        out[0] += pending[k].second.x, out[1] += pending[k].second.y,
                            out[2] += pending[k].second.z;
                    }
                }
            });
    });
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
    const float eps = tracer.epsilon();
    pool_->arena.execute([&] {
        tbb::parallel_for(
            tbb::blocked_range<int>(0, h, 2), [&](const tbb::blocked_range<int>& rows) {
                // Shadow rays towards each light in packets of 16 (coherent: they
                // converge on the light); contributions wait for their lane.
                RayPacket16 packet;
                for (int l = 0; l < 16; ++l)
                    packet.tnear[l] = 0.0f, packet.time[l] = 0.0f, packet.mask[l] = ~0u,
                    packet.id[l] = 0, packet.flags[l] = 0;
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
                                glm::vec3 p = vec3(s.positionWorld), n = vec3(s.normalWorld);
                                glm::vec3 irradiance = light.irradianceAt(p, n);
                                if (maxComponent(irradiance) <= 0.0f) continue;
                                // The sample faces the light: leave its surface on the n side.
                                glm::vec3 origin = p + eps * n;
                                glm::vec3 seg = light.positionWorld - origin;
                                float len = glm::length(seg);
                                packet.orgX[lanes] = origin.x, packet.orgY[lanes] = origin.y,
                                packet.orgZ[lanes] = origin.z;
                                packet.dirX[lanes] = seg.x / len, packet.dirY[lanes] = seg.y / len,
                                packet.dirZ[lanes] = seg.z / len;
                                packet.tfar[lanes] = len - eps;
                                lanePixel[lanes] = pixel;
                                laneValue[lanes] = irradiance * (kInvPi * invSpp) * vec3(s.albedo);
                                if (++lanes == 16) flush();
                            }
                        }
                if (lanes > 0) flush();
            });
    });
    return image;
}

double CachePlayer::coverage(const PunctualLight& light, uint64_t seed) const {
    auto keys = reader_->keys();
    std::vector<PunctualLight> keyLight = keyLights();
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
        // D(x) > 0 when some key shoots towards x with positive density and sees it from the n
        // side.
        for (uint32_t k = 0; k < keys.size(); ++k) {
            const PunctualLight& key = keyLight[k];
            glm::vec3 toKey = key.positionWorld - x;
            float dist = glm::length(toKey);
            if (!(glm::dot(n, toKey) > 0.0f) || keys[k].treesShot == 0) continue;
            if (!(emissionDensity(key, -toKey / dist) > 0.0f)) continue;
            if (tracer.visible(x, n, key.positionWorld)) {
                ++covered;
                break;
            }
        }
    }
    return hits ? static_cast<double>(covered) / hits : 1.0;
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
    t = Clock::now();
    for (const PunctualLight& l : lights) f.coverage.push_back(coverage(l));
    f.timing.coverage = since(t);
    return f;
}

Frame CachePlayer::renderNoReuse(uint32_t key) {
    auto keys = reader_->keys();
    auto trees = reader_->trees();
    if (key >= keys.size())
        throw std::out_of_range("key " + std::to_string(key) + " is not in the cache");
    const PunctualLight light = lightFromKey(keys[key], key);
    Frame f;
    auto t = Clock::now();
    // W(s) = I_f(ω0) / (n_f pl_f(ω0)) for the trees of key f; ω0 from x1.
    std::vector<float> w(trees.size() * 3, 0.0f);
    for (size_t i = 0; i < trees.size(); ++i) {
        const cache::TreeRecord& tr = trees[i];
        if (tr.keyIndex != key || (tr.flags & cache::kTreeFlagMissed)) continue;
        glm::vec3 omega = glm::normalize(vec3(tr.x1World) - light.positionWorld);
        float pl = emissionDensity(light, omega);
        if (!(pl > 0.0f)) continue;
        glm::vec3 v =
            light.radiantIntensity(omega) / (static_cast<float>(keys[key].treesShot) * pl);
        w[3 * i] = v.x, w[3 * i + 1] = v.y, w[3 * i + 2] = v.z;
        ++f.timing.treesWeighted;
    }
    f.timing.visibility = since(t);
    t = Clock::now();
    f.direct = direct({light});
    f.timing.direct = since(t);
    f.indirect = combine(w, &f.timing);
    f.coverage.push_back(1.0);
    return f;
}

}  // namespace relume
