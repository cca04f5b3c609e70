#include "relume/scene/gbuffer.h"

#include <numeric>

#include "relume/scene/camera.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"

namespace relume {

GBuffer renderGBuffer(const Scene& scene, const RayTracer& tracer, const Camera& camera, int width,
                      int height, int samplesPerPixel, uint64_t seed) {
    GBuffer g;
    g.width = width;
    g.height = height;
    g.samplesPerPixel = samplesPerPixel;
    const auto spp = static_cast<uint32_t>(samplesPerPixel);
    g.samples.resize(static_cast<size_t>(width) * static_cast<size_t>(height) * spp);
    std::vector<uint32_t> permutation(spp);
    const CameraRays rays(camera, width, height);
    for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x) {
            const uint64_t pixel =
                static_cast<uint64_t>(y) * static_cast<uint64_t>(width) + static_cast<uint64_t>(x);
            Rng rng(seed ^ 0x67627566ull, pixel);  // "gbuf"
            std::iota(permutation.begin(), permutation.end(), 0u);
            for (uint32_t i = spp; i > 1; --i)
                std::swap(permutation[i - 1], permutation[rng.below(i)]);
            GBufferSample* out = &g.samples[pixel * spp];
            for (uint32_t k = 0; k < spp; ++k) {
                glm::vec2 o =
                    stratifiedSample2D(k, permutation[k], spp, rng.uniform(), rng.uniform());
                glm::vec3 dir =
                    rays.direction(static_cast<float>(x) + o.x, static_cast<float>(y) + o.y);
                Hit h = tracer.intersect(camera.eyeWorld, dir);
                if (!h.found) continue;
                out[k].position = camera.eyeWorld + h.t * dir;
                out[k].geometricNormal = h.geometricNormal;
                out[k].normal = glm::dot(h.geometricNormal, dir) < 0.0f ? h.geometricNormal
                                                                        : -h.geometricNormal;
                out[k].albedo = scene.albedo(h.triangle, h.b1, h.b2);
            }
        }
    return g;
}

}  // namespace relume
