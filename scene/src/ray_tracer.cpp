#include "relume/scene/ray_tracer.h"

#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <embree3/rtcore.h>

#include "relume/core/cpu.h"
#include "relume/core/log.h"
#include "relume/scene/scene.h"

namespace relume {

static_assert(sizeof(Ray) == sizeof(RTCRay), "Ray must mirror RTCRay");
static_assert(sizeof(RayPacket16) == sizeof(RTCRay16), "RayPacket16 must mirror RTCRay16");
static_assert(sizeof(HitPacket16) == sizeof(RTCRayHit16), "HitPacket16 must mirror RTCRayHit16");
static_assert(offsetof(HitPacket16, ngX) == offsetof(RTCRayHit16, hit.Ng_x));
static_assert(offsetof(HitPacket16, primID) == offsetof(RTCRayHit16, hit.primID));
static_assert(offsetof(HitPacket16, geomID) == offsetof(RTCRayHit16, hit.geomID));

namespace {

void embreeError(void*, RTCError code, const char* message) {
    log::error("Embree error " + std::to_string(static_cast<int>(code)) + ": " +
               (message ? message : ""));
}

#if defined(RELUME_CHECK_RAYS)
constexpr bool kCheckRays = true;
#else
constexpr bool kCheckRays = false;
#endif

// A ray that fails rayIsTraceable is relume's bug: no exception (queries run
// in hot loops, often inside TBB tasks), one line naming the caller, abort.
[[noreturn]] void untraceable(const RayCallSite& caller, const char* query, long lane, float ox,
                              float oy, float oz, float dx, float dy, float dz, float tnear,
                              float tfar) {
    std::fprintf(stderr,
                 "relume: internal error: %s:%d (%s) passed RayTracer::%s an untraceable ray"
                 " (lane %ld): origin (%g, %g, %g), direction (%g, %g, %g), tnear %g, tfar %g;"
                 " Embree needs |origin|, |direction| <= 1.844e18 and tnear, tfar not NaN\n",
                 caller.file, caller.line, caller.function, query, lane, static_cast<double>(ox),
                 static_cast<double>(oy), static_cast<double>(oz), static_cast<double>(dx),
                 static_cast<double>(dy), static_cast<double>(dz), static_cast<double>(tnear),
                 static_cast<double>(tfar));
    std::fflush(stderr);
    std::abort();
}

void checkRay(const RayCallSite& caller, const char* query, long lane, const glm::vec3& o,
              const glm::vec3& d, float tnear, float tfar) {
    if (!rayIsTraceable(o.x, o.y, o.z, d.x, d.y, d.z, tnear, tfar))
        untraceable(caller, query, lane, o.x, o.y, o.z, d.x, d.y, d.z, tnear, tfar);
}

// Bit l set when lane l is active (mask −1) and fails rayIsTraceable. Four
// lanes at a time in SSE2 (x86-64's baseline): a scalar loop here cost 14 %
// of a coherent gather (perf, cornell-moving-light --quality final).
unsigned untraceableActiveLanes(const int* mask, const RayPacket16& r) {
#if defined(__SSE2__)
    const __m128 large = _mm_set1_ps(kEmbreeLargestCoordinate);
    const __m128 magnitude = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
    auto within = [&](const float* v) {  // |v| <= L; false for NaN (ordered compare)
        return _mm_cmple_ps(_mm_and_ps(_mm_load_ps(v), magnitude), large);
    };
    unsigned bad = 0;
    for (int q = 0; q < 16; q += 4) {
        __m128 ok = _mm_and_ps(within(r.orgX + q), within(r.orgY + q));
        ok = _mm_and_ps(ok, within(r.orgZ + q));
        ok = _mm_and_ps(ok, _mm_and_ps(within(r.dirX + q), within(r.dirY + q)));
        ok = _mm_and_ps(ok, within(r.dirZ + q));
        ok = _mm_and_ps(ok, _mm_cmpord_ps(_mm_load_ps(r.tnear + q), _mm_load_ps(r.tfar + q)));
        const __m128 active = _mm_castsi128_ps(_mm_cmpeq_epi32(
            _mm_load_si128(reinterpret_cast<const __m128i*>(mask + q)), _mm_set1_epi32(-1)));
        bad |= static_cast<unsigned>(_mm_movemask_ps(_mm_andnot_ps(ok, active))) << q;
    }
    return bad;
#else
    unsigned bad = 0;
    for (int l = 0; l < 16; ++l)
        if (mask[l] == -1 && !rayIsTraceable(r.orgX[l], r.orgY[l], r.orgZ[l], r.dirX[l], r.dirY[l],
                                             r.dirZ[l], r.tnear[l], r.tfar[l]))
            bad |= 1u << l;
    return bad;
#endif
}

struct IsaChoice {
    const char* name;  // RELUME_EMBREE_ISA value, and Embree's own name
    bool (*cpuHas)();
};

constexpr IsaChoice kIsaChoices[] = {{"sse2", cpu::hasSse2},
                                     {"sse4.2", cpu::hasSse42},
                                     {"avx", cpu::hasAvx},
                                     {"avx2", cpu::hasAvx2Fma},
                                     {"avx512", cpu::hasAvx512Skx}};

// The device configuration for a RELUME_EMBREE_ISA value; throws on a name
// Embree does not know (it would silently fall back to SSE2) or an ISA this
// CPU lacks (Embree would run kernels the CPU cannot execute).
std::string deviceConfig(const std::string& isa) {
    if (isa.empty() || isa == "native") return "verbose=0";
    __builtin_cpu_init();
    for (const IsaChoice& c : kIsaChoices)
        if (isa == c.name) {
            if (!c.cpuHas())
                throw std::runtime_error("RELUME_EMBREE_ISA=" + isa +
                                         ": this CPU does not support " + isa);
            return std::string("verbose=0,max_isa=") + c.name;
        }
    throw std::runtime_error("RELUME_EMBREE_ISA=" + isa +
                             ": expected one of native, sse2, sse4.2, avx, avx2, avx512");
}

}  // namespace

std::string RayTracer::embreeIsaFromEnvironment() {
    const char* v = std::getenv("RELUME_EMBREE_ISA");
    return v ? std::string(v) : std::string();
}

struct RayTracer::Impl {
    RTCDevice device = nullptr;
    RTCScene scene = nullptr;
    ~Impl() {
        if (scene) rtcReleaseScene(scene);
        if (device) rtcReleaseDevice(device);
    }
};

std::vector<std::string> RayTracer::embreeIsasOfThisCpu() {
    __builtin_cpu_init();
    std::vector<std::string> isas;
    for (const IsaChoice& c : kIsaChoices)
        if (c.cpuHas()) isas.emplace_back(c.name);
    return isas;
}

bool RayTracer::nativePackets16() const {
    return rtcGetDeviceProperty(impl_->device, RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED) != 0;
}

RayTracer::RayTracer(const Scene& scene, const std::string& embreeIsa)
    : impl_(std::make_unique<Impl>()), embreeIsa_(embreeIsa.empty() ? "native" : embreeIsa) {
    const std::string config = deviceConfig(embreeIsa);
    impl_->device = rtcNewDevice(config.c_str());
    if (!impl_->device)
        throw std::runtime_error("cannot create an Embree device (error " +
                                 std::to_string(static_cast<int>(rtcGetDeviceError(nullptr))) +
                                 ")");
    rtcSetDeviceErrorFunction(impl_->device, embreeError, nullptr);
    impl_->scene = rtcNewScene(impl_->device);
    rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_HIGH);

