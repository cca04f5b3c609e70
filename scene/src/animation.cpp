#include "relume/scene/animation.h"

#include <algorithm>
#include <cmath>

#include <glm/gtc/matrix_transform.hpp>

namespace relume {
namespace {

glm::vec4 slerpVec4(const glm::vec4& a, const glm::vec4& b, float u) {
    glm::quat qa(a.w, a.x, a.y, a.z), qb(b.w, b.x, b.y, b.z);
    // Take the short way round, as glTF expects.
    if (glm::dot(qa, qb) < 0.0f) qb = -qb;
    glm::quat q = glm::normalize(glm::slerp(qa, qb, u));
    return {q.x, q.y, q.z, q.w};
}

glm::vec4 normalizedIfRotation(const glm::vec4& v, bool rotation) {
    if (!rotation) return v;
    float len = glm::length(v);
    return len > 0.0f ? v / len : glm::vec4(0, 0, 0, 1);
}

}  // namespace

glm::vec4 KeyframeTrack::evaluate(double t) const {
    const size_t n = timesSeconds.size();
    const bool cubic = interpolation == Interpolation::CubicSpline;
    auto value = [&](size_t k) { return cubic ? values[3 * k + 1] : values[k]; };
    if (n == 0) return glm::vec4(0.0f);
    if (t <= static_cast<double>(timesSeconds.front()))
        return normalizedIfRotation(value(0), isRotation);
    if (t >= static_cast<double>(timesSeconds.back()))
        return normalizedIfRotation(value(n - 1), isRotation);
    // Key interval [k, k+1] containing t.
    size_t k = static_cast<size_t>(std::upper_bound(timesSeconds.begin(), timesSeconds.end(), t) -
                                   timesSeconds.begin()) -
               1;
    double t0 = static_cast<double>(timesSeconds[k]), t1 = static_cast<double>(timesSeconds[k + 1]);
    double dt = t1 - t0;
    auto u = static_cast<float>((t - t0) / dt);
    switch (interpolation) {
        case Interpolation::Step:
            return value(k);
        case Interpolation::Linear:
            return isRotation ? slerpVec4(values[k], values[k + 1], u)
                              : (1.0f - u) * values[k] + u * values[k + 1];
        case Interpolation::CubicSpline: {
            // glTF Appendix C: p(u) = (2u³−3u²+1)v_k + (u³−2u²+u)·dt·b_k
            //                       + (−2u³+3u²)v_k+1 + (u³−u²)·dt·a_k+1,
            // b = out-tangent of key k, a = in-tangent of key k+1.
            float u2 = u * u, u3 = u2 * u;
            auto fdt = static_cast<float>(dt);
            glm::vec4 p = (2 * u3 - 3 * u2 + 1) * values[3 * k + 1] +
                          (u3 - 2 * u2 + u) * fdt * values[3 * k + 2] +
                          (-2 * u3 + 3 * u2) * values[3 * (k + 1) + 1] +
                          (u3 - u2) * fdt * values[3 * (k + 1)];
            return normalizedIfRotation(p, isRotation);
        }
    }
    return value(k);
}

glm::mat4 AnimatedNode::localAt(double t, const std::vector<KeyframeTrack>& tracks) const {
    if (!usesTrs) return staticLocal;
    glm::vec3 tr =
        translationTrack >= 0 ? glm::vec3(tracks[translationTrack].evaluate(t)) : translation;
    glm::quat r = rotation;
    if (rotationTrack >= 0) {
        glm::vec4 q = tracks[rotationTrack].evaluate(t);
        r = glm::quat(q.w, q.x, q.y, q.z);
    }
    glm::vec3 s = scaleTrack >= 0 ? glm::vec3(tracks[scaleTrack].evaluate(t)) : scale;
    // glTF: local = T · R · S.
    glm::mat4 m = glm::translate(glm::mat4(1.0f), tr) * glm::mat4_cast(r);
    return glm::scale(m, s);
}

glm::mat4 NodeChainAnimation::worldFromLocalAt(double t) const {
    glm::mat4 m(1.0f);
    for (const auto& node : chainRootFirst) m = m * node.localAt(t, tracks);
    return m;
}

bool NodeChainAnimation::animated() const {
    return std::any_of(chainRootFirst.begin(), chainRootFirst.end(),
                       [](const AnimatedNode& n) { return n.animated(); });
}

std::vector<double> NodeChainAnimation::keyTimesSeconds() const {
    std::vector<double> times;
    for (const auto& node : chainRootFirst)
        for (int track : {node.translationTrack, node.rotationTrack, node.scaleTrack})
            if (track >= 0)
                for (float t : tracks[track].timesSeconds) times.push_back(static_cast<double>(t));
    std::sort(times.begin(), times.end());
    times.erase(std::unique(times.begin(), times.end()), times.end());
    return times;
}

}  // namespace relume
