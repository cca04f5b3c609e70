// Light-path trees (docs/estimator.md, "A tree") and their mixture denominators.
//
// A tree from key k: ω0 ~ pl_k, first hit x1 (normal n1 oriented towards the
// light's side, albedo ρ1). At x1 the path splits into S children; each child
// samples a cosine-weighted direction about n1 and continues a random walk with
// Russian roulette (continue with p = min(1, max ρ), flux × ρ/p). VPLs store
// the flux arriving at their vertex: 1 at x1, ρ1/S at a child's x2, and
// (ρ1/S)·Π_{j=2..i−1} ρ_j/p_j at x_i. A shot that misses is still a tree (of
// no VPLs): n_k counts shots.
#pragma once

#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

#include "relume/estimator/build_settings.h"
#include "relume/estimator/key.h"
#include "relume/estimator/tree.h"

namespace relume {

class Scene;
class RayTracer;

// A virtual point light: it reflects `fluxArriving` off a Lambertian surface.
struct Vpl {
    glm::vec3 position;
    glm::vec3 normal;        // unit, oriented towards the side the light arrived from
    glm::vec3 albedo;        // ρ_v
    glm::vec3 fluxArriving;  // Φ_v (RGB), relative to a unit flux at x1
};

// A tree: its first hit and D(s) (what the estimator and the cache keep),
// and its VPLs (what gathering needs).
struct Tree : TreeFirstHit {
    uint32_t indexInKey = 0;
    glm::vec3 omega0{0.0f};  // the first direction, leaving the key
    uint32_t firstVpl = 0, vplCount = 0;
};

struct Forest {
    std::vector<Tree> trees;  // key-major: all trees of key 0, then key 1, ...
    // The cache's index of trees[0]: a forest that is part of the cache's
    // trees (an appended layer, a shard) gathers exactly as that part of one
    // build of all of them does.
    uint32_t firstTree = 0;
    std::vector<Vpl> vpls;
    uint64_t raysTraced = 0;
};

// Shooting reads the parameters' split, maxDepth, seed, dependent and
// stratified. Stratified emission: tree j of a key's n draws its direction
// from the 2D Hammersley point (j/n, φ2(j)) shifted by the key's own uniform
// random offset (Cranley–Patterson rotation; docs/estimator.md, "Stratified
// emission"). Every tree is still distributed as pl_k on its own, so the
// estimator is unchanged; the key's trees cover the sphere evenly.
struct ShootSettings : BuildParameters {
    int threads = 0;  // 0: all cores
    // Shoot only the trees of keys[firstKey..]: an appended layer's keys, whose
    // trees get the streams of their global key index, as in one build of all keys.
    uint32_t firstKey = 0;
};

// The random stream of tree `indexInKey` of key `key`: independent sampling
// gives every (key, tree) its own stream; dependent sampling gives tree j of
// every key the same stream (the paper's dependent sampling).
uint64_t treeStream(uint32_t key, uint32_t indexInKey, bool dependent);

// The emission sample (u1, u2) of tree j of n of a stratified key with the
// rotation `shift`: (frac(j/n + shift.x), frac(φ2(j) + shift.y)), φ2 the
// base-2 radical inverse.
glm::vec2 stratifiedEmissionSample(uint32_t j, uint32_t n, const glm::vec2& shift);

// Shoots every tree of keys[settings.firstKey..] (Tree::key: the index in
// `keys`); the result does not depend on the thread count.
Forest shootForest(const Scene& scene, const RayTracer& tracer, const std::vector<Key>& keys,
                   const ShootSettings& settings);

// Fills Tree::denominator for every tree with estimator::denominators (one
// visibility ray per (tree, key), accumulated in double) on `threads` threads.
void computeDenominators(Forest& forest, const std::vector<Key>& keys, const RayTracer& tracer,
                         int threads = 0);

}  // namespace relume
