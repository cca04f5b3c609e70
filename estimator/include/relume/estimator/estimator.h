// The reuse estimator, in one place (docs/estimator.md gives every formula,
// its units and the argument for unbiasedness; each function below names the
// line it implements).
//
//   g_z(s) = V(z, x1) · max(0, n1·ω_{x1→z}) / |x1 − z|²                 (1/m²)
//   D(s)   = Σ_k n_k · pl_k(ω_{z_k→x1}) · g_{z_k}(s)                      (1/(sr·m²))
//   W(s)   = Σ_l I_l(ω_{z_l→x1}) · g_{z_l}(s) / D(s)                      (W/sr · sr = W, RGB)
//   L(x)   = Σ_l direct_l(x) + Σ_s W(s) · I_s(x)
//
// One direction convention everywhere: ω_{z→x1} = (x1 − z)/|x1 − z| is the
// direction leaving the light (or key) at z towards the first hit, computed
// from x1 itself, never from a ray's offset origin. One visibility ray for
// V(z, x1): RayTracer::shadowRay(x1, n1, z), leaving x1 on the n1 side.
// All sums are in double precision; weights are rounded to float once.
//
// Thread safety: every function is const on its inputs and may run
// concurrently. The functions over all trees use tbb::parallel_for in the
// caller's task arena (wrap the call in arena.execute to bound the threads).
#pragma once

#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

#include "relume/estimator/key.h"
#include "relume/estimator/tree.h"
#include "relume/scene/light.h"

namespace relume {

class RayTracer;

namespace estimator {

// ω_{z→x}: the unit direction leaving a light at z towards x (zero when x = z).
glm::vec3 directionFromLight(const glm::vec3& z, const glm::vec3& x);

// g_z without visibility, max(0, n·ω_{x→z}) / |x − z|², in 1/m² (double).
// Zero behind n and at z itself.
double firstSegmentGeometry(const glm::vec3& x, const glm::vec3& n, const glm::vec3& z);

// Key k's term of D at the surface point (x, n) without visibility:
// n_k · pl_k(ω_{z_k→x}) · max(0, n·ω_{x→z_k}) / |x − z_k|², in 1/(sr·m²).
double keyTerm(const Key& key, const glm::vec3& x, const glm::vec3& n);

// Light l's numerator of W at (x, n) without visibility:
// I_l(ω_{z_l→x}) · max(0, n·ω_{x→z_l}) / |x − z_l|², i.e. the irradiance in
// W/m² (RGB) that the light would give x if nothing blocked it.
glm::dvec3 lightTerm(const PunctualLight& light, const glm::vec3& x, const glm::vec3& n);

// D(s) of one tree for `keys`: one visibility ray per key with a positive
// term, traced as one stream. Zero for a tree that missed the scene.
double denominator(const TreeFirstHit& tree, const std::vector<Key>& keys, const RayTracer& tracer);

// Each key's term of D(s) with visibility, in key order: terms[k] =
// n_k pl_k g_k(s) when key k sees x1 (one visibility ray per key with a
// positive term, traced as one stream, as denominator() does), else 0. Their
// sum in key order is denominator()'s, bit for bit: a sliding window's D is
// such a sum over the keys in the window. `terms` is resized; a tree that
// missed the scene gets zeros.
void visibleKeyTerms(const TreeFirstHit& tree, const std::vector<Key>& keys,
                     const RayTracer& tracer, std::vector<double>& terms);

// D(s) of every tree for `keys`, in tree order: what the precompute stores,
// and what a grown key set (more keys, merged shards) needs recomputed.
std::vector<double> denominators(const std::vector<TreeFirstHit>& trees,
                                 const std::vector<Key>& keys, const RayTracer& tracer);

// Grows every tree's D by the terms of `addedKeys` (D_new = D_old + Σ_{k
// added} n_k pl_k g_k): equal to denominators() over the union up to the
// order of the double sums. `trees[i].denominator` is updated in place.
void addKeysToDenominators(std::vector<TreeFirstHit>& trees, const std::vector<Key>& addedKeys,
                           const RayTracer& tracer);

// Whether the estimator covers a surface point (x, n): D > 0 there, i.e. some
// key shoots towards x with positive density and sees it from the n side.
// Stops at the first such key.
bool covered(const glm::vec3& x, const glm::vec3& n, const std::vector<Key>& keys,
             const RayTracer& tracer);

// The balance-heuristic weights W(s) of every tree for the playback lights,
// RGB interleaved (3 floats per tree, in tree order): one visibility ray per
// (tree, light) with a positive term, summed over lights in double. Trees
// with D = 0 (missed, or not seen from any key) get 0.
std::vector<float> balanceWeights(const std::vector<TreeFirstHit>& trees,
                                  const std::vector<PunctualLight>& lights,
                                  const RayTracer& tracer);

// The paper's no-reuse weight of a tree of key f played at that key:
// W(s) = I_f(ω_{z_f→x1}) / (n_f · pl_f(ω_{z_f→x1})) (RGB, W). Zero for a tree
// of another key, a missed tree, or where pl_f = 0.
glm::dvec3 noReuseWeight(const TreeFirstHit& tree, uint32_t keyIndex, const Key& key);

}  // namespace estimator
}  // namespace relume
