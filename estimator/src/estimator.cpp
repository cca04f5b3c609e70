#include "relume/estimator/estimator.h"

#include <cmath>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "relume/scene/emission.h"
#include "relume/scene/ray_tracer.h"

namespace relume::estimator {

glm::vec3 directionFromLight(const glm::vec3& z, const glm::vec3& x) {
    // In double, so that a spot's steep falloff sees the exact direction.
    const glm::dvec3 d = glm::dvec3(x) - glm::dvec3(z);
    const double length = glm::length(d);
    return length > 0.0 ? glm::vec3(d / length) : glm::vec3(0.0f);
}

double firstSegmentGeometry(const glm::vec3& x, const glm::vec3& n, const glm::vec3& z) {
    const glm::dvec3 d = glm::dvec3(z) - glm::dvec3(x);
    const double d2 = glm::dot(d, d);
    if (!(d2 > 0.0)) return 0.0;
    const double cosTheta = glm::dot(glm::dvec3(n), d) / std::sqrt(d2);
    return cosTheta > 0.0 ? cosTheta / d2 : 0.0;
}

double keyTerm(const Key& key, const glm::vec3& x, const glm::vec3& n) {
    const double g = firstSegmentGeometry(x, n, key.light.positionWorld);
    if (!(g > 0.0) || key.trees == 0) return 0.0;
    const double pl = emissionDensity(key.light, directionFromLight(key.light.positionWorld, x));
    return static_cast<double>(key.trees) * pl * g;
}

glm::dvec3 lightTerm(const PunctualLight& light, const glm::vec3& x, const glm::vec3& n) {
    const double g = firstSegmentGeometry(x, n, light.positionWorld);
    if (!(g > 0.0)) return glm::dvec3(0.0);
    return glm::dvec3(light.radiantIntensity(directionFromLight(light.positionWorld, x))) * g;
}

namespace {

// Σ_k terms[k] over the keys that see x1: one stream of visibility rays.
// `rays` and `terms` are scratch, reused across trees.
double visibleSum(const TreeFirstHit& tree, const std::vector<Key>& keys, const RayTracer& tracer,
                  std::vector<Ray>& rays, std::vector<double>& terms) {
    rays.clear();
    terms.clear();
    for (const Key& key : keys) {
        const double term = keyTerm(key, tree.x1, tree.n1);
        if (!(term > 0.0)) continue;
        rays.push_back(tracer.shadowRay(tree.x1, tree.n1, key.light.positionWorld));
        terms.push_back(term);
    }
    if (rays.empty()) return 0.0;
    tracer.occludedStream(rays.data(), rays.size(), true);
    double sum = 0.0;
    for (size_t k = 0; k < rays.size(); ++k)
        if (rays[k].tfar >= 0.0f) sum += terms[k];
    return sum;
}

}  // namespace

void visibleKeyTerms(const TreeFirstHit& tree, const std::vector<Key>& keys,
                     const RayTracer& tracer, std::vector<double>& terms) {
    terms.assign(keys.size(), 0.0);
    if (!tree.hit) return;
    std::vector<Ray> rays;
    std::vector<size_t> rayKey;
    for (size_t k = 0; k < keys.size(); ++k) {
        const double term = keyTerm(keys[k], tree.x1, tree.n1);
        if (!(term > 0.0)) continue;
        rays.push_back(tracer.shadowRay(tree.x1, tree.n1, keys[k].light.positionWorld));
        rayKey.push_back(k);
    }
    if (rays.empty()) return;
    tracer.occludedStream(rays.data(), rays.size(), true);
    for (size_t r = 0; r < rays.size(); ++r)
        if (rays[r].tfar >= 0.0f) terms[rayKey[r]] = keyTerm(keys[rayKey[r]], tree.x1, tree.n1);
}

double denominator(const TreeFirstHit& tree, const std::vector<Key>& keys,
                   const RayTracer& tracer) {
    if (!tree.hit) return 0.0;
    std::vector<Ray> rays;
    std::vector<double> terms;
    return visibleSum(tree, keys, tracer, rays, terms);
}

std::vector<double> denominators(const std::vector<TreeFirstHit>& trees,
                                 const std::vector<Key>& keys, const RayTracer& tracer) {
    std::vector<double> d(trees.size(), 0.0);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, trees.size(), 4),
                      [&](const tbb::blocked_range<size_t>& r) {
                          std::vector<Ray> rays;
                          std::vector<double> terms;
                          for (size_t i = r.begin(); i < r.end(); ++i)
                              if (trees[i].hit)
                                  d[i] = visibleSum(trees[i], keys, tracer, rays, terms);
                      });
    return d;
}

