// Primary visibility by rasterisation: for every camera sample of an image,
// the nearest triangle along the sample's ray, found with a depth buffer
// instead of a BVH, and the exact hit on it. A surface cache's camera pass
// (SurfaceFrames) traces one ray per sample from one origin: on a CPU
// without 16-wide Embree packets a rasteriser finds the same triangles in a
// fraction of Embree's time (docs/benchmarks.md, relume-bench-player --walk).
//
// The sample at image position (x, y) (pixels, y down) sees along
// CameraRays::direction(x, y): in camera space (inverse(worldFromCamera) ·
// (p − eye)) a point q projects to
//   x = (1 + q.x / (d tan(fov/2) aspect)) W / 2,  y = (1 − q.y / (d tan(fov/2))) H / 2,
// d = −q.z its depth, exactly the inverse of that direction. Triangles are
// clipped to d ≥ near (1e-6 of the scene's diagonal), set up in double
// precision, and a sample is covered when its three edge functions are
// positive (ties to the edge whose normal points right, or down: a sample on
// a shared edge belongs to one of its triangles). 1/d is affine in the image,
// so the depth test compares it per sample. Both sides of a triangle are
// drawn (a camera sees back faces too). Where two triangles cover a sample at
// the same depth the lower index wins. Each band of rows draws its
// triangles front to back, each row's span of a triangle in one branch-free
// loop (an AVX2 kernel, four samples a step, where the CPU has it: the same
// IEEE operations, so the same triangles bit for bit). A band's tile of 16
// columns whose samples all hold a triangle nearer than a triangle's
// nearest corner is skipped for that triangle (most of a walk's drawing, a
// scene's hidden rooms): it could win none of them, so the triangles are
// the same as when every tile is drawn.
//
// Agreement with RayTracer::intersect (tests/player/visibility_raster_test):
// the same triangle for every sample but those within rounding of an edge,
// where both hits lie on the edge, and the same hit on it (hitOn).
#pragma once

#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

#include "relume/core/simd.h"
#include "relume/scene/camera.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/scene.h"

namespace relume {

namespace rasterdetail {
struct ScreenTriangle;  // a triangle set up for the depth test (visibility_raster.cpp)
}

class VisibilityRaster {
  public:
    static constexpr uint32_t kNone = 0xFFFFFFFFu;
    // Whether the depth test skips a triangle's tiles that nearer triangles
    // already hide (the same triangles either way: Draw is the reference
    // the tests hold Skip to).
    enum class HiddenTiles { Skip, Draw };

    // Keeps a reference to `scene` (its world positions, 3 per triangle),
    // which must outlive the raster.
    explicit VisibilityRaster(const Scene& scene);
    ~VisibilityRaster();

    // triangles[(y W + x) S + k] := the nearest triangle that the ray through
    // (x + offsets[..].x, y + offsets[..].y) meets, or kNone; offsets in
    // [0, 1)², one per sample, in the same order. Both arrays hold W H S
    // entries (caller-owned). Runs tbb::parallel_for (call it inside the
    // arena it should use); not thread-safe (one caller: it keeps its depth
    // buffer and triangle lists from image to image, so that a walk allocates
    // nothing once they have grown). Throws std::invalid_argument for a
    // non-positive size or a camera whose worldFromCamera is singular.
    // The depth test runs an AVX2 kernel where the CPU has it and `simd`
    // allows it (core/simd.h), the portable loop otherwise: the same
    // triangles bit for bit.
    void render(const Camera& camera, int width, int height, int samplesPerPixel,
                const glm::vec2* offsets, uint32_t* triangles, SimdLimit simd = simdLimit(),
                HiddenTiles hiddenTiles = HiddenTiles::Skip);
    // How many (triangle, tile) pairs the last render skipped as hidden.
    uint64_t skippedTileDraws() const { return skippedTileDraws_; }

    // The hit of the ray from `origin` along unit `dir` on `triangle`, as
    // RayTracer::intersect reports it (t, barycentrics of vertices 1 and 2,
    // the unit geometric normal as wound: (p1 − p0) × (p2 − p0)), in float
    // as Embree computes it; barycentrics a rounding outside the triangle (a
    // sample on its edge) are clamped onto it. found is false when the ray
    // runs parallel to the triangle's plane or meets it behind the origin.
    Hit hitOn(uint32_t triangle, const glm::vec3& origin, const glm::vec3& dir) const;

  private:
    using ScreenTriangle = rasterdetail::ScreenTriangle;
    struct Edges {
        glm::vec3 p0, e1, e2;  // p1 − p0, p2 − p0
        glm::vec3 normal;      // unit e1 × e2
    };
    const Scene& scene_;
    float near_;
    std::vector<Edges> edges_;                         // per triangle
    std::vector<std::vector<ScreenTriangle>> chunks_;  // per chunk of scene triangles
    struct BandEntry {  // a band's triangle, its sort key held here (no pointer chased)
        double nearest;
        uint32_t triangle;
        const ScreenTriangle* screen;
    };
    std::vector<std::vector<BandEntry>> bands_;
    std::vector<float> depth_;  // per sample: 1/d of the nearest triangle so far
    std::vector<double> sampleX_, sampleY_;  // per sample: its image position
    // Per band and tile of kTilePixels columns: a lower bound of its samples'
    // 1/d, and whether a triangle was drawn into it since the bound was taken.
    std::vector<float> tileFloor_;
    std::vector<uint8_t> tileStale_;
    std::vector<uint64_t> skippedPerBand_;
    uint64_t skippedTileDraws_ = 0;
};

}  // namespace relume
