#include "relume/estimator/compensation.h"

#include <algorithm>
#include <cmath>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "relume/scene/ray_tracer.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"

namespace relume {
namespace {

// A chain rarely passes 3 points (each needs another surface within c, and
// Russian roulette ends it); the cap only guards against degenerate scenes.
constexpr int kMaxChainPoints = 64;
// Separates the chains' random streams from the G-buffer's (same seed, same sample index).
constexpr uint64_t kCompensationSalt = 0x636f6d70656e73ull;  // "compens"

}  // namespace

double compensationWeight(double cosX, double cosY, double distance, double maxGeometryTerm) {
    if (!(cosX > 0.0 && cosY > 0.0 && distance > 0.0)) return 0.0;
    const double g = cosX * cosY / (distance * distance);
    return g > maxGeometryTerm ? 1.0 - maxGeometryTerm / g : 0.0;
}

void appendCompensationChains(const Scene& scene, const RayTracer& tracer, const glm::vec3& x,
                              const glm::vec3& n, const glm::vec3& albedo, float clampDistance,
                              uint32_t rays, uint64_t seed, uint64_t stream,
                              std::vector<CompensationPoint>& out) {
    // The gather's own G_max, rounded to float the same way, so that
    // min(G, G_max) + G · w = G exactly where both apply.
    const double maxG = static_cast<double>(1.0f / (clampDistance * clampDistance));
    Rng rng(seed, stream);
    for (uint32_t r = 0; r < rays; ++r) {
        glm::vec3 at = x, normal = n, rho = albedo;
        // T_{j+1} = carry · ρ_{y_j} · w_{j+1}; carry = T_j / p_j after roulette.
        glm::vec3 carry(1.0f / static_cast<float>(rays));
        for (int j = 0; j < kMaxChainPoints; ++j) {
            const glm::vec3 dir = sampleCosineHemisphere(normal, rng.uniform(), rng.uniform());
            const glm::vec3 origin = at + tracer.epsilon() * normal;
            const Hit h = tracer.intersect(origin, dir, clampDistance);
            if (!h.found) break;
            const glm::vec3 ny =
                glm::dot(h.geometricNormal, dir) < 0.0f ? h.geometricNormal : -h.geometricNormal;
            const double w = compensationWeight(static_cast<double>(glm::dot(normal, dir)),
                                                -static_cast<double>(glm::dot(ny, dir)),
                                                static_cast<double>(h.t), maxG);
            if (!(w > 0.0)) break;
            CompensationPoint p;
            p.position = origin + h.t * dir;
            p.normal = ny;
            p.albedo = scene.albedo(h.triangle, h.b1, h.b2);
            p.throughput = carry * rho * static_cast<float>(w);
            out.push_back(p);
            const float q = std::fmin(1.0f, maxComponent(p.albedo));
            if (!(q > 0.0f) || rng.uniform() >= q) break;
            carry = p.throughput / q;
            at = p.position, normal = p.normal, rho = p.albedo;
        }
    }
}

Compensation buildCompensation(const Scene& scene, const RayTracer& tracer, size_t samples,
                               const SurfaceSampleAt& sampleAt, float clampDistance, uint32_t rays,
                               uint64_t seed) {
    Compensation c;
    if (rays == 0 || !(clampDistance > 0.0f)) return c;
    // Chunks of samples in parallel, each into its own list; joined in order.
    constexpr size_t kChunk = 4096;
    const size_t chunks = (samples + kChunk - 1) / kChunk;
    std::vector<std::vector<CompensationPoint>> points(chunks);
    std::vector<uint32_t> counts(samples, 0);
    tbb::parallel_for(
        tbb::blocked_range<size_t>(0, chunks), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t chunk = r.begin(); chunk < r.end(); ++chunk) {
                const size_t end = std::min(samples, (chunk + 1) * kChunk);
                for (size_t i = chunk * kChunk; i < end; ++i) {
                    glm::vec3 p, n, a;
                    if (!sampleAt(i, p, n, a)) continue;
                    const size_t before = points[chunk].size();
                    appendCompensationChains(scene, tracer, p, n, a, clampDistance, rays,
                                             seed ^ kCompensationSalt, i, points[chunk]);
                    counts[i] = static_cast<uint32_t>(points[chunk].size() - before);
                }
            }
        });
    c.begin.resize(samples + 1);
    c.begin[0] = 0;
    for (size_t i = 0; i < samples; ++i) c.begin[i + 1] = c.begin[i] + counts[i];
    c.points.reserve(c.begin[samples]);
    for (auto& list : points) c.points.insert(c.points.end(), list.begin(), list.end());
    return c;
}

}  // namespace relume
