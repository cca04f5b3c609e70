#include "relume/transport/trees.h"

#include <atomic>
#include <cmath>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "relume/estimator/estimator.h"
#include "relume/scene/emission.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"

namespace relume {

uint64_t treeStream(uint32_t key, uint32_t indexInKey, bool dependent) {
    return dependent ? static_cast<uint64_t>(indexInKey)
                     : (static_cast<uint64_t>(key) << 32) | indexInKey;
}

glm::vec2 stratifiedEmissionSample(uint32_t j, uint32_t n, const glm::vec2& shift) {
    uint32_t bits = j;  // φ2(j): j's bits mirrored about the binary point
    bits = (bits << 16u) | (bits >> 16u);
    bits = ((bits & 0x00ff00ffu) << 8u) | ((bits & 0xff00ff00u) >> 8u);
    bits = ((bits & 0x0f0f0f0fu) << 4u) | ((bits & 0xf0f0f0f0u) >> 4u);
    bits = ((bits & 0x33333333u) << 2u) | ((bits & 0xccccccccu) >> 2u);
    bits = ((bits & 0x55555555u) << 1u) | ((bits & 0xaaaaaaaau) >> 1u);
    const double radical = static_cast<double>(bits) * 0x1p-32;
    const double a = static_cast<double>(j) / static_cast<double>(n) + static_cast<double>(shift.x);
    const double b = radical + static_cast<double>(shift.y);
    // In [0, 1): float rounding of a value just under 1 could give 1.
    auto wrap = [](double v) {
        const float f = static_cast<float>(v - std::floor(v));
        return f < 1.0f ? f : 0x1.fffffep-1f;
    };
    return {wrap(a), wrap(b)};
}

namespace {

struct SurfacePoint {
    glm::vec3 position, geometricNormal, orientedNormal, albedo;
};

bool traceToSurface(const Scene& scene, const RayTracer& tracer, const glm::vec3& origin,
                    const glm::vec3& dir, SurfacePoint& out) {
    Hit h = tracer.intersect(origin, dir);
    if (!h.found) return false;
    out.position = origin + h.t * dir;
    out.geometricNormal = h.geometricNormal;
    out.orientedNormal =
        glm::dot(h.geometricNormal, dir) < 0.0f ? h.geometricNormal : -h.geometricNormal;
    out.albedo = scene.albedo(h.triangle, h.b1, h.b2);
    return true;
}

// Shoots one tree into `vpls`; returns rays traced.
uint64_t shootTree(const Scene& scene, const RayTracer& tracer, const Key& key,
                   const ShootSettings& s, const glm::vec2* stratifiedShift, Rng& rng, Tree& tree,
                   std::vector<Vpl>& vpls) {
    uint64_t rays = 1;
    float u0 = rng.uniform(), u1 = rng.uniform(), u2 = rng.uniform();
    if (stratifiedShift) {
        // u1, u2 are still drawn above: the rest of the tree's stream is unchanged.
        const glm::vec2 u = stratifiedEmissionSample(tree.indexInKey, key.trees, *stratifiedShift);
        u1 = u.x, u2 = u.y;
    }
    tree.omega0 = sampleEmission(key.light, u0, u1, u2);
    SurfacePoint x1;
    if (!traceToSurface(scene, tracer, key.light.positionWorld, tree.omega0, x1)) return rays;
    tree.hit = true;
    tree.x1 = x1.position;
    tree.n1 = x1.orientedNormal;
    tree.rho1 = x1.albedo;
    vpls.push_back({x1.position, x1.orientedNormal, x1.albedo, glm::vec3(1.0f)});
    const glm::vec3 childFlux = x1.albedo / static_cast<float>(s.split);
    for (uint32_t child = 0; child < s.split; ++child) {
        SurfacePoint at = x1;
        glm::vec3 flux = childFlux;
        for (uint32_t vertex = 2; s.maxDepth == 0 || vertex <= s.maxDepth; ++vertex) {
            glm::vec3 dir = sampleCosineHemisphere(at.orientedNormal, rng.uniform(), rng.uniform());
            ++rays;
            SurfacePoint next;
            if (!traceToSurface(scene, tracer,
                                tracer.offsetAlong(at.position, at.geometricNormal, dir), dir,
                                next))
                break;
            vpls.push_back({next.position, next.orientedNormal, next.albedo, flux});
            float p = std::fmin(1.0f, maxComponent(next.albedo));
            if (!(p > 0.0f) || rng.uniform() >= p) break;
            flux *= next.albedo / p;
            at = next;
        }
    }
    return rays;
}

}  // namespace

Forest shootForest(const Scene& scene, const RayTracer& tracer, const std::vector<Key>& keys,
                   const ShootSettings& s) {
    Forest forest;
    for (uint32_t k = s.firstKey; k < keys.size(); ++k)
        for (uint32_t j = 0; j < keys[k].trees; ++j) {
            Tree t;
            t.key = k;
            t.indexInKey = j;
            forest.trees.push_back(t);
        }
    // Each tree writes its VPLs to its own vector; they are concatenated in
    // tree order afterwards, so the layout is independent of scheduling.
    std::vector<std::vector<Vpl>> perTree(forest.trees.size());
    // Each key's rotation of its stratified samples (one for all keys under
    // dependent sampling, which reuses the random numbers).
    std::vector<glm::vec2> shifts(keys.size());
    for (uint32_t k = 0; k < keys.size(); ++k) {
        Rng rng(s.seed ^ 0x7374726174ull, s.dependent ? 0 : k);  // "strat"
        const float a = rng.uniform();
        shifts[k] = glm::vec2(a, rng.uniform());
    }
    std::atomic<uint64_t> rays{0};
    tbb::task_arena arena(s.threads > 0 ? s.threads : tbb::this_task_arena::max_concurrency());
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, forest.trees.size(), 16),
                          [&](const tbb::blocked_range<size_t>& r) {
                              uint64_t local = 0;
                              for (size_t i = r.begin(); i < r.end(); ++i) {
                                  Tree& t = forest.trees[i];
                                  Rng rng(s.seed, treeStream(t.key, t.indexInKey, s.dependent));
                                  local += shootTree(scene, tracer, keys[t.key], s,
                                                     s.stratified ? &shifts[t.key] : nullptr, rng,
                                                     t, perTree[i]);
                              }
                              rays += local;
                          });
    });
    for (size_t i = 0; i < forest.trees.size(); ++i) {
        forest.trees[i].firstVpl = static_cast<uint32_t>(forest.vpls.size());
        forest.trees[i].vplCount = static_cast<uint32_t>(perTree[i].size());
        forest.vpls.insert(forest.vpls.end(), perTree[i].begin(), perTree[i].end());
    }
    forest.raysTraced = rays.load();
    return forest;
}

void computeDenominators(Forest& forest, const std::vector<Key>& keys, const RayTracer& tracer,
                         int threads) {
    const std::vector<TreeFirstHit> firstHits(forest.trees.begin(), forest.trees.end());
    std::vector<double> d;
    tbb::task_arena arena(threads > 0 ? threads : tbb::this_task_arena::max_concurrency());
    arena.execute([&] { d = estimator::denominators(firstHits, keys, tracer); });
    for (size_t i = 0; i < forest.trees.size(); ++i) forest.trees[i].denominator = d[i];
}

}  // namespace relume
