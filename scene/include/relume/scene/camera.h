// A pinhole camera: the scene camera (glTF perspective) or one given on the
// command line. Image coordinates: x to the right, y down, pixel (0,0) at the
// top left; a pixel covers [x, x+1) × [y, y+1).
#pragma once

#include <cmath>
#include <cstddef>
#include <string>

#include <glm/glm.hpp>

#include "relume/core/simd.h"

namespace relume {

struct Camera {
    std::string name;
    glm::vec3 eyeWorld{0.0f};
    // Columns: the camera's right (+X), up (+Y) and backward (+Z) axes in world
    // space; the camera looks along −Z, as in glTF.
    glm::mat3 worldFromCamera{1.0f};
    float yfovRad = 0.7f;  // vertical field of view, radians

    // Unit direction through image position (x, y) in pixels, for an image of
    // width × height (aspect = width / height).
    glm::vec3 rayDirection(float x, float y, int width, int height) const;
};

// Camera::rayDirection for every ray of one image: the field of view's
// tangent taken once (a per-ray tanf was a tenth of a surface cache's camera
// pass), the same directions bit for bit. Keeps a copy of what it needs.
class CameraRays {
  public:
    CameraRays(const Camera& camera, int width, int height)
        : worldFromCamera_(camera.worldFromCamera),
          tanHalf_(std::tan(0.5f * camera.yfovRad)),
          aspect_(static_cast<float>(width) / static_cast<float>(height)),
          width_(static_cast<float>(width)),
          height_(static_cast<float>(height)) {}
    glm::vec3 direction(float x, float y) const {
        // Normalised device coordinates in [−1, 1], y up.
        const float ndcX = 2.0f * x / width_ - 1.0f;
        const float ndcY = 1.0f - 2.0f * y / height_;
        const glm::vec3 dirCamera(ndcX * tanHalf_ * aspect_, ndcY * tanHalf_, -1.0f);
        return glm::normalize(worldFromCamera_ * dirCamera);
    }
    // direction(p.x, p.y) for each of `count` image positions, into `out`
    // (both caller-owned): eight a step with AVX2 where the CPU has it and
    // `simd` allows it (core/simd.h), the same IEEE operations in the same
    // order (no FMA), so the same directions bit for bit. Thread-safe.
    void directions(const glm::vec2* positions, size_t count, glm::vec3* out,
                    SimdLimit simd = simdLimit()) const;

  private:
    glm::mat3 worldFromCamera_;
    float tanHalf_, aspect_, width_, height_;
};

// Parses "eye=x,y,z target=x,y,z [up=x,y,z] fov=DEG" (fov: vertical, degrees;
// up defaults to +Y). Throws UsageError naming `option` and the bad field.
Camera parseCameraSpec(const std::string& spec, const std::string& option = "--camera");
// True when `value` looks like a camera spec (contains '='), false when it is
// a camera name to select from the scene.
bool isCameraSpec(const std::string& value);

// Parses "WxH" (each 1..65536). Throws UsageError.
void parseResolution(const std::string& text, int& width, int& height,
                     const std::string& option = "--resolution");

// Parses "a,b,c" into a vector of finite floats. Throws UsageError.
glm::vec3 parseVec3(const std::string& text, const std::string& option);
// A position: "a,b,c" with every |coordinate| ≤ kMaxCoordinate (limits.h).
// Throws UsageError.
glm::vec3 parsePosition(const std::string& text, const std::string& option);

}  // namespace relume
