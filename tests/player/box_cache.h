// The player tests' cache: the bundled box scene with 6 animation keys × 24
// trees (144 trees), built into a temporary directory at a given size.
#pragma once

#include <cstdint>
#include <string>

#include "test_support.h"

namespace relume::test {

// Writes DIR/box.gltf and builds DIR/cache from it at width × height with
// `seed`; returns the cache's path.
std::string buildBoxCache(const TempDir& dir, int width, int height, uint64_t seed);

}  // namespace relume::test
