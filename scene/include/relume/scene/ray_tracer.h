// The one place relume talks to Embree 3: a device, one BVH of all scene
// triangles, closest-hit and occlusion queries for single rays, 16-wide
// packets and streams, and the rule against self-intersection.
//
// Thread safety: after construction every query is const and may be called
// from any number of threads at once.
//
// Self-intersection rule: a ray leaving a surface point p starts at
//   p + ε · sign(n_g · d) · n_g,
// with n_g the unit geometric normal and ε = kSelfIntersectionScale · M,
// M = max(largest |coordinate| of the scene bounds, bounds diagonal). Float
// positions of magnitude M carry an error of a few ulp (M · 2^−23 ≈ 1.2e-7 M)
// after Embree's intersection, so ε ≈ 80 ulp clears it with margin while
// staying far below any feature size that matters for lighting (1e-5 of the
// scene). Occlusion rays towards another surface point stop ε short of it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>

#include <glm/glm.hpp>

namespace relume {

class Scene;

inline constexpr float kSelfIntersectionScale = 1e-5f;
inline constexpr float kInfinity = std::numeric_limits<float>::infinity();

struct Hit {
    bool found = false;
    float t = kInfinity;           // distance along the (unit) direction
    uint32_t triangle = 0;         // index into Scene::materialOfTriangle
    float b1 = 0.0f, b2 = 0.0f;    // barycentrics of vertices 1 and 2
    glm::vec3 geometricNormal{0};  // unit, as wound (not oriented to the ray)
};

// One ray, laid out exactly like Embree's RTCRay so streams need no copy.
// An occlusion query sets tfar to −∞ when the ray is blocked.
struct alignas(16) Ray {
    float orgX, orgY, orgZ, tnear;
    float dirX, dirY, dirZ, time;
    float tfar;
    unsigned mask, id, flags;
};

// 16 rays in SoA form, laid out exactly like Embree's RTCRay16.
struct alignas(64) RayPacket16 {
    float orgX[16], orgY[16], orgZ[16], tnear[16];
    float dirX[16], dirY[16], dirZ[16], time[16];
    float tfar[16];
    unsigned mask[16], id[16], flags[16];
    // Every lane's fixed fields as occlusion queries want them: tnear 0, time
    // 0, all mask bits, id and flags 0 (origin, direction and tfar are the
    // caller's).
    void reset();
    // Lane i := ray r (all fields).
    void set(int lane, const Ray& r);
};

class RayTracer {
  public:
    // Builds the BVH over scene.positionsWorld. The scene must outlive the
    // tracer (Embree reads the vertex array in place). Throws std::runtime_error
    // if Embree cannot be initialised.
    explicit RayTracer(const Scene& scene);
    ~RayTracer();
    RayTracer(const RayTracer&) = delete;
    RayTracer& operator=(const RayTracer&) = delete;

    // Closest hit along unit direction `dir` in (tnear, tfar).
    Hit intersect(const glm::vec3& origin, const glm::vec3& dir, float tfar = kInfinity,
                  float tnear = 0.0f) const;
    // True when anything blocks the open segment (tnear, tfar).
    bool occluded(const glm::vec3& origin, const glm::vec3& dir, float tfar,
                  float tnear = 0.0f) const;

    // Packet of 16 occlusion rays; valid[i] = −1 for active lanes, 0 for
    // inactive ones. Blocked lanes get tfar = −∞. `coherent` hints Embree that
    // the rays are coherent (same origin region, similar directions).
    void occluded16(const int* valid, RayPacket16& rays, bool coherent) const;
    // Stream of n occlusion rays (Embree's rtcOccluded1M).
    void occludedStream(Ray* rays, size_t n, bool coherent) const;

    // The self-intersection offset ε in scene units (see the header comment).
    float epsilon() const { return epsilon_; }
    // p pushed off its surface towards the side that `dir` leaves into.
    glm::vec3 offsetAlong(const glm::vec3& p, const glm::vec3& geometricNormal,
                          const glm::vec3& dir) const {
        float side = glm::dot(geometricNormal, dir) >= 0.0f ? 1.0f : -1.0f;
        return p + (side * epsilon_) * geometricNormal;
    }
    // The occlusion ray of visible(a, na, b) for a free point b (a light):
    // from a pushed ε off its surface towards b, unit direction, stopping ε
    // short of b. Blocked once traced when its tfar < 0. Within ε of b the
    // ray is empty (tfar 0): nothing can block it.
    Ray shadowRay(const glm::vec3& a, const glm::vec3& na, const glm::vec3& b) const;
    // Whether surface point a (normal na) sees point b. b is a surface point
    // with normal nb, or a free point (a light) when nb is zero.
    bool visible(const glm::vec3& a, const glm::vec3& na, const glm::vec3& b,
                 const glm::vec3& nb = glm::vec3(0.0f)) const;

    size_t triangleCount() const { return triangleCount_; }

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
    float epsilon_ = 0.0f;
    size_t triangleCount_ = 0;
};

}  // namespace relume
