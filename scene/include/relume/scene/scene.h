// A static scene of Lambertian triangles, its cameras and its punctual
// lights (both possibly animated), loaded from glTF 2.0.
//
// Material model: every surface is Lambertian with albedo = baseColorFactor ×
// baseColorTexture (sRGB decoded, TEXCOORD_0), whatever the metallic and
// roughness factors say, and both sides of every triangle reflect. Albedo is
// clamped to at most kMaxAlbedo per channel. Shading uses geometric (flat)
// normals; vertex normals are ignored. Emissive materials are ignored: only
// punctual lights light a scene.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "relume/scene/animation.h"
#include "relume/scene/camera.h"
#include "relume/scene/light.h"
#include "relume/scene/texture.h"

namespace relume {

// The glTF default base colour is 1, and a closed room of albedo 1 has no
// finite solution (and no terminating random walk); relume clamps to this.
inline constexpr float kMaxAlbedo = 0.95f;

struct Material {
    std::string name;
    glm::vec3 baseColorFactor{1.0f};  // linear RGB
    int baseColorTexture = -1;        // index into Scene::textures, −1 for none
};

// A light of the scene with the animation of its node (identity when static).
struct SceneLight {
    PunctualLight atRest;          // type, colour, intensity, cones; pose at t = 0
    NodeChainAnimation animation;  // the light node's world transform over time
    // The light posed at time t (seconds): position = world origin of the
    // node, spot direction = world −Z of the node.
    PunctualLight at(double tSeconds) const;
    // Frame times: every key time of the node's animation when fps == 0,
    // otherwise the first key time + i / fps up to the last key time.
    // A static light has one frame at t = 0.
    std::vector<double> frameTimes(double fps = 0.0) const;
};

// A camera of the scene with the animation of its node (constant when static).
// A value type: copies share nothing; const members are thread-safe.
struct SceneCamera {
    // Name, pose and vertical field of view from the node's own transform
    // (its static TRS or matrix through its ancestors): Scene::cameras' entry,
    // the camera the programs use when they do not follow the animation.
    Camera atRest;
    NodeChainAnimation animation;  // the camera node's world transform over time
    // The camera posed at time t (seconds; outside the key range the first or
    // last key holds, as glTF clamps): eye = world origin of the node, axes =
    // the node's world X, Y, Z normalised (it looks along −Z), yfov = atRest's
    // (glTF core animates transforms, not camera properties). A static camera
    // gives atRest.
    Camera at(double tSeconds) const;
    bool animated() const { return animation.animated(); }
    // As SceneLight::frameTimes: every key time of the node chain's animation
    // when fps == 0, otherwise the first key time + i / fps up to the last
    // (seconds); a static camera has one frame at t = 0.
    std::vector<double> frameTimes(double fps = 0.0) const;
};

struct Bounds {
    glm::vec3 min{1e30f};
    glm::vec3 max{-1e30f};
    void extend(const glm::vec3& p) {
        min = glm::min(min, p);
        max = glm::max(max, p);
    }
    glm::vec3 extent() const { return max - min; }
    float diagonal() const { return glm::length(extent()); }
};

class Scene {
  public:
    std::string sourcePath;

    // Triangle soup in world space: triangle i has vertices 3i, 3i+1, 3i+2.
    std::vector<glm::vec3> positionsWorld;
    std::vector<glm::vec2> texcoords;          // TEXCOORD_0 per vertex, (0,0) when absent
    // The file's lightmap UVs (TEXCOORD_1) per vertex, as given (finite; glTF's
    // UV space: u right, v down): empty unless every primitive drawn has them
    // (a file with them on some primitives only is warned about, and they are
    // dropped). Not part of the scene's hash: screen caches do not use them.
    std::vector<glm::vec2> lightmapTexcoords;
    std::vector<uint32_t> materialOfTriangle;  // index into materials
    std::vector<Material> materials;
    std::vector<Texture> textures;
    std::vector<Camera> cameras;  // at rest (SceneCamera::atRest)
    // The animation of each camera's node chain: entry i animates cameras[i].
    // May be shorter than `cameras` (a Scene made in code): a camera without
    // an entry is static.
    std::vector<NodeChainAnimation> cameraAnimations;
    std::vector<SceneLight> lights;
    Bounds bounds;

    size_t triangleCount() const { return materialOfTriangle.size(); }

    // Lambertian albedo of triangle `tri` at barycentrics (b1, b2) (vertex 0
    // weight 1 − b1 − b2, Embree's u, v), clamped to kMaxAlbedo.
    glm::vec3 albedo(uint32_t tri, float b1, float b2) const;

    // The camera named `name` or, when empty, the first. Throws SceneError.
    const Camera& camera(const std::string& name = "") const;
    // Its index into `cameras` (the first of that name). Throws SceneError as camera().
    size_t cameraIndex(const std::string& name = "") const;
    // Camera `index` (< cameras.size(), else std::out_of_range) with its animation.
    SceneCamera sceneCamera(size_t index) const;
    // The camera named `name` (or, when empty, the first) posed at time t
    // (seconds): sceneCamera(cameraIndex(name)).at(t). Throws SceneError as camera().
    Camera cameraAt(const std::string& name, double tSeconds) const;
    // The light named `name` or, when empty, the only one. Throws SceneError
    // when absent or ambiguous (the message lists the names).
    const SceneLight& light(const std::string& name = "") const;
};

struct LoadOptions {
    // Replaces the albedo of every surface (textures included, with a warning).
    std::optional<glm::vec3> albedoOverride;
};

// Loads a .gltf or .glb file. Throws SceneError naming the file and the
// element for anything relume cannot use; warnings go to relume::log.
Scene loadGltf(const std::string& path, const LoadOptions& options = {});

// The same from a file's bytes (.gltf or .glb, told apart by the GLB magic):
// nameForErrors stands for the file in every SceneError, and relative URIs
// resolve against its directory.
Scene loadGltfFromMemory(const void* bytes, size_t size, const std::string& nameForErrors,
                         const LoadOptions& options = {});

}  // namespace relume

namespace relume {

// A 64-bit hash (XXH64) of what a cache depends on: every triangle's world
// positions and material, every material's factor and texels, and the camera
// (eye, axes, field of view) — not the file's bytes, so re-exporting the same
// scene keeps the hash. Images at `width`×`height` with the same camera and
// geometry can reuse a cache; anything else must not.
uint64_t sceneHash(const Scene& scene, const Camera& camera);

}  // namespace relume
