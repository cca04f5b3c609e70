// libFuzzer target over the glTF loader: the input is a .gltf (JSON) or .glb
// file's bytes, told apart by the GLB magic as the loader does. Every input
// must end in a Scene or a SceneError; any other exception, crash,
// out-of-bounds read, leak or undefined behaviour is a finding. Seed the corpus
// with tests/data/*.gltf and tests/data/bad-scenes/*.gltf.
//
// The file name lies in a directory that does not exist, so that relative
// URIs (external buffers and images) fail the same way on every machine.
#include <cstddef>
#include <cstdint>
#include <string>

#include "relume/core/log.h"
#include "relume/scene/error.h"
#include "relume/scene/scene.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
    relume::log::setSink([](relume::log::Level, const std::string&) {});  // warnings: not findings
    return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    try {
        relume::Scene scene =
            relume::loadGltfFromMemory(data, size, "/nonexistent-relume-fuzz/fuzz.gltf");
        // What the renderer asks of a scene next.
        if (!scene.cameras.empty()) (void)scene.camera();
        for (size_t c = 0; c < scene.cameras.size(); ++c) {
            const relume::SceneCamera camera = scene.sceneCamera(c);
            for (double t : camera.frameTimes()) (void)camera.at(t);
            (void)camera.frameTimes(24.0);  // as relume-player --fps 24 would
        }
        for (const auto& light : scene.lights) {
            for (double t : light.frameTimes()) (void)light.at(t);
            (void)light.frameTimes(24.0);  // as relume-reference --fps 24 would
        }
        for (uint32_t t = 0; t < scene.triangleCount(); ++t) (void)scene.albedo(t, 0.25f, 0.25f);
    } catch (const relume::SceneError&) {
    }
    return 0;
}
