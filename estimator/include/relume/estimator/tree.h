// What the estimator needs of a tree (docs/estimator.md, "A tree"): the key
// that shot it, its first hit, and its mixture denominator D(s). The tree's
// VPLs and image are the precompute's business; the estimator never sees them.
#pragma once

#include <cstdint>

#include <glm/glm.hpp>

namespace relume {

struct TreeFirstHit {
    uint32_t key = 0;  // k, the key that shot the tree
    // False when the first ray left the scene: a tree without VPLs and without
    // an image, still one of the key's n_k shots.
    bool hit = false;
    glm::vec3 x1{0.0f};        // first-hit point x1, world space (m)
    glm::vec3 n1{0.0f};        // unit normal at x1, oriented towards the side the light came from
    glm::vec3 rho1{0.0f};      // albedo ρ1 at x1
    double denominator = 0.0;  // D(s) = Σ_k n_k pl_k(ω_{z_k→x1}) g_{z_k}(s), in 1/(sr·m²)
};

}  // namespace relume
