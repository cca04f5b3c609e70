// The G-buffer: for every pixel, `samplesPerPixel` stratified camera samples,
// each the first hit's position, normal (oriented towards the camera) and
// albedo. Indirect images are gathered at these samples and the player
// computes direct light on them, so both use the same pixel filter.
#pragma once

#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

namespace relume {

class Scene;
class RayTracer;
struct Camera;

struct GBufferSample {
    glm::vec3 position{0.0f};
    glm::vec3 normal{0.0f};  // unit, facing the camera; zero when the sample missed
    glm::vec3 geometricNormal{0.0f};
    glm::vec3 albedo{0.0f};
    bool valid() const { return normal != glm::vec3(0.0f); }
};

struct GBuffer {
    int width = 0, height = 0, samplesPerPixel = 1;
    std::vector<GBufferSample> samples;  // pixel-major: pixel (x, y) owns [(y·w + x)·spp, +spp)
    const GBufferSample* pixel(int x, int y) const {
        return &samples[(static_cast<size_t>(y) * static_cast<size_t>(width) +
                         static_cast<size_t>(x)) *
                        static_cast<size_t>(samplesPerPixel)];
    }
};

GBuffer renderGBuffer(const Scene& scene, const RayTracer& tracer, const Camera& camera, int width,
                      int height, int samplesPerPixel, uint64_t seed);

}  // namespace relume
