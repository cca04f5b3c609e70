#include "relume/transport/surface.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include <fmt/format.h>

#include "relume/scene/error.h"
#include "relume/scene/scene.h"

namespace relume {
namespace {

uint32_t roundUpToTiles(double side) {
    const double tiles = std::ceil(side / 32.0);
    return static_cast<uint32_t>(std::max(1.0, tiles)) * 32u;
}

// The file's lightmap UVs as an atlas: their charts, a square side from the
// texel size (the mean scale √(world area / UV area) over the scene) or the
// budget, and that mean scale per texel.
SurfaceTexels fromFileUvs(const Scene& scene, double texelSize, uint64_t texelBudget) {
    SurfaceTexels s;
    s.uvsFromFile = true;
    const std::vector<glm::vec2>& uv = scene.lightmapTexcoords;
    double worldArea = 0.0, uvArea = 0.0;
    for (size_t t = 0; t < scene.triangleCount(); ++t) {
        for (int k = 0; k < 3; ++k) {
            const glm::vec2 p = uv[3 * t + static_cast<size_t>(k)];
            if (!(p.x >= 0.0f && p.x <= 1.0f && p.y >= 0.0f && p.y <= 1.0f))
                throw SceneError(scene.sourcePath, fmt::format("TEXCOORD_1 of triangle {}", t),
                                 fmt::format("({:g}, {:g}) lies outside [0, 1]²: a lightmap "
                                             "atlas must lie within it",
                                             p.x, p.y));
        }
        const glm::vec3* v = &scene.positionsWorld[3 * t];
        worldArea += 0.5 * double{glm::length(glm::cross(v[1] - v[0], v[2] - v[0]))};
        const glm::dvec2 a(uv[3 * t]), b(uv[3 * t + 1]), c(uv[3 * t + 2]);
        uvArea += 0.5 * std::abs((b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x));
    }
    if (!(uvArea > 0.0) || !(worldArea > 0.0))
        throw SceneError(scene.sourcePath, "TEXCOORD_1",
                         "the lightmap UVs cover no area: no texel would lie on a surface");
    const double unitsPerUv = std::sqrt(worldArea / uvArea);  // scene units per UV unit
    const uint32_t side = texelSize > 0.0 ? roundUpToTiles(unitsPerUv / texelSize)
                                          : roundUpToTiles(std::sqrt(double(texelBudget)));
    if (side > kMaxLightmapSide)
        throw std::invalid_argument(fmt::format(
            "a {}-texel atlas side for the file's lightmap UVs: at most {} (a texel size of at "
            "least {:g} scene units)",
            side, kMaxLightmapSide, unitsPerUv / kMaxLightmapSide));
    s.atlas.width = s.atlas.height = side;
    s.atlas.texcoords = uv;
    s.atlas.chartOfTriangle = chartsOfTexcoords(scene, uv);
    for (uint32_t c : s.atlas.chartOfTriangle)
        s.atlas.chartCount = std::max(s.atlas.chartCount, c + 1);
    s.texelSizeWorld = static_cast<float>(unitsPerUv / side);
    return s;
}

}  // namespace

SurfaceTexels makeSurfaceTexels(const Scene& scene, double texelSize, uint64_t texelBudget) {
    if (!(texelSize >= 0.0) || !std::isfinite(texelSize))
        throw std::invalid_argument(fmt::format("texel size {:g}: must be > 0", texelSize));
    if (texelSize == 0.0 && texelBudget < 1024)
        throw std::invalid_argument(
            fmt::format("a texel budget of {}: at least 1024 (one 32x32 tile)", texelBudget));
    if (scene.triangleCount() == 0)
        throw SceneError(scene.sourcePath, "meshes", "no triangles: no surface to hold texels");
    SurfaceTexels s;
    if (!scene.lightmapTexcoords.empty()) {
        s = fromFileUvs(scene, texelSize, texelBudget);
    } else {
        AtlasOptions options;
        options.texelSize = static_cast<float>(texelSize);
        options.texelBudget = texelSize > 0.0 ? 0 : texelBudget;
        options.paddingTexels = kSurfacePaddingTexels;
        s.atlas = makeLightmapAtlas(scene, options);
        s.texelSizeWorld = s.atlas.texelSize;
    }
    s.texels = rasterizeLightmap(scene, s.atlas.texcoords, s.atlas.width, s.atlas.height,
                                 kSurfacePaddingTexels);
    return s;
}

GBuffer surfaceGBuffer(const Scene& scene, const SurfaceTexels& surface) {
    GBuffer g;
    g.width = static_cast<int>(surface.texels.width);
    g.height = static_cast<int>(surface.texels.height);
    g.samplesPerPixel = 1;
    g.samples.resize(surface.texels.texels.size());
    for (size_t i = 0; i < g.samples.size(); ++i) {
        const LightmapTexel& t = surface.texels.texels[i];
        if (t.triangle == LightmapTexel::kNone) continue;
        GBufferSample& out = g.samples[i];
        out.position = t.positionWorld;
        out.normal = out.geometricNormal = t.normalWorld;
        out.albedo = scene.albedo(t.triangle, t.barycentric.x, t.barycentric.y);
    }
    return g;
}

cache::SurfaceAtlasSetup surfaceAtlasRecords(const SurfaceTexels& surface) {
    cache::SurfaceAtlasSetup r;
    const LightmapAtlas& a = surface.atlas;
    r.atlas.triangleCount = static_cast<uint32_t>(a.chartOfTriangle.size());
    r.atlas.chartCount = a.chartCount;
    r.atlas.paddingTexels = kSurfacePaddingTexels;
    r.atlas.flags = surface.uvsFromFile ? cache::kAtlasFlagUvsFromFile : 0;
    r.atlas.texelSizeWorld = surface.texelSizeWorld;
    r.triangles.resize(a.chartOfTriangle.size());
    for (size_t t = 0; t < r.triangles.size(); ++t) {
        for (int k = 0; k < 3; ++k) {
            r.triangles[t].uv[k][0] = a.texcoords[3 * t + static_cast<size_t>(k)].x;
            r.triangles[t].uv[k][1] = a.texcoords[3 * t + static_cast<size_t>(k)].y;
        }
        r.triangles[t].chart = a.chartOfTriangle[t];
    }
    return r;
}

}  // namespace relume
