// Keys: the light placements a cache is built from (docs/estimator.md, "Symbols").
// Key k has position z_k, an emission profile that is also its direction-
// sampling density pl_k (isotropic, or a spot's cone), a peak radiant
// intensity, and the number n_k of trees shot from it.
#pragma once

#include <cstdint>

#include "relume/scene/light.h"

namespace relume {

struct Key {
    PunctualLight light;  // z_k, the spot axis and cones (pl_k), intensity (W/sr)
    uint32_t trees = 1;   // n_k: shots from this key (a shot that misses is still one)
    double timeSeconds = 0.0;
};

}  // namespace relume
