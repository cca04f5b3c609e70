#include "relume/tools/reference.h"
#include "relume/core/stopwatch.h"

#include <algorithm>
#include <atomic>
#include <numeric>

#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "relume/core/progress.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"

namespace relume {
namespace {

// Next-event estimate from surface point x (oriented normal n, albedo ρ) to the
// light: I · V · cosθ / d² · ρ/π.
glm::vec3 lightContribution(const RayTracer& tracer, const PunctualLight& light, const glm::vec3& x,
                            const glm::vec3& nOriented, const glm::vec3& geometricNormal,
                            const glm::vec3& albedo, uint64_t& rays) {
    glm::vec3 irradiance = light.irradianceAt(x, nOriented);
    if (maxComponent(irradiance) <= 0.0f) return glm::vec3(0.0f);
    ++rays;
    if (!tracer.visible(x, geometricNormal, light.positionWorld)) return glm::vec3(0.0f);
    return irradiance * albedo * kInvPi;
}

struct PathResult {
    glm::vec3 direct{0.0f}, indirect{0.0f};
};

PathResult tracePath(const Scene& scene, const RayTracer& tracer, const PunctualLight& light,
                     glm::vec3 origin, glm::vec3 dir, Rng& rng, uint64_t& rays) {
    PathResult result;
    glm::vec3 beta(1.0f);
    for (int depth = 0;; ++depth) {
        ++rays;
        Hit hit = tracer.intersect(origin, dir);
        if (!hit.found) break;
        glm::vec3 x = origin + hit.t * dir;
        glm::vec3 ng = hit.geometricNormal;
        glm::vec3 n = glm::dot(ng, dir) < 0.0f ? ng : -ng;  // faces the arriving ray
        glm::vec3 albedo = scene.albedo(hit.triangle, hit.b1, hit.b2);
        glm::vec3 l = beta * lightContribution(tracer, light, x, n, ng, albedo, rays);
        (depth == 0 ? result.direct : result.indirect) += l;
        // Bounce: cosine-weighted, so the estimator weight is exactly ρ.
        beta *= albedo;
        float p = std::min(1.0f, maxComponent(beta));
        if (!(p > 0.0f) || rng.uniform() >= p) break;
        beta /= p;
        dir = sampleCosineHemisphere(n, rng.uniform(), rng.uniform());
        origin = tracer.offsetAlong(x, ng, dir);
    }
    return result;
}

}  // namespace

ReferenceImage renderReference(const Scene& scene, const RayTracer& tracer, const Camera& camera,
                               const PunctualLight& light, const ReferenceSettings& s) {
    ReferenceImage out;
    out.direct = ImageRGB(s.width, s.height);
    out.indirect = ImageRGB(s.width, s.height);
    out.combined = ImageRGB(s.width, s.height);
    const Stopwatch start;
    std::atomic<uint64_t> totalRays{0};
    const auto spp = static_cast<uint32_t>(s.samplesPerPixel);
    const float invSpp = 1.0f / static_cast<float>(spp);

    Progress progress("reference", static_cast<uint64_t>(s.height), "rows", s.quiet);
    int threads = s.threads > 0 ? s.threads : tbb::this_task_arena::max_concurrency();
    tbb::task_arena arena(threads);
    arena.execute([&] {
        tbb::parallel_for(
            tbb::blocked_range<int>(0, s.height, 1), [&](const tbb::blocked_range<int>& rows) {
                uint64_t rays = 0;
                std::vector<uint32_t> permutation(spp);
                for (int y = rows.begin(); y < rows.end(); ++y) {
                    for (int x = 0; x < s.width; ++x) {
                        const uint64_t pixel =
                            static_cast<uint64_t>(y) * static_cast<uint64_t>(s.width) +
                            static_cast<uint64_t>(x);
                        Rng rng(s.seed, pixel);
                        // Random permutation for the N-rooks strata (Fisher–Yates).
                        std::iota(permutation.begin(), permutation.end(), 0u);
                        for (uint32_t i = spp; i > 1; --i)
                            std::swap(permutation[i - 1], permutation[rng.below(i)]);
                        glm::vec3 direct(0.0f), indirect(0.0f);
                        for (uint32_t k = 0; k < spp; ++k) {
                            glm::vec2 offset = stratifiedSample2D(k, permutation[k], spp,
                                                                  rng.uniform(), rng.uniform());
                            glm::vec3 dir = camera.rayDirection(static_cast<float>(x) + offset.x,
                                                                static_cast<float>(y) + offset.y,
                                                                s.width, s.height);
                            PathResult r =
                                tracePath(scene, tracer, light, camera.eyeWorld, dir, rng, rays);
                            direct += r.direct;
                            indirect += r.indirect;
                        }
                        out.direct.at(x, y) = direct * invSpp;
                        out.indirect.at(x, y) = indirect * invSpp;
                        out.combined.at(x, y) = (direct + indirect) * invSpp;
                    }
                    progress.advance();
                }
                totalRays += rays;
            });
    });
    progress.finish();
    out.cameraRays = static_cast<uint64_t>(s.width) * static_cast<uint64_t>(s.height) * spp;
    out.raysTraced = totalRays.load();
    out.seconds = start.seconds();
    return out;
}

}  // namespace relume
