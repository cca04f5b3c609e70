// Section 8 of relume-bench-player (tables.h): a walk-through on a surface
// cache, the camera moving every frame, against the same frame's rays traced
// bare through Embree in the same run (the machine's own limit).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <vector>

#include <fmt/format.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "relume/core/error.h"
#include "relume/core/stopwatch.h"
#include "relume/player/player.h"
#include "relume/player/surface_frames.h"
#include "relume/player/trajectory.h"
#include "relume/scene/ray_tracer.h"
#include "tables.h"

namespace relume::bench_player {
namespace {

// The camera rays of `camera` at pixel centres (S per pixel on a regular
// sub-grid), in packets of 16, a row per task, traced bare (coherent); and
// the shadow rays of their hits towards `lights`, packed the same way. Their
// seconds are returned through `cameraSeconds` and `shadowSeconds`.
void bareFrame(const RayTracer& tracer, const Camera& camera, int width, int height, int spp,
               const std::vector<PunctualLight>& lights, tbb::task_arena& arena,
               double& cameraSeconds, double& shadowSeconds, uint64_t& shadowRays) {
    const CameraRays rays(camera, width, height);
    std::vector<std::vector<HitPacket16>> rows(static_cast<size_t>(height));
    const int side = std::max(1, static_cast<int>(std::lround(std::sqrt(spp))));
    // The packets first (untimed), as the player fills them.
    for (int y = 0; y < height; ++y) {
        HitPacket16 p;
        int lanes = 0;
        for (int x = 0; x < width; ++x)
            for (int k = 0; k < spp; ++k) {
                const float ox = (static_cast<float>(k % side) + 0.5f) / static_cast<float>(side);
                const float oy =
                    (static_cast<float>(k / side % side) + 0.5f) / static_cast<float>(side);
                const glm::vec3 d =
                    rays.direction(static_cast<float>(x) + ox, static_cast<float>(y) + oy);
                if (lanes == 0) p.ray.reset();
                const glm::vec3& e = camera.eyeWorld;
                p.ray.set(lanes,
                          Ray{e.x, e.y, e.z, 0.0f, d.x, d.y, d.z, 0.0f, kInfinity, ~0u, 0u, 0u});
                if (++lanes == 16) rows[static_cast<size_t>(y)].push_back(p), lanes = 0;
            }
        if (lanes > 0) {
            for (int l = lanes; l < 16; ++l) p.ray.tnear[l] = kEmptyRayTnear, p.ray.tfar[l] = 0;
            rows[static_cast<size_t>(y)].push_back(p);
        }
    }
    alignas(64) int valid[16];
    std::fill(valid, valid + 16, -1);
    Stopwatch t;
    arena.execute([&] {
        tbb::parallel_for(size_t{0}, rows.size(), [&](size_t y) {
            for (HitPacket16& p : rows[y]) tracer.intersect16(valid, p, true);
        });
    });
    cameraSeconds = t.seconds();
    std::vector<std::vector<RayPacket16>> shadows(rows.size());
    shadowRays = 0;
    for (size_t y = 0; y < rows.size(); ++y) {
        RayPacket16 s;
        int lanes = 0;
        for (const HitPacket16& p : rows[y])
            for (int l = 0; l < 16; ++l) {
                if (p.ray.tnear[l] == kEmptyRayTnear || p.geomID[l] == HitPacket16::kNoHit16)
                    continue;
                const glm::vec3 d(p.ray.dirX[l], p.ray.dirY[l], p.ray.dirZ[l]);
                const glm::vec3 x =
                    glm::vec3(p.ray.orgX[l], p.ray.orgY[l], p.ray.orgZ[l]) + p.ray.tfar[l] * d;
                glm::vec3 n = glm::normalize(glm::vec3(p.ngX[l], p.ngY[l], p.ngZ[l]));
                if (glm::dot(n, d) > 0.0f) n = -n;
                for (const PunctualLight& light : lights) {
                    const glm::vec3 e = light.irradianceAt(x, n);
                    if (!(std::max({e.x, e.y, e.z}) > 0.0f)) continue;
                    if (lanes == 0) s.reset();
                    s.set(lanes, tracer.shadowRay(x, n, light.positionWorld));
                    ++shadowRays;
                    if (++lanes == 16) shadows[y].push_back(s), lanes = 0;
                }
            }
        if (lanes > 0) {
            for (int l = lanes; l < 16; ++l) s.tnear[l] = kEmptyRayTnear, s.tfar[l] = kEmptyRayTfar;
            shadows[y].push_back(s);
        }
    }
    t = Stopwatch();
    arena.execute([&] {
        tbb::parallel_for(size_t{0}, shadows.size(), [&](size_t y) {
            for (RayPacket16& p : shadows[y]) tracer.occluded16(valid, p, true);
        });
    });
    shadowSeconds = t.seconds();
}

}  // namespace

void walkTable(const std::vector<std::string>& specs, const std::string& trajectory, int width,
               int height, int spp, int threads) {
    const std::vector<std::vector<PunctualLight>> lights = loadTrajectoryFrames(trajectory);
    const std::vector<std::optional<Camera>> cameras =
        loadTrajectoryCameras(trajectory, lights.size());
    for (size_t f = 0; f < cameras.size(); ++f)
        if (!cameras[f])
            throw FileError(trajectory, fmt::format("frames[{}]", f),
                            "a walk needs a camera in every frame");
    std::printf(
        "## A walk-through on a surface cache (%d threads; %zu frames of %s at %dx%d, %d "
        "sample(s) per pixel; the camera moves every frame; the first frame, which combines, "
        "left out)\n\n"
        "| cache | camera samples by | camera pass | bare intersect16 | bare / camera pass | "
        "shadow rays | bare occluded16 | bare / shadow rays | frame | frames/s |\n"
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n",
        threads, cameras.size(), trajectory.c_str(), width, height, spp);
    tbb::task_arena arena(threads);
    for (const std::string& spec : specs) {
        const auto eq = std::find(spec.begin(), spec.end(), '=');
        if (eq == spec.end()) throw UsageError("--walk", "expected NAME=CACHE, got '" + spec + "'");
        const std::string name(spec.begin(), eq), dir(eq + 1, spec.end());
        PlayerOptions options;
        options.threads = threads;
        const CachePlayer player(dir, options);
        // The walk with the raster (what the player does for such a scene),
        // then with Embree's packets of 16 for the camera pass.
        for (const PrimaryVisibility visibility :
             {PrimaryVisibility::Raster, PrimaryVisibility::RayTracer}) {
            SurfaceFrames frames(player);
            double camera = 0, shadow = 0, frame = 0, bareCamera = 0, bareShadow = 0;
            uint64_t rays = 0;
            for (size_t f = 0; f < cameras.size(); ++f) {
                SurfaceView view;
                view.camera = *cameras[f];
                view.width = width, view.height = height, view.samplesPerPixel = spp;
                view.visibility = visibility;
                Stopwatch t;
                const Frame out = frames.render(lights[f], view);
                const double seconds = t.seconds();
                double c = 0, s = 0;
                uint64_t r = 0;
                bareFrame(player.tracer(), view.camera, width, height, spp, lights[f], arena, c, s,
                          r);
                if (f == 0) continue;  // the combine, and the cache's first read
                camera += out.timing.visibility, shadow += out.timing.direct, frame += seconds;
                bareCamera += c, bareShadow += s, rays += r;
            }
            const double n = static_cast<double>(std::max<size_t>(1, cameras.size() - 1));
            std::printf(
                "| %s | %s | %.1f ms | %.1f ms | %.0f %% | %.1f ms | %.1f ms (%.2f M rays) | "
                "%.0f %% | %.1f ms | %.1f |\n",
                name.c_str(), visibility == PrimaryVisibility::Raster ? "raster" : "Embree packets",
                1e3 * camera / n, 1e3 * bareCamera / n, 100.0 * bareCamera / camera,
                1e3 * shadow / n, 1e3 * bareShadow / n, 1e-6 * static_cast<double>(rays) / n,
                100.0 * bareShadow / shadow, 1e3 * frame / n, n / frame);
            std::fflush(stdout);
        }
    }
}

}  // namespace relume::bench_player
