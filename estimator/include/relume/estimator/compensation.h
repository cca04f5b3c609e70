// Bias compensation for the clamped geometry term (Kollig & Keller 2004,
// "Illumination in the presence of weak singularities"; docs/estimator.md,
// "Bias compensation").
//
// Gathering replaces G by min(G, G_max). What that removes at a receiver x is
//   L_c(x) = ∫_Ω (ρ_x/π) · L_o(y(ω) → x) · max(0, 1 − G_max / G(x, y)) · cosθ_x dω,
// with y(ω) the surface seen from x along ω and G(x, y) = cosθ_x cosθ_y / |x − y|².
// The weight is 0 beyond the clamp distance c = 1/√G_max (G ≤ 1/d² there), so
// L_c is estimated with short cosine-distributed rays from x of length c: a
// ray that meets y carries ρ_x · w(x, y) · L_o(y). L_o(y) is the radiance
// leaving y: its clamped VPL estimate, its direct light and its own L_c, which
// repeats the step from y (a chain, ended by a miss, w = 0 or Russian
// roulette). Every chain point y_j is a receiver with a throughput T_j:
//   pixel sample += T_j · (ρ_{y_j}/π) · E(y_j),
// E(y_j) the irradiance at y_j from the tree's VPLs (clamped: gathered with
// the tree images in relume-precompute, independent of the light) or from
// the playback lights (relume-player, next to the direct layer). Both sides
// build the same chains from the G-buffer and the build's seed, so the chain
// points need not be stored in the cache.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include <glm/glm.hpp>

namespace relume {

class Scene;
class RayTracer;

// One chain point: a receiver of the compensation.
struct CompensationPoint {
    glm::vec3 position{0.0f};    // y_j on the surface (m), not offset
    glm::vec3 normal{0.0f};      // unit, facing the chain's previous point
    glm::vec3 albedo{0.0f};      // ρ_{y_j}
    glm::vec3 throughput{0.0f};  // T_j (dimensionless, RGB), 1/rays included
};

// The chains of every G-buffer sample, in sample order: sample i's points are
// points[begin[i] .. begin[i + 1]).
struct Compensation {
    std::vector<uint32_t> begin;  // size samples + 1; empty when compensation is off
    std::vector<CompensationPoint> points;
    bool empty() const { return points.empty(); }
    uint32_t count(size_t sample) const { return begin[sample + 1] - begin[sample]; }
    const CompensationPoint* of(size_t sample) const { return points.data() + begin[sample]; }
};

// A G-buffer sample as the chains read it: position (m), unit normal facing
// the camera, albedo. Returns false where the sample missed the scene.
using SurfaceSampleAt =
    std::function<bool(size_t sample, glm::vec3& position, glm::vec3& normal, glm::vec3& albedo)>;

// The compensation weight w = max(0, 1 − G_max/G) for G = cosX · cosY / d².
double compensationWeight(double cosX, double cosY, double distance, double maxGeometryTerm);

// Appends the chains of one sample x (normal n facing the viewer, albedo ρ_x):
// `rays` chains, each of throughput 1/rays at its start. Deterministic in rng.
// `clampDistance` is c (m), > 0. Thread-safe (the tracer and scene are read only).
void appendCompensationChains(const Scene& scene, const RayTracer& tracer, const glm::vec3& x,
                              const glm::vec3& n, const glm::vec3& albedo, float clampDistance,
                              uint32_t rays, uint64_t seed, uint64_t stream,
                              std::vector<CompensationPoint>& out);

// The chains of `samples` G-buffer samples: sample i's random stream is i
// (seed `seed`), so relume-precompute and relume-player build the same points.
// Runs on the calling TBB arena. rays = 0 or clampDistance = 0: empty.
Compensation buildCompensation(const Scene& scene, const RayTracer& tracer, size_t samples,
                               const SurfaceSampleAt& sampleAt, float clampDistance, uint32_t rays,
                               uint64_t seed);

}  // namespace relume
