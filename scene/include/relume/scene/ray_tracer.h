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
//
// What the wrapper requires of a ray it traces (an *active* ray: a single
// ray, a packet lane whose valid entry is −1, every ray of a stream): the
// predicate of Embree's RayK::valid(), rayIsTraceable() below: |origin| and
// |direction| components at most 1.844e18 (Embree's FLT_LARGE; NaN fails),
// tnear and tfar not NaN (±∞ allowed). Debian's Embree keeps the assertion on
// its AVX2 and SSE paths and aborts on a failing ray; its AVX-512 path traces
// it with undefined results. With RELUME_CHECK_RAYS (CMake, default ON, and
// always ON in scripts/check.sh's builds) the wrapper checks every active ray
// before Embree sees it and aborts with the caller's file, line and function
// and the ray's fields: a bad ray is a bug in relume, never the user's input.
// Its cost: the packet check is SSE2 over 4 lanes at a time, about 3 % of a
// coherent gather with the lane save/restore below (perf on cornell-moving-light
// --quality final: RayTracer::occluded16 4 % of the run, 14 % as a scalar loop);
// -DRELUME_CHECK_RAYS=OFF leaves the check out, never the lane guarantee.
//
// What it guarantees about the rest: the inactive lanes of a packet are
// returned bit for bit as given, whatever they hold (stale, NaN or never
// written), on every ISA. Without native 16-wide packets (AVX2, SSE: no
// AVX-512) Embree 3.13 ignores the valid mask of rtcOccluded16 and traces
// every lane with tnear ≤ tfar; the wrapper makes inactive lanes empty for
// the call and puts their fields back.
//
// The empty ray, kEmptyRayTnear > kEmptyRayTfar = 0: Embree skips it on every
// path (streams included) and its tfar stays 0, so it reads as unblocked.
//
// Embree's ISA: RELUME_EMBREE_ISA=sse2|sse4.2|avx|avx2|avx512 caps the kernels
// Embree may choose (its device configuration "max_isa"); unset or "native"
// lets it take the best the CPU has. Asking for an ISA the CPU lacks, or an
// unknown name, throws (the message lists the choices). Tests and
// scripts/check.sh use it to run the paths a user's CPU takes.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <glm/glm.hpp>

namespace relume {

class Scene;

inline constexpr float kSelfIntersectionScale = 1e-5f;
inline constexpr float kInfinity = std::numeric_limits<float>::infinity();
// Embree's FLT_LARGE: the largest |origin| or |direction| component it traces.
inline constexpr float kEmbreeLargestCoordinate = 1.844e18f;
// The empty ray's interval (see the header comment): tnear > tfar.
inline constexpr float kEmptyRayTnear = 1.0f;
inline constexpr float kEmptyRayTfar = 0.0f;

// Where a query was issued: the default argument records the caller's file,
// line and function (GCC and clang evaluate these builtins at the call site),
// for the message of a failed ray check.
struct RayCallSite {
    const char* file = "";
    int line = 0;
    const char* function = "";
    static constexpr RayCallSite here(const char* file = __builtin_FILE(),
                                      int line = __builtin_LINE(),
                                      const char* function = __builtin_FUNCTION()) {
        return RayCallSite{file, line, function};
    }
};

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

// Embree's RayK::valid(): what an active ray must satisfy (header comment).
inline bool rayIsTraceable(float orgX, float orgY, float orgZ, float dirX, float dirY, float dirZ,
                           float tnear, float tfar) {
    // |NaN| <= L and NaN == NaN are false.
    constexpr float L = kEmbreeLargestCoordinate;
    return (std::fabs(orgX) <= L) & (std::fabs(orgY) <= L) & (std::fabs(orgZ) <= L) &
           (std::fabs(dirX) <= L) & (std::fabs(dirY) <= L) & (std::fabs(dirZ) <= L) &
           (tnear == tnear) & (tfar == tfar);
}
inline bool rayIsTraceable(const Ray& r) {
    return rayIsTraceable(r.orgX, r.orgY, r.orgZ, r.dirX, r.dirY, r.dirZ, r.tnear, r.tfar);
}

// 16 rays in SoA form, laid out exactly like Embree's RTCRay16.
struct alignas(64) RayPacket16 {
    float orgX[16], orgY[16], orgZ[16], tnear[16];
    float dirX[16], dirY[16], dirZ[16], time[16];
    float tfar[16];
    unsigned mask[16], id[16], flags[16];
    // Every field of every lane written: origin 0, direction +z, tnear 0,
    // tfar 0, time 0, all mask bits, id and flags 0. Occlusion queries then set
    // origin, direction and tfar of the lanes they make active; the others
    // hold no uninitialised bytes (nothing for Valgrind or MSan to flag).
    void reset();
    // Lane i := ray r (all fields).
    void set(int lane, const Ray& r);
};

// 16 rays and their hits, laid out exactly like Embree's RTCRayHit16.
// After RayTracer::intersect16, an active lane hit when geomID[l] is not
// kNoHit16: tfar its distance, primID its triangle, (u, v) barycentrics of
// vertices 1 and 2, Ng its geometric normal as wound (not normalised).
struct alignas(64) HitPacket16 {
    static constexpr unsigned kNoHit16 = 0xFFFFFFFFu;
    RayPacket16 ray;
    float ngX[16], ngY[16], ngZ[16], u[16], v[16];
    unsigned primID[16], geomID[16], instID[16];
};

class RayTracer {
  public:
    // Builds the BVH over scene.positionsWorld. The scene must outlive the
    // tracer (Embree reads the vertex array in place). Throws std::runtime_error
    // if Embree cannot be initialised.
    // `embreeIsa` is a RELUME_EMBREE_ISA value ("" or "native": the best the
    // CPU has).
    explicit RayTracer(const Scene& scene,
                       const std::string& embreeIsa = embreeIsaFromEnvironment());
    ~RayTracer();
    RayTracer(const RayTracer&) = delete;
    RayTracer& operator=(const RayTracer&) = delete;

