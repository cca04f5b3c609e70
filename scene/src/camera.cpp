#include "relume/scene/camera.h"

#include <cmath>

#include <fmt/format.h>

#include "relume/core/error.h"
#include "relume/core/parse.h"
#include "relume/scene/limits.h"

namespace relume {

glm::vec3 Camera::rayDirection(float x, float y, int width, int height) const {
    return CameraRays(*this, width, height).direction(x, y);
}

glm::vec3 parseVec3(const std::string& text, const std::string& option) {
    auto v = parse::numberList(text, 3, option);
    for (double c : v)
        if (!std::isfinite(static_cast<float>(c)))
            throw UsageError(option, "'" + parse::quoted(text) + "' does not fit in float");
    return {static_cast<float>(v[0]), static_cast<float>(v[1]), static_cast<float>(v[2])};
}

glm::vec3 parsePosition(const std::string& text, const std::string& option) {
    auto v = parse::numberList(text, 3, option);
    for (double c : v)
        if (!(std::abs(c) <= kMaxCoordinate))
            throw UsageError(option,
                             fmt::format("coordinates must be within ±{:g} scene units, got '{}'",
                                         kMaxCoordinate, parse::quoted(text)));
    return {static_cast<float>(v[0]), static_cast<float>(v[1]), static_cast<float>(v[2])};
}

bool isCameraSpec(const std::string& value) {
    return value.find('=') != std::string::npos;
}

Camera parseCameraSpec(const std::string& spec, const std::string& option) {
    auto kv = parse::keyValues(spec, {"eye", "target", "up", "fov"}, option);
    for (const char* key : {"eye", "target", "fov"})
        if (!kv.count(key))
            throw UsageError(option,
                             std::string("missing ") + key + "= in '" + parse::quoted(spec) + "'");
    Camera camera;
    camera.name = "command-line camera";
    camera.eyeWorld = parsePosition(kv["eye"], option + " eye");
    glm::vec3 target = parsePosition(kv["target"], option + " target");
    glm::vec3 up = kv.count("up") ? parseVec3(kv["up"], option + " up") : glm::vec3(0, 1, 0);
    double fov = parse::number(kv["fov"], option + " fov");
    if (!(fov > 0 && fov < 180))
        throw UsageError(option + " fov",
                         "vertical field of view must be in (0, 180) degrees, got " + kv["fov"]);
    glm::vec3 forward = target - camera.eyeWorld;
    if (glm::length(forward) <= 0.0f) throw UsageError(option, "eye and target coincide");
    forward = glm::normalize(forward);
    glm::vec3 right = glm::cross(forward, up);
    if (glm::length(right) < 1e-6f)
        throw UsageError(option + " up", "up is parallel to the view direction");
    right = glm::normalize(right);
    glm::vec3 trueUp = glm::cross(right, forward);
    camera.worldFromCamera = glm::mat3(right, trueUp, -forward);
    camera.yfovRad = static_cast<float>(fov * 3.14159265358979323846 / 180.0);
    return camera;
}

void parseResolution(const std::string& text, int& width, int& height, const std::string& option) {
    size_t x = text.find('x');
    if (x == std::string::npos) throw UsageError(option, "expected WxH, got '" + text + "'");
    width = static_cast<int>(parse::integer(text.substr(0, x), option, 1, 65536));
    height = static_cast<int>(parse::integer(text.substr(x + 1), option, 1, 65536));
}

}  // namespace relume
