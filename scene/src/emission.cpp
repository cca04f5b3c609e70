#include "relume/scene/emission.h"

#include <algorithm>
#include <cmath>

#include "relume/scene/sampling.h"

namespace relume {
namespace {

// The spot's falloff runs from cos outer (a = 0) to cos outer + width (a = 1);
// width has the extension's 0.001 floor, exactly as spotAttenuation has.
struct SpotRamp {
    double cosOuter, width, rampTop, core, ramp;  // core, ramp: solid angles / 2π
};

SpotRamp spotRamp(const PunctualLight& l) {
    SpotRamp r;
    r.cosOuter = std::cos(static_cast<double>(l.outerConeRad));
    double cosInner = std::cos(static_cast<double>(l.innerConeRad));
    r.width = std::max(0.001, cosInner - r.cosOuter);
    r.rampTop = std::min(1.0, r.cosOuter + r.width);
    r.core = 1.0 - r.rampTop;
    double span = r.rampTop - r.cosOuter;  // = width unless clipped at cosθ = 1
    r.ramp = span * span * span / (3.0 * r.width * r.width);
    return r;
}

}  // namespace

double emissionSolidAngle(const PunctualLight& light) {
    if (light.type == PunctualLight::Type::Point) return 4.0 * 3.14159265358979323846;
    SpotRamp r = spotRamp(light);
    return 2.0 * 3.14159265358979323846 * (r.core + r.ramp);
}

float emissionDensity(const PunctualLight& light, const glm::vec3& omega) {
    if (light.type == PunctualLight::Type::Point) return 1.0f / (4.0f * kPi);
    float a = light.spotAttenuation(glm::dot(omega, light.directionWorld));
    return static_cast<float>(static_cast<double>(a) / emissionSolidAngle(light));
}

glm::vec3 sampleEmission(const PunctualLight& light, float u0, float u1, float u2) {
    if (light.type == PunctualLight::Type::Point) return sampleUniformSphere(u1, u2);
    SpotRamp r = spotRamp(light);
    double cosTheta;
    if (static_cast<double>(u0) * (r.core + r.ramp) < r.core) {
        cosTheta = r.rampTop + static_cast<double>(u1) * r.core;  // uniform in solid angle
    } else {
        // a ∝ t² with t = (c − cos outer)/width on [0, span/width]: t = t_max · cbrt(u).
        double tMax = (r.rampTop - r.cosOuter) / r.width;
        cosTheta = r.cosOuter + r.width * tMax * std::cbrt(static_cast<double>(u1));
    }
    auto c = static_cast<float>(std::clamp(cosTheta, -1.0, 1.0));
    float s = std::sqrt(std::fmax(0.0f, 1.0f - c * c));
    float phi = 2.0f * kPi * u2;
    glm::vec3 t, b;
    orthonormalBasis(light.directionWorld, t, b);
    return glm::normalize(s * std::cos(phi) * t + s * std::sin(phi) * b + c * light.directionWorld);
}

}  // namespace relume
