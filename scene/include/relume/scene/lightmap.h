// The texels of a lightmap atlas on the scene's surfaces: which triangle and
// point each texel of a W × H atlas stands for, from the scene's lightmap UVs
// (Scene::lightmapTexcoords, TEXCOORD_1). The records a bake that stores light
// per texel needs (position and normal to gather at), and a player looks up
// through the same UVs at a camera ray's hit.
//
// UV space is glTF's: (0, 0) the atlas' top-left corner, u to the right, v
// down; texel (x, y) covers [x, x + 1) / W × [y, y + 1) / H and stands for its
// centre. A texel whose centre lies in a triangle's UV image is that
// triangle's (the top-left rule on shared edges, so that each centre has one
// owner); texels within `paddingTexels` of a covered one take the nearest
// point of the neighbour's triangle (dilation), so that a bilinear lookup
// next to a chart's edge finds light, not black.
//
// Small triangles: a triangle of non-zero UV area whose image holds no texel
// centre claims the texel containing its UV centroid when no triangle covers
// that texel (its point: the centroid, barycentrics (1/3, 1/3)), so that every
// chart owns at least one texel. This runs after the covering pass and before
// dilation; the lowest triangle index wins a texel two such triangles share.
// Then every texel that a triangle's UV image overlaps (with positive area)
// and nothing claimed yet is that triangle's, at its point nearest the
// texel's centre (the overlap rule, before dilation): the texel under every
// point of a chart is the chart's, so a chart thinner than a texel is the
// chart's along its whole length.
#pragma once

#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

namespace relume {

class Scene;

struct LightmapTexel {
    static constexpr uint32_t kNone = 0xFFFFFFFFu;
    uint32_t triangle = kNone;    // kNone: no surface (outside every chart and its padding)
    bool padding = false;         // a dilated texel: its centre lies outside the triangle
    glm::vec2 barycentric{0.0f};  // (b1, b2) of the point on `triangle` (vertex 0: 1 − b1 − b2)
    glm::vec3 positionWorld{0.0f};  // that point, scene units
    glm::vec3 normalWorld{0.0f};    // the triangle's unit geometric normal (winding's side)
};

struct LightmapTexels {
    uint32_t width = 0, height = 0;
    std::vector<LightmapTexel> texels;  // row-major, y · width + x
    uint64_t covered = 0;               // texels whose centre lies in a triangle
    uint64_t padded = 0;                // texels filled by dilation
    uint64_t overlapping = 0;   // centres inside two or more triangles' UV images (charts overlap)
    uint64_t smallClaimed = 0;  // texels claimed by the small-triangle rule (not in `covered`)
    uint64_t overlapClaimed = 0;  // texels claimed by the overlap rule (marked `padding`)
    const LightmapTexel& at(uint32_t x, uint32_t y) const {
        return texels[static_cast<size_t>(y) * width + x];
    }
};

// The largest atlas side accepted (texels).
inline constexpr uint32_t kMaxLightmapSide = 16384;

// Rasterises the scene's lightmap UVs into a width × height atlas with
// `paddingTexels` rings of dilation. Throws std::invalid_argument for a scene
// without lightmap UVs, a side of 0 or beyond kMaxLightmapSide, or padding
// beyond 64, and UsageError (core/memory.h) where the texels (42 bytes each)
// would not fit the machine's memory budget. Overlapping charts are counted
// (LightmapTexels::overlapping; the lowest triangle index keeps the texel), not refused: the caller
// decides. Zero-area triangles in UV space cover nothing. Thread-safe.
LightmapTexels rasterizeLightmap(const Scene& scene, uint32_t width, uint32_t height,
                                 uint32_t paddingTexels = 2);

// The same with the per-vertex lightmap UVs given (e.g. LightmapAtlas::texcoords,
// relume/scene/atlas.h) instead of Scene::lightmapTexcoords: texcoords.size()
// must equal Scene::positionsWorld.size(), else std::invalid_argument. The
// other errors as above. Thread-safe.
LightmapTexels rasterizeLightmap(const Scene& scene, const std::vector<glm::vec2>& texcoords,
                                 uint32_t width, uint32_t height, uint32_t paddingTexels = 2);

}  // namespace relume
