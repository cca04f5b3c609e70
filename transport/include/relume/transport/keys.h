// Choosing the keys a cache is built from (the Key itself belongs to the
// estimator: relume/estimator/key.h): along a light's animation, stratified
// over a box, or from a JSON list.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "relume/estimator/key.h"

namespace relume {

class SceneLight;

// One key per frame time of the light's animation.
std::vector<Key> keysFromAnimation(const SceneLight& light, const std::vector<double>& frameTimes,
                                   uint32_t treesPerKey);

// `count` keys evenly spaced in time from the light's first keyframe to its
// last (count = 1: the first): t_i = t0 + (t1 − t0)·i/(count − 1).
std::vector<Key> keysAlongAnimation(const SceneLight& light, size_t count, uint32_t treesPerKey);

// `count` isotropic keys stratified over the box [lo, hi]: a jittered grid of
// nx·ny·nz ≥ count cells with cell counts in proportion to the box's extents,
// the first `count` cells in a seeded random order. Such keys need no scene
// light: the player supplies the lights.
std::vector<Key> keysFromBox(const glm::vec3& lo, const glm::vec3& hi, uint32_t count,
                             uint64_t seed, uint32_t treesPerKey);

// Keys from a JSON file: {"keys": [{"pos": [x,y,z], "intensity": I (W/sr,
// default 1), "color": [r,g,b], "spot": [dx,dy,dz,innerDeg,outerDeg]}, ...]}.
// Throws FileError naming the file and the key.
std::vector<Key> keysFromJson(const std::string& path, uint32_t treesPerKey);

}  // namespace relume
