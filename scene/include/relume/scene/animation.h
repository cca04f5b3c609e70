// glTF node animation: keyframe samplers (LINEAR, STEP, CUBICSPLINE) and the
// animated world transform of one node through its parent chain.
#pragma once

#include <vector>

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

namespace relume {

enum class Interpolation { Linear, Step, CubicSpline };

// One glTF animation sampler. Times in seconds, strictly increasing.
// `values` holds one vec4 per key (xyz for translation and scale, xyzw for a
// rotation quaternion); for CUBICSPLINE it holds three per key: in-tangent,
// value, out-tangent, as glTF stores them.
struct KeyframeTrack {
    Interpolation interpolation = Interpolation::Linear;
    std::vector<float> timesSeconds;
    std::vector<glm::vec4> values;
    bool isRotation = false;

    // Value at time t; clamps to the first/last key outside the key range.
    // Rotations are slerped (LINEAR) or normalised (CUBICSPLINE).
    glm::vec4 evaluate(double t) const;
};

// A node's local transform, static or animated.
struct AnimatedNode {
    glm::mat4 staticLocal{1.0f};  // used when the node has a matrix, or no channel
    bool usesTrs = true;          // false when the node was given as a matrix
    glm::vec3 translation{0.0f};
    glm::quat rotation{1.0f, 0.0f, 0.0f, 0.0f};
    glm::vec3 scale{1.0f};
    // Indices into NodeChainAnimation::tracks, −1 when that path is static.
    int translationTrack = -1;
    int rotationTrack = -1;
    int scaleTrack = -1;

    glm::mat4 localAt(double t, const std::vector<KeyframeTrack>& tracks) const;
    bool animated() const { return translationTrack >= 0 || rotationTrack >= 0 || scaleTrack >= 0; }
};

// The chain root → ... → node whose world transform is wanted. Owns the tracks.
class NodeChainAnimation {
  public:
    std::vector<AnimatedNode> chainRootFirst;
    std::vector<KeyframeTrack> tracks;  // indexed by AnimatedNode::*Track

    glm::mat4 worldFromLocalAt(double t) const;
    bool animated() const;
    // Sorted, de-duplicated key times of every track on the chain.
    std::vector<double> keyTimesSeconds() const;
};

}  // namespace relume
