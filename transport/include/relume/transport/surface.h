// A surface cache's texels (relume-precompute --surface): a lightmap atlas on
// the scene's surfaces, whose texels stand in for a screen's pixels. Every
// tree's image then holds the irradiance E_s at each texel's surface point
// (GatherSettings::irradiance) instead of the radiance a camera sees, so any
// camera can play it: L_indirect(x) = (ρ(x)/π) · Σ_s W(s) E_s(uv(x)).
//
// The atlas is the file's own lightmap UVs (TEXCOORD_1) when every primitive
// has them, else relume's (scene/atlas.h: planar charts, packed). Texels are
// gathered on the front side of their triangle (glTF's counter-clockwise
// winding), the side the file's normals face.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "relume/cache_format/writer.h"
#include "relume/scene/atlas.h"
#include "relume/scene/gbuffer.h"
#include "relume/scene/lightmap.h"

namespace relume {

class Scene;

// Dilation rings around every chart: a bilinear lookup at a chart's edge
// reads texels that are the chart's own surface. One ring holds every tap of
// a point in a chart's triangles next to a covered texel (the player's
// lookup drops taps of other charts and falls back to the chart's nearest
// texel within two), and a GPU's bilinear filter of an exported lightmap
// reads no other chart's. (Two rings, with charts 6 texels apart, made
// pandora's atlas at 10 cm 3.75 M texels instead of 2.68 M.)
inline constexpr uint32_t kSurfacePaddingTexels = 1;

// The atlas and its texels, with what the cache records of them.
struct SurfaceTexels {
    LightmapAtlas atlas;       // per-vertex UVs, charts, W × H (multiples of 32)
    LightmapTexels texels;     // what each texel stands for
    bool uvsFromFile = false;  // the scene's TEXCOORD_1
    float texelSizeWorld = 0;  // scene units per texel side (the file's: the mean over the area)
};

// The atlas of a surface build: `texelSize` scene units per texel (> 0), or
// else about `texelBudget` texels in all (≥ 1024). The file's UVs keep their
// layout (an atlas of side ⌈√budget⌉ or ⌈mean scale / texelSize⌉, rounded up
// to 32); relume's own charts are scaled and packed to fit. Throws
// SceneError naming the file for lightmap UVs outside [0, 1] and
// std::invalid_argument (UsageError-worthy: the caller names its flag) for
// sizes the atlas cannot take. Deterministic: the same scene and sizes give
// the same atlas (a resume, an append and the player rebuild it).
SurfaceTexels makeSurfaceTexels(const Scene& scene, double texelSize, uint64_t texelBudget);

// One G-buffer sample per texel (samplesPerPixel 1): the texel's surface
// point, its triangle's front normal (as both normal and geometric normal),
// its albedo there; a texel of no surface is a miss.
GBuffer surfaceGBuffer(const Scene& scene, const SurfaceTexels& surface);

// The cache's ATLS and ATRI records of the atlas.
cache::SurfaceAtlasSetup surfaceAtlasRecords(const SurfaceTexels& surface);

}  // namespace relume