void addKeysToDenominators(std::vector<TreeFirstHit>& trees, const std::vector<Key>& addedKeys,
                           const RayTracer& tracer) {
    std::vector<double> added = denominators(trees, addedKeys, tracer);
    for (size_t i = 0; i < trees.size(); ++i) trees[i].denominator += added[i];
}

bool covered(const glm::vec3& x, const glm::vec3& n, const std::vector<Key>& keys,
             const RayTracer& tracer) {
    for (const Key& key : keys)
        if (keyTerm(key, x, n) > 0.0 && tracer.visible(x, n, key.light.positionWorld)) return true;
    return false;
}

std::vector<float> balanceWeights(const std::vector<TreeFirstHit>& trees,
                                  const std::vector<PunctualLight>& lights,
                                  const RayTracer& tracer) {
    std::vector<float> w(trees.size() * 3, 0.0f);
    tbb::parallel_for(
        tbb::blocked_range<size_t>(0, trees.size(), 256), [&](const tbb::blocked_range<size_t>& r) {
            std::vector<Ray> rays;
            std::vector<size_t> rayTree;            // the tree of each ray
            std::vector<glm::dvec3> rayValue;       // I_l g / D of each ray, awaiting V
            std::vector<glm::dvec3> sum(r.size());  // Σ_l over visible lights
            for (const PunctualLight& light : lights) {
                rays.clear();
                rayTree.clear();
                rayValue.clear();
                for (size_t i = r.begin(); i < r.end(); ++i) {
                    const TreeFirstHit& t = trees[i];
                    if (!t.hit || !(t.denominator > 0.0)) continue;
                    const glm::dvec3 numerator = lightTerm(light, t.x1, t.n1);
                    if (!(numerator.x > 0.0 || numerator.y > 0.0 || numerator.z > 0.0)) continue;
                    rays.push_back(tracer.shadowRay(t.x1, t.n1, light.positionWorld));
                    rayTree.push_back(i - r.begin());
                    rayValue.push_back(numerator / t.denominator);
                }
                if (rays.empty()) continue;
                tracer.occludedStream(rays.data(), rays.size(), false);
                for (size_t k = 0; k < rays.size(); ++k)
                    if (rays[k].tfar >= 0.0f) sum[rayTree[k]] += rayValue[k];
            }
            for (size_t i = r.begin(); i < r.end(); ++i)
                for (int c = 0; c < 3; ++c)
                    w[3 * i + static_cast<size_t>(c)] = static_cast<float>(sum[i - r.begin()][c]);
        });
    return w;
}

glm::dvec3 noReuseWeight(const TreeFirstHit& tree, uint32_t keyIndex, const Key& key) {
    if (tree.key != keyIndex || !tree.hit || key.trees == 0) return glm::dvec3(0.0);
    const glm::vec3 omega = directionFromLight(key.light.positionWorld, tree.x1);
    const double pl = emissionDensity(key.light, omega);
    if (!(pl > 0.0)) return glm::dvec3(0.0);
    return glm::dvec3(key.light.radiantIntensity(omega)) / (static_cast<double>(key.trees) * pl);
}

}  // namespace relume::estimator
