#include "box_cache.h"

#include <vector>

#include "relume/precompute/precompute.h"
#include "relume/scene/gltf_writer.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"

namespace relume::test {

std::string buildBoxCache(const TempDir& dir, int width, int height, uint64_t seed,
                          uint32_t compensationRays) {
    const std::string scenePath = dir.file("box.gltf");
    defaultCornellScene(6).write(scenePath);
    Scene scene = loadGltf(scenePath);
    std::vector<Key> keys = keysFromAnimation(scene.light(), scene.light().frameTimes(), 24);
    const std::string cacheDir = dir.file(compensationRays > 0 ? "compensated" : "cache");
    PrecomputeSettings s;
    s.width = width;
    s.height = height;
    s.seed = seed;
    s.quiet = true;
    s.syncToDisk = false;
    s.clampDistance = defaultClampDistance(scene);
    s.compensationRays = compensationRays;
    runPrecompute(scene, scene.camera(), keys, s, cacheDir, recordedSettings(s, keys, scenePath),
                  false);
    return cacheDir;
}

}  // namespace relume::test