    triangleCount_ = scene.triangleCount();
    RTCGeometry geom = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_TRIANGLE);
    // Embree reads vertices as float3 with a 12-byte stride; glm::vec3 is that.
    // It may read 16 bytes at the last vertex, so pad by copying into a buffer
    // Embree allocates (aligned and padded).
    auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(
        geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), 3 * triangleCount_));
    auto* indices = static_cast<unsigned*>(rtcSetNewGeometryBuffer(
        geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), triangleCount_));
    for (size_t i = 0; i < 3 * triangleCount_; ++i) {
        vertices[3 * i + 0] = scene.positionsWorld[i].x;
        vertices[3 * i + 1] = scene.positionsWorld[i].y;
        vertices[3 * i + 2] = scene.positionsWorld[i].z;
        indices[i] = static_cast<unsigned>(i);
    }
    rtcCommitGeometry(geom);
    rtcAttachGeometry(impl_->scene, geom);
    rtcReleaseGeometry(geom);
    rtcCommitScene(impl_->scene);

    const Bounds& b = scene.bounds;
    float maxAbs = std::fmax(glm::length(glm::max(glm::abs(b.min), glm::abs(b.max))), b.diagonal());
    epsilon_ = kSelfIntersectionScale * std::fmax(maxAbs, 1e-3f);
}

