// Punctual lights (KHR_lights_punctual point and spot), in physical units.
//
// Units: relume works in radiometric units. A glTF light's `intensity` is in
// candela; relume converts it to radiant intensity in W/sr as intensity / 683
// (the convention of Blender's glTF exporter, PBR_WATTS_TO_LUMENS = 683), so
// that a 250 W Blender point light is 250 / (4π) W/sr. `--light` on the
// command line takes W/sr directly.
#pragma once

#include <cmath>

#include <string>

#include <glm/glm.hpp>

namespace relume {

inline constexpr float kLumensPerWatt = 683.0f;

struct PunctualLight {
    enum class Type { Point, Spot };

    std::string name;
    Type type = Type::Point;
    glm::vec3 positionWorld{0.0f};
    // Unit direction the spot points along, in world space (the light node's −Z).
    glm::vec3 directionWorld{0.0f, 0.0f, -1.0f};
    // Peak radiant intensity in W/sr per RGB channel: colour × intensity.
    glm::vec3 intensityWattsPerSr{1.0f};
    // Spot cone half-angles in radians, 0 ≤ inner < outer ≤ π/2.
    float innerConeRad = 0.0f;
    float outerConeRad = 0.78539816f;

    // Radiant intensity (W/sr, RGB) emitted towards unit direction `omegaWorld`.
    // A spot uses the KHR_lights_punctual falloff: t = clamp((cosθ − cos outer)
    // / (cos inner − cos outer), 0, 1), attenuation t².
    glm::vec3 radiantIntensity(const glm::vec3& omegaWorld) const {
        if (type == Type::Point) return intensityWattsPerSr;
        return intensityWattsPerSr * spotAttenuation(glm::dot(omegaWorld, directionWorld));
    }

    float spotAttenuation(float cosTheta) const;

    // Unoccluded irradiance (W/m², RGB) at point p with unit normal n:
    // I(ω_{z→p}) · max(0, n·ω_{p→z}) / |p − z|². Zero behind n or at z.
    // Visibility is the caller's (it is the ray that costs).
    // Inline: the direct layer calls it once per sample and light.
    glm::vec3 irradianceAt(const glm::vec3& p, const glm::vec3& n) const {
        const glm::vec3 toLight = positionWorld - p;
        const float d2 = glm::dot(toLight, toLight);
        if (!(d2 > 0.0f)) return glm::vec3(0.0f);
        const float dist = std::sqrt(d2);
        const float cosTheta = glm::dot(n, toLight) / dist;
        if (!(cosTheta > 0.0f)) return glm::vec3(0.0f);
        return radiantIntensity(-toLight / dist) * (cosTheta / d2);
    }

    // Total emitted power in W per channel (4π·I for a point light; the
    // integral of the falloff over the cone for a spot).
    glm::vec3 totalPowerWatts() const;
};

// Parses the command-line light syntax shared by every relume program:
//   "pos=x,y,z [color=r,g,b] [intensity=I] [spot=dx,dy,dz,inner,outer] [name=N]"
// with intensity in W/sr (default 1), colour linear RGB (default 1,1,1), spot
// direction any non-zero vector and cone half-angles in degrees.
// Throws UsageError naming `option` and the bad field.
PunctualLight parseLightSpec(const std::string& spec, const std::string& option = "--light");

// True when `value` looks like a light spec (contains '='), false when it is a
// light name to select from the scene.
bool isLightSpec(const std::string& value);

}  // namespace relume
