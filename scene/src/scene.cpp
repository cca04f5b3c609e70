// Scene's own members: a light or a camera posed at a time, their frame
// times, the albedo at a point of a triangle, and cameras and lights by name.
#include "relume/scene/scene.h"

#include <cmath>

#include <glm/gtc/matrix_transform.hpp>

#include "gltf_text.h"
#include "relume/scene/error.h"

namespace relume {

using detail::clip;

PunctualLight SceneLight::at(double tSeconds) const {
    PunctualLight p = atRest;
    glm::mat4 world = animation.worldFromLocalAt(tSeconds);
    p.positionWorld = glm::vec3(world[3]);
    glm::vec3 minusZ = -glm::vec3(world[2]);
    if (glm::length(minusZ) > 0.0f) p.directionWorld = glm::normalize(minusZ);
    return p;
}

namespace {

// A node chain's frame times (SceneLight::frameTimes, SceneCamera::frameTimes).
std::vector<double> chainFrameTimes(const NodeChainAnimation& animation, double fps) {
    std::vector<double> keys = animation.keyTimesSeconds();
    if (keys.empty()) return {0.0};
    if (fps <= 0.0) return keys;
    std::vector<double> times;
    double t0 = keys.front(), t1 = keys.back();
    // Key times are float in glTF: allow a thousandth of a frame of rounding.
    auto count = static_cast<size_t>(std::floor((t1 - t0) * fps + 1e-3)) + 1;
    for (size_t i = 0; i < count; ++i) times.push_back(t0 + static_cast<double>(i) / fps);
    return times;
}

}  // namespace

std::vector<double> SceneLight::frameTimes(double fps) const {
    return chainFrameTimes(animation, fps);
}

Camera SceneCamera::at(double tSeconds) const {
    if (!animation.animated()) return atRest;
    Camera c = atRest;
    const glm::mat4 world = animation.worldFromLocalAt(tSeconds);
    c.eyeWorld = glm::vec3(world[3]);
    // As the loader poses a camera at rest: the node's axes, each normalised
    // (a zero axis stays zero: the loader refuses it at the keys, and the
    // player checks every frame's camera).
    for (int i = 0; i < 3; ++i) {
        const glm::vec3 axis(world[i]);
        const float length = glm::length(axis);
        c.worldFromCamera[i] = length > 0.0f ? axis / length : glm::vec3(0.0f);
    }
    return c;
}

std::vector<double> SceneCamera::frameTimes(double fps) const {
    return chainFrameTimes(animation, fps);
}

glm::vec3 Scene::albedo(uint32_t tri, float b1, float b2) const {
    const Material& m = materials[materialOfTriangle[tri]];
    glm::vec3 a = m.baseColorFactor;
    if (m.baseColorTexture >= 0) {
        const glm::vec2* uv = &texcoords[3 * static_cast<size_t>(tri)];
        glm::vec2 st = (1.0f - b1 - b2) * uv[0] + b1 * uv[1] + b2 * uv[2];
        a *= textures[static_cast<size_t>(m.baseColorTexture)].sample(st);
    }
    return glm::min(a, glm::vec3(kMaxAlbedo));
}

const Camera& Scene::camera(const std::string& name) const {
    return cameras[cameraIndex(name)];
}

size_t Scene::cameraIndex(const std::string& name) const {
    if (cameras.empty())
        throw SceneError(sourcePath, "cameras",
                         "the scene has no perspective camera; give one with --camera \"eye=x,y,z "
                         "target=x,y,z fov=DEG\"");
    if (name.empty()) return 0;
    for (size_t i = 0; i < cameras.size(); ++i)
        if (cameras[i].name == name) return i;
    std::string names;
    for (const auto& c : cameras) names += (names.empty() ? "'" : ", '") + clip(c.name) + "'";
    throw SceneError(sourcePath, "cameras",
                     "no camera named '" + name + "' (the scene has " + names + ")");
}

SceneCamera Scene::sceneCamera(size_t index) const {
    SceneCamera c;
    c.atRest = cameras.at(index);
    if (index < cameraAnimations.size()) c.animation = cameraAnimations[index];
    return c;
}

Camera Scene::cameraAt(const std::string& name, double tSeconds) const {
    return sceneCamera(cameraIndex(name)).at(tSeconds);
}

const SceneLight& Scene::light(const std::string& name) const {
    if (lights.empty())
        throw SceneError(sourcePath, "KHR_lights_punctual",
                         "the scene has no point or spot light; give one with --light \"pos=x,y,z "
                         "[intensity=W/sr]\"");
    std::string names;
    for (const auto& l : lights) names += (names.empty() ? "'" : ", '") + clip(l.atRest.name) + "'";
    if (name.empty()) {
        if (lights.size() == 1) return lights.front();
        throw SceneError(sourcePath, "KHR_lights_punctual",
                         "the scene has " + std::to_string(lights.size()) + " lights (" + names +
                             "); choose one by name with --light NAME");
    }
    for (const auto& l : lights)
        if (l.atRest.name == name) return l;
    throw SceneError(sourcePath, "KHR_lights_punctual",
                     "no light named '" + name + "' (the scene has " + names + ")");
}

}  // namespace relume
