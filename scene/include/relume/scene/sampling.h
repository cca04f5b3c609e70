// Random numbers and the sampling routines that every estimator in relume
// shares. Everything here is header-only, allocation-free and deterministic:
// a generator is seeded from (seed, stream) so that the result of a pixel or a
// tree never depends on the thread that computes it.
#pragma once

#include <cmath>
#include <cstdint>

#include <glm/glm.hpp>

namespace relume {

inline constexpr float kPi = 3.14159265358979323846f;
inline constexpr float kInvPi = 0.318309886183790671538f;

// SplitMix64: a bijective 64-bit mixer, used to derive independent seeds.
inline uint64_t mix64(uint64_t x) {
    x += 0x9E3779B97F4A7C15ull;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
}

// PCG32 (O'Neill, XSH-RR): small state, good statistics, fast.
class Rng {
  public:
    // `seed` is the user's seed; `stream` separates independent sequences
    // (one per pixel, per tree, ...). Equal (seed, stream) give equal numbers.
    Rng(uint64_t seed, uint64_t stream) {
        state_ = 0;
        inc_ = (mix64(stream ^ 0x5851F42D4C957F2Dull) << 1u) | 1u;
        next();
        state_ += mix64(seed);
        next();
    }

    uint32_t next() {
        uint64_t old = state_;
        state_ = old * 6364136223846793005ull + inc_;
        auto xorshifted = static_cast<uint32_t>(((old >> 18u) ^ old) >> 27u);
        auto rot = static_cast<uint32_t>(old >> 59u);
        return (xorshifted >> rot) | (xorshifted << ((32u - rot) & 31u));
    }

    // Uniform in [0, 1): 24 random bits, so 1 is never returned in float.
    float uniform() { return static_cast<float>(next() >> 8) * 0x1p-24f; }

    // Uniform integer in [0, n), n > 0 (Lemire's multiply-shift; bias < n/2^32).
    uint32_t below(uint32_t n) {
        return static_cast<uint32_t>((static_cast<uint64_t>(next()) * n) >> 32);
    }

  private:
    uint64_t state_;
    uint64_t inc_;
};

// An orthonormal basis around unit vector n (Duff et al. 2017, branchless).
inline void orthonormalBasis(const glm::vec3& n, glm::vec3& t, glm::vec3& b) {
    float sign = std::copysign(1.0f, n.z);
    float a = -1.0f / (sign + n.z);
    float bb = n.x * n.y * a;
    t = glm::vec3(1.0f + sign * n.x * n.x * a, sign * bb, -sign * n.x);
    b = glm::vec3(bb, sign + n.y * n.y * a, -n.y);
}

// Cosine-weighted direction about unit normal n; density cosθ/π per steradian.
inline glm::vec3 sampleCosineHemisphere(const glm::vec3& n, float u1, float u2) {
    float r = std::sqrt(u1);
    float phi = 2.0f * kPi * u2;
    float x = r * std::cos(phi), y = r * std::sin(phi);
    float z = std::sqrt(std::fmax(0.0f, 1.0f - u1));
    glm::vec3 t, b;
    orthonormalBasis(n, t, b);
    return x * t + y * b + z * n;
}

// Uniform direction on the unit sphere; density 1/(4π) per steradian.
inline glm::vec3 sampleUniformSphere(float u1, float u2) {
    float z = 1.0f - 2.0f * u1;
    float r = std::sqrt(std::fmax(0.0f, 1.0f - z * z));
    float phi = 2.0f * kPi * u2;
    return {r * std::cos(phi), r * std::sin(phi), z};
}

// Stratified 2D sample `index` of `count` within a pixel, jittered by (u1, u2).
// A perfect-square count uses a jittered grid; any other count uses N-rooks
// (Latin hypercube) strata with the column permuted by `permutedIndex`, which
// the caller draws as a random permutation of 0..count-1 per pixel. Either way
// every sample is uniform over the pixel, so the estimator stays unbiased.
inline glm::vec2 stratifiedSample2D(uint32_t index, uint32_t permutedIndex, uint32_t count,
                                    float u1, float u2) {
    auto side = static_cast<uint32_t>(std::lround(std::sqrt(static_cast<double>(count))));
    if (side * side == count) {
        uint32_t sx = index % side, sy = index / side;
        return {(static_cast<float>(sx) + u1) / static_cast<float>(side),
                (static_cast<float>(sy) + u2) / static_cast<float>(side)};
    }
    return {(static_cast<float>(index) + u1) / static_cast<float>(count),
            (static_cast<float>(permutedIndex) + u2) / static_cast<float>(count)};
}

inline float maxComponent(const glm::vec3& v) {
    return std::fmax(v.x, std::fmax(v.y, v.z));
}

}  // namespace relume