RayTracer::~RayTracer() = default;

Hit RayTracer::intersect(const glm::vec3& origin, const glm::vec3& dir, float tfar, float tnear,
                         RayCallSite caller) const {
    if (kCheckRays) checkRay(caller, "intersect", 0, origin, dir, tnear, tfar);
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    RTCRayHit rh;
    rh.ray.org_x = origin.x;
    rh.ray.org_y = origin.y;
    rh.ray.org_z = origin.z;
    rh.ray.dir_x = dir.x;
    rh.ray.dir_y = dir.y;
    rh.ray.dir_z = dir.z;
    rh.ray.tnear = tnear;
    rh.ray.tfar = tfar;
    rh.ray.time = 0.0f;
    rh.ray.mask = ~0u;
    rh.ray.id = 0;
    rh.ray.flags = 0;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(impl_->scene, &context, &rh);
    Hit hit;
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return hit;
    hit.found = true;
    hit.t = rh.ray.tfar;
    hit.triangle = rh.hit.primID;
    hit.b1 = rh.hit.u;
    hit.b2 = rh.hit.v;
    hit.geometricNormal = glm::normalize(glm::vec3(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z));
    return hit;
}

bool RayTracer::occluded(const glm::vec3& origin, const glm::vec3& dir, float tfar, float tnear,
                         RayCallSite caller) const {
    if (kCheckRays) checkRay(caller, "occluded", 0, origin, dir, tnear, tfar);
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    RTCRay ray;
    ray.org_x = origin.x;
    ray.org_y = origin.y;
    ray.org_z = origin.z;
    ray.dir_x = dir.x;
    ray.dir_y = dir.y;
    ray.dir_z = dir.z;
    ray.tnear = tnear;
    ray.tfar = tfar;
    ray.time = 0.0f;
    ray.mask = ~0u;
    ray.id = 0;
    ray.flags = 0;
    rtcOccluded1(impl_->scene, &context, &ray);
    return ray.tfar < 0.0f;
}

namespace {

// What occluded16 and intersect16 share: the mask aligned like the packet
// (64 bytes, as Embree requires; callers need not know that), the active
// lanes checked before Embree sees them, and the inactive lanes made empty
// for the call (Embree's stream filter, used where packets are not native,
// ignores the mask: header comment) and their interval put back by restore().
class PacketLanes {
  public:
    PacketLanes(const int* valid, RayPacket16& rays, const RayCallSite& caller, const char* query)
        : rays_(rays) {
        std::memcpy(mask, valid, sizeof mask);
        if (kCheckRays) {
            if (const unsigned bad = untraceableActiveLanes(mask, rays)) {
                const int l = __builtin_ctz(bad);
                untraceable(caller, query, l, rays.orgX[l], rays.orgY[l], rays.orgZ[l],
                            rays.dirX[l], rays.dirY[l], rays.dirZ[l], rays.tnear[l], rays.tfar[l]);
            }
        }
        for (int l = 0; l < 16; ++l) {
            savedTnear_[l] = rays.tnear[l], savedTfar_[l] = rays.tfar[l];
            if (!active(l)) rays.tnear[l] = kEmptyRayTnear, rays.tfar[l] = kEmptyRayTfar;
        }
    }
    bool active(int lane) const { return mask[lane] == -1; }
    void restore() {
        for (int l = 0; l < 16; ++l)
            if (!active(l)) rays_.tnear[l] = savedTnear_[l], rays_.tfar[l] = savedTfar_[l];
    }
    alignas(64) int mask[16];

  private:
    RayPacket16& rays_;
    alignas(64) float savedTnear_[16], savedTfar_[16];
};

}  // namespace

void RayTracer::occluded16(const int* valid, RayPacket16& rays, bool coherent,
                           RayCallSite caller) const {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    if (coherent) context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    PacketLanes lanes(valid, rays, caller, "occluded16");
    rtcOccluded16(lanes.mask, impl_->scene, &context, reinterpret_cast<RTCRay16*>(&rays));
    lanes.restore();
}

