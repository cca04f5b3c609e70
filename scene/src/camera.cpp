#include "relume/scene/camera.h"

#include <cmath>

#include <fmt/format.h>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include "relume/core/cpu.h"
#include "relume/core/error.h"
#include "relume/core/parse.h"
#include "relume/scene/limits.h"

namespace relume {

glm::vec3 Camera::rayDirection(float x, float y, int width, int height) const {
    return CameraRays(*this, width, height).direction(x, y);
}

#if defined(__x86_64__)
namespace {

// CameraRays::direction for positions[0..8): glm's operations in glm's order
// (mat3 × vec3 row by row as (a + b) + c, normalize as v · (1 / √(v·v))).
__attribute__((target("avx2"))) void directionsAvx2(const glm::mat3& m, float tanHalf, float aspect,
                                                    float width, float height,
                                                    const glm::vec2* positions, glm::vec3* out) {
    const __m256 a = _mm256_loadu_ps(&positions[0].x), b = _mm256_loadu_ps(&positions[4].x);
    // [x0 y0 x1 y1 | x2 y2 x3 y3], [x4 y4 .. | ..] to x0..x7 and y0..y7.
    const __m256 x = _mm256_castpd_ps(_mm256_permute4x64_pd(
        _mm256_castps_pd(_mm256_shuffle_ps(a, b, _MM_SHUFFLE(2, 0, 2, 0))), 0xD8));
    const __m256 y = _mm256_castpd_ps(_mm256_permute4x64_pd(
        _mm256_castps_pd(_mm256_shuffle_ps(a, b, _MM_SHUFFLE(3, 1, 3, 1))), 0xD8));
    const __m256 two = _mm256_set1_ps(2.0f), one = _mm256_set1_ps(1.0f);
    const __m256 ndcX =
        _mm256_sub_ps(_mm256_div_ps(_mm256_mul_ps(two, x), _mm256_set1_ps(width)), one);
    const __m256 ndcY =
        _mm256_sub_ps(one, _mm256_div_ps(_mm256_mul_ps(two, y), _mm256_set1_ps(height)));
    const __m256 cx =
        _mm256_mul_ps(_mm256_mul_ps(ndcX, _mm256_set1_ps(tanHalf)), _mm256_set1_ps(aspect));
    const __m256 cy = _mm256_mul_ps(ndcY, _mm256_set1_ps(tanHalf));
    const __m256 cz = _mm256_set1_ps(-1.0f);
    __m256 w[3];
    for (int r = 0; r < 3; ++r)
        w[r] = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(_mm256_set1_ps(m[0][r]), cx),
                                           _mm256_mul_ps(_mm256_set1_ps(m[1][r]), cy)),
                             _mm256_mul_ps(_mm256_set1_ps(m[2][r]), cz));
    const __m256 lengthSquared =
        _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(w[0], w[0]), _mm256_mul_ps(w[1], w[1])),
                      _mm256_mul_ps(w[2], w[2]));
    const __m256 inverseLength = _mm256_div_ps(one, _mm256_sqrt_ps(lengthSquared));
    alignas(32) float d[3][8];
    for (int r = 0; r < 3; ++r) _mm256_store_ps(d[r], _mm256_mul_ps(w[r], inverseLength));
    for (int l = 0; l < 8; ++l) out[l] = glm::vec3(d[0][l], d[1][l], d[2][l]);
}

}  // namespace
#endif

void CameraRays::directions(const glm::vec2* positions, size_t count, glm::vec3* out,
                            SimdLimit simd) const {
    size_t i = 0;
#if defined(__x86_64__)
    if (simd != SimdLimit::Scalar && cpu::hasAvx2Fma())
        for (; i + 8 <= count; i += 8)
            directionsAvx2(worldFromCamera_, tanHalf_, aspect_, width_, height_, positions + i,
                           out + i);
#endif
    for (; i < count; ++i) out[i] = direction(positions[i].x, positions[i].y);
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
