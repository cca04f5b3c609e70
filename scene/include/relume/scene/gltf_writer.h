// Builds small glTF 2.0 assets in code: the bundled default scene, and the
// test scenes (good and deliberately broken ones). Writes one self-contained
// .gltf file with the binary buffer embedded as a base64 data URI.
#pragma once

#include <string>
#include <vector>

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>
#include <nlohmann/json.hpp>

namespace relume {

class GltfBuilder {
  public:
    GltfBuilder();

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
    int addAccessor(const void* data, size_t bytes, size_t count, int componentType,
                    const std::string& type);

    nlohmann::json& json() { return json_; }
    // The asset as text, buffer embedded.
    std::string toString() const;
    // Writes it; throws IoError.
    void write(const std::string& path) const;

  private:
    nlohmann::json json_;
    std::vector<unsigned char> buffer_;
};

// A Cornell box with an animated point light: relume's bundled default scene.
// Room [0,2]³ (metres, Y up), open at z = 0 towards the camera; red wall at
// x = 2 (image left), green at x = 0; two blocks; a point light of `watts` W
// circling 0.55 m below the ceiling through `keys` LINEAR keys at 24 frames/s.
GltfBuilder defaultCornellScene(int keys = 24, float watts = 15.0f);

}  // namespace relume
