#include <xxhash.h>

#include "relume/scene/scene.h"

namespace relume {

uint64_t sceneHash(const Scene& scene, const Camera& camera) {
    XXH64_state_t* state = XXH64_createState();
    XXH64_reset(state, 0x72656c756d65ull);  // "relume"
    auto add = [&](const void* data, size_t bytes) { XXH64_update(state, data, bytes); };
    add(scene.positionsWorld.data(), scene.positionsWorld.size() * sizeof(glm::vec3));
    add(scene.materialOfTriangle.data(), scene.materialOfTriangle.size() * sizeof(uint32_t));
    add(scene.texcoords.data(), scene.texcoords.size() * sizeof(glm::vec2));
    for (const Material& m : scene.materials) {
        add(&m.baseColorFactor, sizeof m.baseColorFactor);
        add(&m.baseColorTexture, sizeof m.baseColorTexture);
    }
    for (const Texture& t : scene.textures) {
        add(&t.width, sizeof t.width);
        add(&t.height, sizeof t.height);
        add(t.texelsLinear.data(), t.texelsLinear.size() * sizeof(glm::vec3));
        int modes[3] = {static_cast<int>(t.wrapS), static_cast<int>(t.wrapT), t.nearest ? 1 : 0};
        add(modes, sizeof modes);
    }
    add(&camera.eyeWorld, sizeof camera.eyeWorld);
    add(&camera.worldFromCamera, sizeof camera.worldFromCamera);
    add(&camera.yfovRad, sizeof camera.yfovRad);
    uint64_t h = XXH64_digest(state);
    XXH64_freeState(state);
    return h;
}

}  // namespace relume
