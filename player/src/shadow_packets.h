// Shadow rays in packets of 16 for the player's direct layers (CachePlayer's
// and SurfaceFrames'): private to relume::player.
#pragma once

#include <cstddef>

#include <glm/glm.hpp>

#include "relume/core/image.h"
#include "relume/scene/ray_tracer.h"

namespace relume::playerdetail {

// Shadow rays in packets of 16 (coherent: they converge on a light), each
// adding its value to its pixel of `image` when unoccluded; the last packet
// is traced when the object goes out of scope.
class ShadowPackets {
  public:
    ShadowPackets(const RayTracer& tracer, ImageRGB& image) : tracer_(tracer), image_(image) {
        packet_.reset();
    }
    ~ShadowPackets() {
        if (lanes_ > 0) flush();
    }
    ShadowPackets(const ShadowPackets&) = delete;
    ShadowPackets& operator=(const ShadowPackets&) = delete;
    void add(const Ray& ray, size_t pixel, const glm::vec3& value) {
        // RayPacket16::set, inline (it runs once per shadow ray): the fields
        // reset() leaves for every lane (time, mask, id, flags) stay.
        const int l = lanes_;
        packet_.orgX[l] = ray.orgX, packet_.orgY[l] = ray.orgY, packet_.orgZ[l] = ray.orgZ;
        packet_.dirX[l] = ray.dirX, packet_.dirY[l] = ray.dirY, packet_.dirZ[l] = ray.dirZ;
        packet_.tnear[l] = ray.tnear, packet_.tfar[l] = ray.tfar;
        pixel_[lanes_] = pixel;
        value_[lanes_] = value;
        if (++lanes_ == 16) flush();
    }

  private:
    void flush() {
        int valid[16];
        for (int l = 0; l < 16; ++l) valid[l] = l < lanes_ ? -1 : 0;
        tracer_.occluded16(valid, packet_, true);
        for (int l = 0; l < lanes_; ++l)
            if (packet_.tfar[l] >= 0.0f) image_.pixels[pixel_[l]] += value_[l];
        lanes_ = 0;
    }
    const RayTracer& tracer_;
    ImageRGB& image_;
    RayPacket16 packet_;
    size_t pixel_[16];
    glm::vec3 value_[16];
    int lanes_ = 0;
};

}  // namespace relume::playerdetail
