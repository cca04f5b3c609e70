#include "relume/scene/ray_tracer.h"

#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

#include <embree3/rtcore.h>

#include "relume/core/log.h"
#include "relume/scene/scene.h"

namespace relume {

static_assert(sizeof(Ray) == sizeof(RTCRay), "Ray must mirror RTCRay");
static_assert(sizeof(RayPacket16) == sizeof(RTCRay16), "RayPacket16 must mirror RTCRay16");

namespace {

void embreeError(void*, RTCError code, const char* message) {
    log::error("Embree error " + std::to_string(static_cast<int>(code)) + ": " +
               (message ? message : ""));
}

}  // namespace

struct RayTracer::Impl {
    RTCDevice device = nullptr;
    RTCScene scene = nullptr;
    ~Impl() {
        if (scene) rtcReleaseScene(scene);
        if (device) rtcReleaseDevice(device);
    }
};

RayTracer::RayTracer(const Scene& scene) : impl_(std::make_unique<Impl>()) {
    impl_->device = rtcNewDevice("verbose=0");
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

Hit RayTracer::intersect(const glm::vec3& origin, const glm::vec3& dir, float tfar,
                         float tnear) const {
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

bool RayTracer::occluded(const glm::vec3& origin, const glm::vec3& dir, float tfar,
                         float tnear) const {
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

void RayTracer::occluded16(const int* valid, RayPacket16& rays, bool coherent) const {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    if (coherent) context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    // Embree requires the mask aligned like the packet (64 bytes); callers
    // need not know that.
    alignas(64) int mask[16];
    std::memcpy(mask, valid, sizeof mask);
    rtcOccluded16(mask, impl_->scene, &context, reinterpret_cast<RTCRay16*>(&rays));
}

void RayTracer::occludedStream(Ray* rays, size_t n, bool coherent) const {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    if (coherent) context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    rtcOccluded1M(impl_->scene, &context, reinterpret_cast<RTCRay*>(rays), static_cast<unsigned>(n),
                  sizeof(Ray));
}

void RayPacket16::reset() {
    for (int l = 0; l < 16; ++l)
        tnear[l] = 0.0f, time[l] = 0.0f, mask[l] = ~0u, id[l] = 0, flags[l] = 0;
}

void RayPacket16::set(int lane, const Ray& r) {
    orgX[lane] = r.orgX, orgY[lane] = r.orgY, orgZ[lane] = r.orgZ, tnear[lane] = r.tnear;
    dirX[lane] = r.dirX, dirY[lane] = r.dirY, dirZ[lane] = r.dirZ, time[lane] = r.time;
    tfar[lane] = r.tfar, mask[lane] = r.mask, id[lane] = r.id, flags[lane] = r.flags;
}

Ray RayTracer::shadowRay(const glm::vec3& a, const glm::vec3& na, const glm::vec3& b) const {
    const glm::vec3 from = offsetAlong(a, na, b - a);
    const glm::vec3 seg = b - from;
    const float dist = glm::length(seg);
    // Stop ε short of the target so that nothing at the light itself blocks.
    const float tfar = dist - epsilon_;
    if (!(tfar > 0.0f))
        return Ray{from.x, from.y, from.z, 0.0f, 0.0f, 0.0f, 1.0f, 0.0f, 0.0f, ~0u, 0, 0};
    const glm::vec3 dir = seg / dist;
    return Ray{from.x, from.y, from.z, 0.0f, dir.x, dir.y, dir.z, 0.0f, tfar, ~0u, 0, 0};
}

bool RayTracer::visible(const glm::vec3& a, const glm::vec3& na, const glm::vec3& b,
                        const glm::vec3& nb) const {
    glm::vec3 d = b - a;
    if (!(glm::dot(nb, nb) > 0.0f)) {
        Ray r = shadowRay(a, na, b);
        return !(r.tfar > 0.0f) ||
               !occluded({r.orgX, r.orgY, r.orgZ}, {r.dirX, r.dirY, r.dirZ}, r.tfar);
    }
    glm::vec3 from = offsetAlong(a, na, d);
    glm::vec3 to = offsetAlong(b, nb, -d);
    glm::vec3 seg = to - from;
    float dist = glm::length(seg);
    if (!(dist > 0.0f)) return true;
    // Stop ε short of the target so that the target's own surface never blocks.
    float tfar = dist - epsilon_;
    if (tfar <= 0.0f) return true;
    return !occluded(from, seg / dist, tfar);
}

}  // namespace relume
