#include "relume/scene/lightmap.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "relume/core/memory.h"
#include "relume/scene/scene.h"

namespace relume {

namespace {

using glm::dvec2;

double cross2(const dvec2& a, const dvec2& b) {
    return a.x * b.y - a.y * b.x;
}

// One of two triangles sharing an edge owns a centre on it: the edge's
// direction d (in the triangle's positive orientation) and −d give opposite
// answers.
bool ownsEdge(const dvec2& d) {
    return d.y > 0 || (d.y == 0 && d.x > 0);
}

// The barycentrics (b1, b2) of the point of triangle p0 p1 p2 (texel units,
// area2 = cross(p1 − p0, p2 − p0) ≠ 0) nearest to c.
dvec2 nearestBarycentric(const dvec2 p[3], double area2, const dvec2& c) {
    // Inside: the barycentrics themselves (either orientation).
    const double b1 = cross2(p[0] - p[2], c - p[2]) / area2;
    const double b2 = cross2(p[1] - p[0], c - p[0]) / area2;
    if (b1 >= 0 && b2 >= 0 && b1 + b2 <= 1) return {b1, b2};
    // Outside: the nearest point of the three edges.
    double best = 1e300;
    dvec2 result(0.0);
    for (int e = 0; e < 3; ++e) {
        const dvec2 a = p[e], b = p[(e + 1) % 3];
        const dvec2 ab = b - a;
        const double len2 = glm::dot(ab, ab);
        const double t = len2 > 0 ? std::clamp(glm::dot(c - a, ab) / len2, 0.0, 1.0) : 0.0;
        const dvec2 q = a + t * ab;
        const double d2 = glm::dot(c - q, c - q);
        if (d2 < best) {
            best = d2;
            // Weights of vertex e and e + 1 along the edge: 1 − t and t.
            double w[3] = {0, 0, 0};
            w[e] = 1 - t;
            w[(e + 1) % 3] = t;
            result = {w[1], w[2]};
        }
    }
    return result;
}

}  // namespace

LightmapTexels rasterizeLightmap(const Scene& scene, uint32_t width, uint32_t height,
                                 uint32_t paddingTexels) {
    if (scene.lightmapTexcoords.size() != scene.positionsWorld.size() ||
        scene.lightmapTexcoords.empty())
        throw std::invalid_argument(scene.sourcePath +
                                    ": the scene has no lightmap UVs (TEXCOORD_1 on every "
                                    "primitive)");
    return rasterizeLightmap(scene, scene.lightmapTexcoords, width, height, paddingTexels);
}

namespace {

// Whether triangle p (texel units) and texel (x, y)'s square, shrunk by a
// billionth of a texel (touching is not overlapping), overlap: no separating
// axis among the square's two and the triangle's three edge normals.
bool overlapsTexel(const dvec2 p[3], uint32_t x, uint32_t y) {
    constexpr double kShrink = 1e-9;
    const dvec2 lo(x + kShrink, y + kShrink), hi(x + 1 - kShrink, y + 1 - kShrink);
    if (std::max({p[0].x, p[1].x, p[2].x}) <= lo.x || std::min({p[0].x, p[1].x, p[2].x}) >= hi.x ||
        std::max({p[0].y, p[1].y, p[2].y}) <= lo.y || std::min({p[0].y, p[1].y, p[2].y}) >= hi.y)
        return false;
    const dvec2 corners[4] = {lo, {hi.x, lo.y}, hi, {lo.x, hi.y}};
    for (int e = 0; e < 3; ++e) {
        const dvec2 d = p[(e + 1) % 3] - p[e];
        const dvec2 n(-d.y, d.x);
        double tMin = 1e300, tMax = -1e300, sMin = 1e300, sMax = -1e300;
        for (int k = 0; k < 3; ++k) {
            const double t = glm::dot(n, p[k]);
            tMin = std::min(tMin, t), tMax = std::max(tMax, t);
        }
        for (const dvec2& q : corners) {
            const double v = glm::dot(n, q);
            sMin = std::min(sMin, v), sMax = std::max(sMax, v);
        }
        if (sMax <= tMin || sMin >= tMax) return false;
    }
    return true;
}

}  // namespace

LightmapTexels rasterizeLightmap(const Scene& scene, const std::vector<glm::vec2>& texcoords,
                                 uint32_t width, uint32_t height, uint32_t paddingTexels) {
    if (texcoords.size() != scene.positionsWorld.size())
        throw std::invalid_argument(
            scene.sourcePath + ": " + std::to_string(texcoords.size()) + " lightmap UVs for " +
            std::to_string(scene.positionsWorld.size()) + " vertices: one per vertex needed");
    if (width == 0 || height == 0 || width > kMaxLightmapSide || height > kMaxLightmapSide)
        throw std::invalid_argument("lightmap size " + std::to_string(width) + "×" +
                                    std::to_string(height) + ": each side must be 1 to " +
                                    std::to_string(kMaxLightmapSide));
    if (paddingTexels > 64)
        throw std::invalid_argument("lightmap padding " + std::to_string(paddingTexels) +
                                    " texels: at most 64");
    requireMemory(
        static_cast<uint64_t>(width) * height * (sizeof(LightmapTexel) + 2), "lightmap size",
        "a " + std::to_string(width) + "×" + std::to_string(height) + " lightmap's texels");
    LightmapTexels out;
    out.width = width;
    out.height = height;
    out.texels.resize(static_cast<size_t>(width) * height);
    std::vector<uint8_t> claims(out.texels.size(), 0);
    const dvec2 scale(width, height);

    auto fill = [&](LightmapTexel& texel, uint32_t tri, const dvec2& b) {
        const glm::vec3* v = &scene.positionsWorld[3 * static_cast<size_t>(tri)];
        texel.triangle = tri;
        texel.barycentric = glm::vec2(b);
        texel.positionWorld = v[0] * static_cast<float>(1 - b.x - b.y) +
                              v[1] * static_cast<float>(b.x) + v[2] * static_cast<float>(b.y);
        texel.normalWorld = glm::normalize(glm::cross(v[1] - v[0], v[2] - v[0]));
    };
    auto uvOf = [&](uint32_t tri, dvec2 p[3]) {
        for (int k = 0; k < 3; ++k)
            p[k] = dvec2(texcoords[3 * static_cast<size_t>(tri) + k]) * scale;
        return cross2(p[1] - p[0], p[2] - p[0]);
    };

    const auto triangles = static_cast<uint32_t>(scene.triangleCount());
    std::vector<uint8_t> holdsCentre(triangles, 0);  // its UV image holds a texel centre
    for (uint32_t tri = 0; tri < triangles; ++tri) {
        dvec2 p[3];
        double area2 = uvOf(tri, p);
        if (!(std::abs(area2) > 0)) continue;  // no area in UV space
        const bool swapped = area2 < 0;
        if (swapped) {  // the positive orientation: p1 and p2 swapped, their weights with them
            std::swap(p[1], p[2]);
            area2 = -area2;
        }
        const double x0 = std::min({p[0].x, p[1].x, p[2].x}),
                     x1 = std::max({p[0].x, p[1].x, p[2].x});
        const double y0 = std::min({p[0].y, p[1].y, p[2].y}),
                     y1 = std::max({p[0].y, p[1].y, p[2].y});
        const auto first = [](double v, uint32_t n) {
            return static_cast<uint32_t>(std::clamp(std::floor(v - 0.5), 0.0, double(n - 1)));
        };
        for (uint32_t y = first(y0, height); y <= first(y1 + 1, height); ++y)
            for (uint32_t x = first(x0, width); x <= first(x1 + 1, width); ++x) {
                const dvec2 c(x + 0.5, y + 0.5);
                // Edge functions, each the area opposite a vertex: inside where
                // all are positive, or zero on an edge this triangle owns.
                bool inside = true;
                double w[3];
                for (int e = 0; e < 3 && inside; ++e) {
                    const dvec2 a = p[(e + 1) % 3], b = p[(e + 2) % 3];
                    w[e] = cross2(b - a, c - a);
                    inside = w[e] > 0 || (w[e] == 0 && ownsEdge(b - a));
                }
                if (!inside) continue;
                holdsCentre[tri] = 1;
                const size_t at = static_cast<size_t>(y) * width + x;
                if (claims[at] < 255) ++claims[at];
                if (claims[at] == 2) ++out.overlapping;
                if (claims[at] != 1) continue;
                // Barycentrics of the original vertex order.
                const double l1 = w[1] / area2, l2 = w[2] / area2;
                fill(out.texels[at], tri, swapped ? dvec2(l2, l1) : dvec2(l1, l2));
                ++out.covered;
            }
    }

    // The small-triangle rule: a triangle of UV area holding no centre claims
    // the texel containing its UV centroid (p0 + p1 + p2) / 3, if still free.
    for (uint32_t tri = 0; tri < triangles; ++tri) {
        if (holdsCentre[tri]) continue;
        dvec2 p[3];
        if (!(std::abs(uvOf(tri, p)) > 0)) continue;
        const dvec2 c = (p[0] + p[1] + p[2]) / 3.0;
        if (!(c.x >= 0 && c.y >= 0 && c.x < width && c.y < height)) continue;
        const size_t at =
            static_cast<size_t>(std::floor(c.y)) * width + static_cast<size_t>(std::floor(c.x));
        if (out.texels[at].triangle != LightmapTexel::kNone) continue;
        fill(out.texels[at], tri, dvec2(1.0 / 3.0));
        ++out.smallClaimed;
    }

    // The overlap rule: a texel that a triangle's UV image overlaps (with
    // positive area) but that nothing claimed yet is that triangle's (the
    // lowest index), at its point nearest the texel's centre. So the texel
    // under every point of a chart is the chart's, and a bilinear lookup there
    // always finds one: a chart thinner than a texel (a trim, a sliver between
    // centre rows) is the chart's along its whole length, not only at the
    // texels of its centroids.
    for (uint32_t tri = 0; tri < triangles; ++tri) {
        dvec2 p[3];
        const double area2 = uvOf(tri, p);
        if (!(std::abs(area2) > 0)) continue;
        const double x0 = std::min({p[0].x, p[1].x, p[2].x}),
                     x1 = std::max({p[0].x, p[1].x, p[2].x});
        const double y0 = std::min({p[0].y, p[1].y, p[2].y}),
                     y1 = std::max({p[0].y, p[1].y, p[2].y});
        const auto cell = [](double v, uint32_t n) {
            return static_cast<uint32_t>(std::clamp(std::floor(v), 0.0, double(n - 1)));
        };
        for (uint32_t y = cell(y0, height); y <= cell(y1, height); ++y)
            for (uint32_t x = cell(x0, width); x <= cell(x1, width); ++x) {
                const size_t at = static_cast<size_t>(y) * width + x;
                if (out.texels[at].triangle != LightmapTexel::kNone) continue;
                if (!overlapsTexel(p, x, y)) continue;
                const dvec2 c(x + 0.5, y + 0.5);
                fill(out.texels[at], tri, nearestBarycentric(p, area2, c));
                out.texels[at].padding = true;  // its centre lies outside the triangle
                ++out.overlapClaimed;
            }
    }

    // Dilation, ring by ring: an empty texel next to a filled one (8
    // neighbours, filled before this ring) takes the nearest point of the
    // neighbouring triangle nearest to its centre.
    std::vector<uint8_t> filled(out.texels.size());
    for (uint32_t ring = 0; ring < paddingTexels; ++ring) {
        for (size_t i = 0; i < filled.size(); ++i)
            filled[i] = out.texels[i].triangle != LightmapTexel::kNone;
        for (uint32_t y = 0; y < height; ++y)
            for (uint32_t x = 0; x < width; ++x) {
                const size_t at = static_cast<size_t>(y) * width + x;
                if (filled[at]) continue;
                const dvec2 c(x + 0.5, y + 0.5);
                double best = 1e300;
                uint32_t bestTri = LightmapTexel::kNone;
                dvec2 bestB(0.0);
                for (int dy = -1; dy <= 1; ++dy)
                    for (int dx = -1; dx <= 1; ++dx) {
                        const int nx = static_cast<int>(x) + dx, ny = static_cast<int>(y) + dy;
                        if ((dx == 0 && dy == 0) || nx < 0 || ny < 0 ||
                            nx >= static_cast<int>(width) || ny >= static_cast<int>(height))
                            continue;
                        const size_t n = static_cast<size_t>(ny) * width + static_cast<size_t>(nx);
                        if (!filled[n]) continue;
                        const uint32_t tri = out.texels[n].triangle;
                        dvec2 p[3];
                        const double area2 = uvOf(tri, p);
                        const dvec2 b = nearestBarycentric(p, area2, c);
                        const dvec2 q = p[0] * (1 - b.x - b.y) + p[1] * b.x + p[2] * b.y;
                        const double d2 = glm::dot(c - q, c - q);
                        if (d2 < best || (d2 == best && tri < bestTri)) {
                            best = d2;
                            bestTri = tri;
                            bestB = b;
                        }
                    }
                if (bestTri == LightmapTexel::kNone) continue;
                fill(out.texels[at], bestTri, bestB);
                out.texels[at].padding = true;
                ++out.padded;
            }
    }
    return out;
}

}  // namespace relume
