// Builds small glTF 2.0 assets in code: the bundled default scene, and the
// test scenes (good and deliberately broken ones). Writes one self-contained
// .gltf file with the binary buffer embedded as a base64 data URI, through
// tinygltf (a tinygltf::Model underneath).
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>
#include <nlohmann/json.hpp>

namespace tinygltf {
class Model;
}

namespace relume {

class GltfBuilder {
  public:
    GltfBuilder();
    ~GltfBuilder();
    GltfBuilder(const GltfBuilder& other);
    GltfBuilder& operator=(const GltfBuilder& other);
    GltfBuilder(GltfBuilder&&) noexcept;
    GltfBuilder& operator=(GltfBuilder&&) noexcept;

    int addMaterial(const std::string& name, const glm::vec3& baseColorLinear);
    // A triangle-list mesh (3 positions per triangle) with flat normals.
    int addMesh(const std::string& name, const std::vector<glm::vec3>& trianglePositions,
                int material, const std::vector<glm::vec2>& texcoords = {});
    int addNode(const std::string& name, int mesh = -1,
                const glm::vec3& translation = glm::vec3(0.0f),
                const glm::quat& rotation = glm::quat(1, 0, 0, 0),
                const glm::vec3& scale = glm::vec3(1.0f));
    void addChild(int parent, int child);
    void setNodeMatrix(int node, const glm::mat4& local);
    void addRootNode(int node);  // to the default scene
    // A perspective camera on `node` (looks along the node's −Z).
    void addCamera(int node, const std::string& name, float yfovRad, float aspect);
    // A KHR_lights_punctual light on `node`; intensity in candela (glTF units).
    void addPointLight(int node, const std::string& name, const glm::vec3& color,
                       float intensityCandela);
    void addSpotLight(int node, const std::string& name, const glm::vec3& color,
                      float intensityCandela, float innerConeRad, float outerConeRad);
    // An animation channel on `node`. path: "translation" (vec3 values),
    // "rotation" (vec4 xyzw) or "scale"; interpolation: LINEAR, STEP or
    // CUBICSPLINE (then three values per key: in-tangent, value, out-tangent).
    void addAnimation(const std::string& name, int node, const std::string& path,
                      const std::vector<float>& times, const std::vector<glm::vec4>& values,
                      const std::string& interpolation = "LINEAR");

    // Appends raw data as an accessor and returns its index (for tests).
    // type: "SCALAR", "VEC2", "VEC3", "VEC4", "MAT2", "MAT3" or "MAT4".
    int addAccessor(const void* data, size_t bytes, size_t count, int componentType,
                    const std::string& type);

    // The asset as JSON (buffer embedded), for edits the builder has no method
    // for: strips, textures, broken files in tests. The first call serialises
    // the model; from then on toString() and write() give this JSON as edited,
    // and the add*/set* methods throw std::logic_error (their changes would
    // not be in it).
    nlohmann::json& json();
    // The asset as text, buffer embedded.
    std::string toString() const;
    // Writes it; throws IoError.
    void write(const std::string& path) const;

  private:
    tinygltf::Model& model(const char* method);  // throws std::logic_error after json()

    std::unique_ptr<tinygltf::Model> model_;
    std::optional<nlohmann::json> json_;  // set by json(): the asset as edited
};

// A Cornell box with an animated point light: relume's bundled default scene.
// Room [0,2]³ (metres, Y up), open at z = 0 towards the camera; red wall at
// x = 2 (image left), green at x = 0; two blocks; a point light of `watts` W
// circling 0.55 m below the ceiling through `keys` LINEAR keys at 24 frames/s.
GltfBuilder defaultCornellScene(int keys = 24, float watts = 15.0f);

}  // namespace relume
