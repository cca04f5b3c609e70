// The player tests' cache: the bundled box scene with 6 animation keys × 24
// trees (144 trees), built into a temporary directory at a given size.
#pragma once

#include <cstdint>
#include <string>

#include "test_support.h"

namespace relume::test {

// Writes DIR/box.gltf and DIR/cache, the cache of the box scene at width ×
// height with `seed` (and `compensationRays` per G-buffer sample: 0, none);
// returns the cache's path, DIR/cache (DIR/compensated when compensationRays
// > 0). The bake is made once per test program, parameters and forced ISA
// (under the build tree, tests/box-caches) and copied; the cache records the
// scene at that shared bake's box.gltf. Safe from concurrent processes.
std::string buildBoxCache(const TempDir& dir, int width, int height, uint64_t seed,
                          uint32_t compensationRays = 0);

}  // namespace relume::test
