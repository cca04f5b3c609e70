// A lightmap atlas made for a scene without lightmap UVs (TEXCOORD_1): the
// triangles are grouped into charts, each chart is flattened and scaled to a
// texel size, and the charts are packed into one W × H atlas whose per-vertex
// UVs rasterizeLightmap (relume/scene/lightmap.h) takes.
//
// Charts: triangles connected by shared edges (vertices welded on exact
// positions) whose unit normals lie within maxChartAngleDeg of the chart's
// first triangle's normal (its seed: the lowest-index triangle of non-zero
// area in it). Each chart is projected orthographically onto the plane
// perpendicular to its area-weighted mean normal and rotated to its
// smallest-area bounding rectangle (over its convex hull's edge directions):
// within a chart, texel distance = projected world distance / texelSize, so
// a planar chart is mapped by a similarity. Charts are shelf-packed (sorted by
// height, the atlas about square), each in a rectangle of
// ceil(extent) + 2 · paddingTexels texels per side, its UV image
// paddingTexels in from every side: the texels whose centres the image holds
// have indices within [padding, padding + ceil(extent) − 1], so the
// rasterizer's dilation rings (paddingTexels around them) stay inside the
// rectangle and two charts never share a texel (their rings may touch; a
// lookup reads its own chart's texels alone).
//
// Zero-area triangles join a chart they share an edge with (zero UV area, so
// they cover no texel) or, isolated, get a chart of their own of a 1-texel
// footprint with all three UVs at its centre.
//
// Limitation: the cone rule keeps every triangle facing the projection plane
// (for maxChartAngleDeg < 45), but a chart that is not a heightfield over its
// plane (a spiral ramp) can still overlap itself; rasterizeLightmap counts
// such overlaps (LightmapTexels::overlapping).
#pragma once

#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

namespace relume {

class Scene;

struct AtlasOptions {
    float texelSize = 0.0f;       // scene units per texel side; 0: chosen from texelBudget
    uint64_t texelBudget = 0;     // total texels wanted (width × height) when texelSize is 0
    uint32_t paddingTexels = 2;   // the rasterizer's dilation rings; charts' UV images are
                                  // packed 2 · padding texels apart (at most 64)
    float maxChartAngleDeg = 40;  // a triangle joins a chart when its normal is within this
                                  // of the chart's first triangle's normal; [0, 90)
};

struct LightmapAtlas {
    uint32_t width = 0, height = 0;    // texels; both multiples of 32 (the cache's tile size)
    std::vector<glm::vec2> texcoords;  // per vertex, 3 per triangle, in [0,1], glTF UV convention
    std::vector<uint32_t> chartOfTriangle;
    uint32_t chartCount = 0;
    float texelSize =
        0;  // scene units per texel the charts were scaled with (0 when from the file)
};

// Makes the atlas (see above). With options.texelSize > 0 the charts are scaled
// with it; with texelSize 0 the largest texel count found with width × height
// ≤ texelBudget is used (texelSize searched in steps of 3 %). Throws
// std::invalid_argument naming the bad value for: texelSize ≤ 0 or not finite
// (0 is accepted only with a texelBudget), a budget below 1024 (one 32 × 32
// tile) or too small for the charts' padding, an atlas side beyond
// kMaxLightmapSide (the message says which texelSize would fit), a chart angle
// outside [0, 90) or a padding beyond 64. Deterministic; thread-safe.
LightmapAtlas makeLightmapAtlas(const Scene& scene, const AtlasOptions& options);

// The charts of given per-vertex UVs (e.g. the file's TEXCOORD_1): triangles
// connected by an edge whose two vertices have the same positions and the same
// UVs on both sides (exact comparison). Returns chartOfTriangle, charts numbered
// in the order of their lowest triangle index; count via max + 1. Throws
// std::invalid_argument when texcoords.size() ≠ positionsWorld.size().
// Thread-safe.
std::vector<uint32_t> chartsOfTexcoords(const Scene& scene,
                                        const std::vector<glm::vec2>& texcoords);

}  // namespace relume
