// relume-reference: an unbiased path tracer, the ground truth for transport.
//
// Estimator, per pixel sample (stratified over the pixel, 1-pixel box filter):
// the camera ray hits x1; every vertex x_i of the eye path connects to the
// punctual light by next-event estimation,
//   L_i = β_i · I(ω_{z→x_i}) · V(z, x_i) · cosθ_i / |x_i − z|² · ρ_i / π,
// with throughput β_1 = 1 and, after a cosine-weighted bounce (pdf cosθ/π, so
// f·cosθ/pdf = ρ), β_{i+1} = β_i · ρ_i / p_i, where the Russian-roulette
// continuation probability is p_i = min(1, max(β_i · ρ_i)). There is no bounce
// limit: with albedo ≤ 0.95 the walk ends with probability 1. The i = 1 term
// is the `direct` layer; the rest (i ≥ 2) is `indirect`; `combined` is their
// sum. A punctual light cannot be hit by a ray, so nothing else contributes.
#pragma once

#include <cstdint>

#include "relume/core/image.h"
#include "relume/scene/camera.h"
#include "relume/scene/light.h"

namespace relume {

class Scene;
class RayTracer;

struct ReferenceSettings {
    int width = 300;
    int height = 300;
    int samplesPerPixel = 64;
    uint64_t seed = 1;
    int threads = 0;  // 0: all hardware threads
    bool quiet = false;
};

struct ReferenceImage {
    ImageRGB direct, indirect, combined;
    uint64_t cameraRays = 0;  // paths traced
    uint64_t raysTraced = 0;  // closest-hit plus shadow rays
    double seconds = 0.0;
};

// Renders one frame. The result depends only on the settings' seed, never on
// the thread count. Thread-safe (no shared mutable state).
ReferenceImage renderReference(const Scene& scene, const RayTracer& tracer, const Camera& camera,
                               const PunctualLight& light, const ReferenceSettings& settings);

// The command-line program (relume-reference); returns the exit code.
int referenceMain(int argc, const char* const* argv);

}  // namespace relume
