// A scene built in a test (GltfBuilder), written and loaded back.
#pragma once

#include <string>

#include "relume/scene/error.h"
#include "relume/scene/gltf_writer.h"
#include "relume/scene/scene.h"
#include "test_support.h"

namespace relume::test {

// `b` written as DIR/NAME and loaded (SceneError as loadGltf).
inline Scene loadBuilt(const GltfBuilder& b, const TempDir& dir,
                       const std::string& name = "scene.gltf") {
    b.write(dir.file(name));
    return loadGltf(dir.file(name));
}

// The one-line SceneError loading `b` gives ("" when it loads).
inline std::string loadError(const GltfBuilder& b) {
    TempDir dir;
    try {
        loadBuilt(b, dir);
    } catch (const SceneError& e) {
        return e.what();
    }
    return "";
}

}  // namespace relume::test
