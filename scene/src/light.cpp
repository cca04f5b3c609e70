#include "relume/scene/light.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "relume/core/error.h"
#include "relume/core/parse.h"
#include "relume/scene/camera.h"
#include "relume/scene/emission.h"
#include "relume/scene/limits.h"
#include "relume/scene/sampling.h"

namespace relume {

float PunctualLight::spotAttenuation(float cosTheta) const {
    float cosOuter = std::cos(outerConeRad);
    float cosInner = std::cos(innerConeRad);
    // KHR_lights_punctual: scale = 1 / max(0.001, cos inner − cos outer).
    float scale = 1.0f / std::max(0.001f, cosInner - cosOuter);
    float t = std::clamp((cosTheta - cosOuter) * scale, 0.0f, 1.0f);
    return t * t;
}

glm::vec3 PunctualLight::totalPowerWatts() const {
    return intensityWattsPerSr * static_cast<float>(emissionSolidAngle(*this));
}

bool isLightSpec(const std::string& value) {
    return value.find('=') != std::string::npos;
}

PunctualLight parseLightSpec(const std::string& spec, const std::string& option) {
    auto kv = parse::keyValues(spec, {"pos", "color", "intensity", "spot", "name"}, option);
    if (!kv.count("pos"))
        throw UsageError(option, "missing pos=x,y,z in '" + parse::quoted(spec) + "'");
    PunctualLight light;
    light.name = kv.count("name") ? kv["name"] : "command-line light";
    light.positionWorld = parsePosition(kv["pos"], option + " pos");
    glm::vec3 color(1.0f);
    if (kv.count("color")) {
        color = parseVec3(kv["color"], option + " color");
        if (color.x < 0 || color.y < 0 || color.z < 0)
            throw UsageError(option + " color", "must not be negative, got '" + kv["color"] + "'");
    }
    float intensity = 1.0f;
    if (kv.count("intensity")) {
        intensity = static_cast<float>(parse::number(kv["intensity"], option + " intensity"));
        if (intensity < 0)
            throw UsageError(option + " intensity",
                             "must not be negative (W/sr), got " + kv["intensity"]);
    }
    light.intensityWattsPerSr = color * intensity;
    for (int c = 0; c < 3; ++c)
        if (!(static_cast<double>(light.intensityWattsPerSr[c]) <= kMaxIntensity))
            throw UsageError(
                option + " intensity",
                fmt::format(
                    "colour × intensity must be at most {:g} W/sr per "
                    "channel, got {:g}",
                    kMaxIntensity,
                    static_cast<double>(color[c]) *
                        (kv.count("intensity") ? parse::number(kv["intensity"], option) : 1.0)));
    if (kv.count("spot")) {
        auto v = parse::numberList(kv["spot"], 5, option + " spot");
        glm::vec3 dir(static_cast<float>(v[0]), static_cast<float>(v[1]), static_cast<float>(v[2]));
        if (glm::length(dir) <= 0.0f)
            throw UsageError(option + " spot", "direction must not be zero");
        double inner = v[3], outer = v[4];
        if (!(inner >= 0 && inner < outer && outer <= 90))
            throw UsageError(
                option + " spot",
                fmt::format("cone angles must satisfy 0 <= inner < outer <= 90 degrees, got "
                            "inner {:g}, outer {:g}",
                            inner, outer));
        light.type = PunctualLight::Type::Spot;
        light.directionWorld = glm::normalize(dir);
        light.innerConeRad = static_cast<float>(inner * 3.14159265358979323846 / 180.0);
        light.outerConeRad = static_cast<float>(outer * 3.14159265358979323846 / 180.0);
    }
    return light;
}

}  // namespace relume