    // Closest hit along unit direction `dir` in (tnear, tfar).
    Hit intersect(const glm::vec3& origin, const glm::vec3& dir, float tfar = kInfinity,
                  float tnear = 0.0f, RayCallSite caller = RayCallSite::here()) const;
    // True when anything blocks the open segment (tnear, tfar).
    bool occluded(const glm::vec3& origin, const glm::vec3& dir, float tfar, float tnear = 0.0f,
                  RayCallSite caller = RayCallSite::here()) const;

    // Packet of 16 occlusion rays; valid[i] = −1 for active lanes, anything
    // else (0) for inactive ones. Blocked active lanes get tfar = −∞; inactive lanes come
    // back exactly as given (header comment). `coherent` hints Embree that
    // the rays are coherent (same origin region, similar directions).
    void occluded16(const int* valid, RayPacket16& rays, bool coherent,
                    RayCallSite caller = RayCallSite::here()) const;
    // Packet of 16 closest-hit rays (valid as for occluded16): the hits of
    // the active lanes (HitPacket16); inactive lanes come back as given with
    // no hit. The same hits as intersect() one ray at a time (Embree's
    // packet and single-ray kernels agree).
    void intersect16(const int* valid, HitPacket16& packet, bool coherent,
                     RayCallSite caller = RayCallSite::here()) const;
    // Stream of n occlusion rays (Embree's rtcOccluded1M); every ray is
    // active (an empty ray is skipped).
    void occludedStream(Ray* rays, size_t n, bool coherent,
                        RayCallSite caller = RayCallSite::here()) const;

    // RELUME_EMBREE_ISA from the environment ("" when unset).
    static std::string embreeIsaFromEnvironment();
    // The RELUME_EMBREE_ISA values this CPU can run, "native" aside, lowest first.
    static std::vector<std::string> embreeIsasOfThisCpu();
    // What this device was asked for: "native" or the RELUME_EMBREE_ISA value.
    const std::string& embreeIsa() const { return embreeIsa_; }
    // Whether Embree traces 16-wide packets natively here (AVX-512): without,
    // rtcOccluded16 goes through its ray-stream filter, which ignores the mask.
    bool nativePackets16() const;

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
    // ray is the empty ray (tnear kEmptyRayTnear, tfar 0, direction the
    // unnormalised offset to b): nothing can block it and Embree skips it.
    Ray shadowRay(const glm::vec3& a, const glm::vec3& na, const glm::vec3& b) const;
    // Whether surface point a (normal na) sees point b. b is a surface point
    // with normal nb, or a free point (a light) when nb is zero.
    bool visible(const glm::vec3& a, const glm::vec3& na, const glm::vec3& b,
                 const glm::vec3& nb = glm::vec3(0.0f),
                 RayCallSite caller = RayCallSite::here()) const;

    size_t triangleCount() const { return triangleCount_; }

  private:
    // The occlusion ray from `from` (already off its surface) towards `to`,
    // stopping ε short of it; the empty ray within ε.
    Ray rayBetween(const glm::vec3& from, const glm::vec3& to) const;
    struct Impl;
    std::unique_ptr<Impl> impl_;
    std::string embreeIsa_;
    float epsilon_ = 0.0f;
    size_t triangleCount_ = 0;
};

}  // namespace relume
