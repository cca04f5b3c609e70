// Sampling directions from a punctual light in proportion to its emission
// profile: the density pl(ω) of docs/estimator.md, "Symbols".
//
//   isotropic point light: pl(ω) = 1 / 4π;
//   spot light:            pl(ω) = a(ω) / ∫ a dω', a the KHR_lights_punctual
//                          falloff (PunctualLight::spotAttenuation).
//
// Header-only apart from the math in emission.cpp; thread-safe (pure functions).
#pragma once

#include <glm/glm.hpp>

#include "relume/scene/light.h"

namespace relume {

// ∫ a(ω) dω over the sphere, in sr: 4π for a point light.
double emissionSolidAngle(const PunctualLight& light);

// pl(ω) per steradian for unit direction ω (leaving the light).
float emissionDensity(const PunctualLight& light, const glm::vec3& omegaWorld);

// A direction ~ pl from three uniform numbers in [0, 1). A spot picks the
// flat core (cosθ ≥ cos inner) or the ramp by u0, then cosθ by inversion
// (uniform in the core; t = cbrt(u) on the ramp, as a ∝ t²) and φ by u2.
glm::vec3 sampleEmission(const PunctualLight& light, float u0, float u1, float u2);

}  // namespace relume