void RayTracer::intersect16(const int* valid, HitPacket16& packet, bool coherent,
                            RayCallSite caller) const {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    if (coherent) context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    PacketLanes lanes(valid, packet.ray, caller, "intersect16");
    for (int l = 0; l < 16; ++l) packet.geomID[l] = packet.instID[l] = HitPacket16::kNoHit16;
    rtcIntersect16(lanes.mask, impl_->scene, &context, reinterpret_cast<RTCRayHit16*>(&packet));
    lanes.restore();
    for (int l = 0; l < 16; ++l)
        if (!lanes.active(l)) packet.geomID[l] = HitPacket16::kNoHit16;
}

void RayTracer::occludedStream(Ray* rays, size_t n, bool coherent, RayCallSite caller) const {
    if (kCheckRays)
        for (size_t i = 0; i < n; ++i)
            if (!rayIsTraceable(rays[i]))
                untraceable(caller, "occludedStream", static_cast<long>(i), rays[i].orgX,
                            rays[i].orgY, rays[i].orgZ, rays[i].dirX, rays[i].dirY, rays[i].dirZ,
                            rays[i].tnear, rays[i].tfar);
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    if (coherent) context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    rtcOccluded1M(impl_->scene, &context, reinterpret_cast<RTCRay*>(rays), static_cast<unsigned>(n),
                  sizeof(Ray));
}

void RayPacket16::reset() {
    for (int l = 0; l < 16; ++l) {
        orgX[l] = 0.0f, orgY[l] = 0.0f, orgZ[l] = 0.0f, tnear[l] = 0.0f;
        dirX[l] = 0.0f, dirY[l] = 0.0f, dirZ[l] = 1.0f, time[l] = 0.0f;
        tfar[l] = 0.0f, mask[l] = ~0u, id[l] = 0, flags[l] = 0;
    }
}

void RayPacket16::set(int lane, const Ray& r) {
    orgX[lane] = r.orgX, orgY[lane] = r.orgY, orgZ[lane] = r.orgZ, tnear[lane] = r.tnear;
    dirX[lane] = r.dirX, dirY[lane] = r.dirY, dirZ[lane] = r.dirZ, time[lane] = r.time;
    tfar[lane] = r.tfar, mask[lane] = r.mask, id[lane] = r.id, flags[lane] = r.flags;
}

Ray RayTracer::rayBetween(const glm::vec3& from, const glm::vec3& to) const {
    const glm::vec3 seg = to - from;
    const float dist = glm::length(seg);
    // Stop ε short of the target so that nothing at the target itself blocks.
    const float tfar = dist - epsilon_;
    // The empty ray keeps the (short, unnormalised) offset as its direction:
    // finite for finite points, NaN for a NaN one, which the check then names.
    if (!(tfar > 0.0f))
        return Ray{from.x, from.y, from.z, kEmptyRayTnear, seg.x, seg.y, seg.z, 0.0f, kEmptyRayTfar,
                   ~0u,    0,      0};
    const glm::vec3 dir = seg / dist;
    return Ray{from.x, from.y, from.z, 0.0f, dir.x, dir.y, dir.z, 0.0f, tfar, ~0u, 0, 0};
}

Ray RayTracer::shadowRay(const glm::vec3& a, const glm::vec3& na, const glm::vec3& b) const {
    return rayBetween(offsetAlong(a, na, b - a), b);
}

bool RayTracer::visible(const glm::vec3& a, const glm::vec3& na, const glm::vec3& b,
                        const glm::vec3& nb, RayCallSite caller) const {
    const glm::vec3 d = b - a;
    // To a free point (a light) or to the other surface's side facing a.
    const Ray r = glm::dot(nb, nb) > 0.0f
                      ? rayBetween(offsetAlong(a, na, d), offsetAlong(b, nb, -d))
                      : shadowRay(a, na, b);
    if (!(r.tnear <= r.tfar)) {  // the empty ray: nothing can block it
        // Checked although not traced: a NaN point must not read as "visible".
        if (kCheckRays && !rayIsTraceable(r))
            untraceable(caller, "visible", 0, r.orgX, r.orgY, r.orgZ, r.dirX, r.dirY, r.dirZ,
                        r.tnear, r.tfar);
        return true;
    }
    return !occluded({r.orgX, r.orgY, r.orgZ}, {r.dirX, r.dirY, r.dirZ}, r.tfar, r.tnear, caller);
}

}  // namespace relume
