#include "relume/player/visibility_raster.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>
#include <tbb/parallel_for.h>

namespace relume {
namespace {

constexpr size_t kChunkTriangles = 4096;  // scene triangles set up per task
constexpr int kBandRows = 16;             // image rows per depth-test task

using dvec3 = glm::dvec3;

}  // namespace

VisibilityRaster::VisibilityRaster(const Scene& scene)
    : scene_(scene), near_(1e-6f * std::max(scene.bounds.diagonal(), 1e-3f)) {
    edges_.resize(scene.triangleCount());
    for (size_t t = 0; t < edges_.size(); ++t) {
        const glm::vec3* v = &scene.positionsWorld[3 * t];
        Edges& g = edges_[t];
        g.p0 = v[0], g.e1 = v[1] - v[0], g.e2 = v[2] - v[0];
        // Double precision: a sliver's cross product cancels in float.
        const glm::dvec3 n = glm::cross(glm::dvec3(g.e1), glm::dvec3(g.e2));
        const double length = glm::length(n);
        g.normal = length > 0.0 ? glm::vec3(n / length) : glm::vec3(0.0f, 0.0f, 1.0f);
    }
}

void VisibilityRaster::render(const Camera& camera, int width, int height, int samplesPerPixel,
                              const glm::vec2* offsets, uint32_t* triangles) {
    if (width < 1 || height < 1 || samplesPerPixel < 1)
        throw std::invalid_argument(
            fmt::format("a {}x{} raster at {} samples per pixel", width, height, samplesPerPixel));
    const glm::dmat3 worldFromCamera(camera.worldFromCamera);
    if (!(std::fabs(glm::determinant(worldFromCamera)) > 1e-12))
        throw std::invalid_argument("a camera whose worldFromCamera is singular");
    const glm::dmat3 cameraFromWorld = glm::inverse(worldFromCamera);
    const dvec3 eye(camera.eyeWorld);
    const double tanHalf = std::tan(0.5 * static_cast<double>(camera.yfovRad));
    const double w = width, h = height, aspect = w / h;
    const double nearDepth = near_;
    const size_t triangleCount = scene_.triangleCount();
    const size_t chunkCount = (triangleCount + kChunkTriangles - 1) / kChunkTriangles;
    chunks_.resize(chunkCount);

    // 1. Every triangle in camera space, clipped to d ≥ near, projected and
    // set up: its edge functions, its 1/d plane and its pixel bounds.
    tbb::parallel_for(size_t{0}, chunkCount, [&](size_t chunk) {
        std::vector<ScreenTriangle>& out = chunks_[chunk];
        out.clear();
        // One screen triangle of the clipped polygon: camera-space corners.
        auto setUp = [&](const dvec3* q, uint32_t triangle) {
            double sx[3], sy[3], invDepth[3];
            for (int i = 0; i < 3; ++i) {
                const double d = -q[i].z;
                invDepth[i] = 1.0 / d;
                sx[i] = (1.0 + q[i].x / (d * tanHalf * aspect)) * 0.5 * w;
                sy[i] = (1.0 - q[i].y / (d * tanHalf)) * 0.5 * h;
            }
            const double minX = std::min({sx[0], sx[1], sx[2]}),
                         maxX = std::max({sx[0], sx[1], sx[2]});
            const double minY = std::min({sy[0], sy[1], sy[2]}),
                         maxY = std::max({sy[0], sy[1], sy[2]});
            // Samples of pixel x lie in [x, x + 1).
            if (maxX < 0.0 || maxY < 0.0 || minX >= w || minY >= h) return;
            ScreenTriangle t;
            t.x0 = static_cast<int>(std::floor(std::max(minX, 0.0)));
            t.x1 = static_cast<int>(std::floor(std::min(maxX, w - 1.0)));
            t.y0 = static_cast<int>(std::floor(std::max(minY, 0.0)));
            t.y1 = static_cast<int>(std::floor(std::min(maxY, h - 1.0)));
            // Edge i runs from corner i + 1 to corner i + 2: E_i(p) = e × (p − start).
            double area2 = 0.0;
            for (int i = 0; i < 3; ++i) {
                const int j = (i + 1) % 3, k = (i + 2) % 3;
                const double ex = sx[k] - sx[j], ey = sy[k] - sy[j];
                t.a[i] = -ey;
                t.b[i] = ex;
                t.c[i] = ey * sx[j] - ex * sy[j];
            }
            area2 = t.a[0] * sx[0] + t.b[0] * sy[0] + t.c[0];
            if (!(std::fabs(area2) > 1e-12 * std::max(1.0, (maxX - minX) * (maxY - minY))))
                return;  // seen edge-on: it covers no sample
            const double sign = area2 > 0.0 ? 1.0 : -1.0;
            t.da = t.db = t.dc = 0.0;
            for (int i = 0; i < 3; ++i) {
                t.a[i] *= sign, t.b[i] *= sign, t.c[i] *= sign;
                t.tie[i] = t.a[i] > 0.0 || (t.a[i] == 0.0 && t.b[i] > 0.0);
                t.inverseA[i] = t.a[i] != 0.0 ? 1.0 / t.a[i] : 0.0;
                const double wi = invDepth[i] / std::fabs(area2);  // barycentric i = E_i / |area2|
                t.da += t.a[i] * wi, t.db += t.b[i] * wi, t.dc += t.c[i] * wi;
            }
            t.triangle = triangle;
            t.nearest = std::max({invDepth[0], invDepth[1], invDepth[2]});
            out.push_back(t);
        };
        const size_t end = std::min(triangleCount, (chunk + 1) * kChunkTriangles);
        for (size_t tri = chunk * kChunkTriangles; tri < end; ++tri) {
            dvec3 q[3];
            int behind = 0;
            for (int i = 0; i < 3; ++i) {
                q[i] = cameraFromWorld * (dvec3(scene_.positionsWorld[3 * tri + i]) - eye);
                behind += -q[i].z < nearDepth;
            }
            if (behind == 3) continue;
            const auto id = static_cast<uint32_t>(tri);
            if (behind == 0) {
                setUp(q, id);
                continue;
            }
            // Sutherland–Hodgman against d = near: 3 or 4 corners, a fan.
            dvec3 poly[4];
            int n = 0;
            for (int i = 0; i < 3; ++i) {
                const dvec3& p = q[i];
                const dvec3& r = q[(i + 1) % 3];
                const double dp = -p.z - nearDepth, dr = -r.z - nearDepth;
                if (dp >= 0.0) poly[n++] = p;
                if ((dp >= 0.0) != (dr >= 0.0)) {
                    dvec3 x = p + (dp / (dp - dr)) * (r - p);
                    x.z = -nearDepth;  // exactly on the plane
                    poly[n++] = x;
                }
            }
            for (int i = 1; i + 1 < n; ++i) {
                const dvec3 corners[3] = {poly[0], poly[i], poly[i + 1]};
                setUp(corners, id);
            }
        }
    });

    // 2. Each band of rows takes the triangles that reach it.
    const int bandCount = (height + kBandRows - 1) / kBandRows;
    bands_.resize(static_cast<size_t>(bandCount));
    for (auto& band : bands_) band.clear();
    for (const std::vector<ScreenTriangle>& chunk : chunks_)
        for (const ScreenTriangle& t : chunk)
            for (int b = t.y0 / kBandRows; b <= t.y1 / kBandRows; ++b)
                bands_[static_cast<size_t>(b)].push_back(&t);

    // 3. The depth test, per sample.
    const auto spp = static_cast<size_t>(samplesPerPixel);
    const auto W = static_cast<size_t>(width);
    depth_.resize(W * static_cast<size_t>(height) * spp);
    tbb::parallel_for(0, bandCount, [&](int b) {
        const int y0 = b * kBandRows, y1 = std::min(height, y0 + kBandRows) - 1;
        const size_t first = static_cast<size_t>(y0) * W * spp;
        const size_t last = (static_cast<size_t>(y1) + 1) * W * spp;
        std::fill(depth_.begin() + static_cast<std::ptrdiff_t>(first),
                  depth_.begin() + static_cast<std::ptrdiff_t>(last), 0.0f);
        std::fill(triangles + first, triangles + last, kNone);
        float* depth = depth_.data();
        // Front to back (the nearest corner first): a hidden sample then
        // fails its depth test before its edge tests.
        std::vector<const ScreenTriangle*>& list = bands_[static_cast<size_t>(b)];
        std::sort(list.begin(), list.end(), [](const ScreenTriangle* p, const ScreenTriangle* q) {
            return p->nearest != q->nearest ? p->nearest > q->nearest : p->triangle < q->triangle;
        });
        for (const ScreenTriangle* tp : list) {
            const ScreenTriangle& t = *tp;
            for (int y = std::max(t.y0, y0); y <= std::min(t.y1, y1); ++y) {
                // The row's span: pixels whose square [x, x + 1) × [y, y + 1)
                // reaches every edge's positive side (a pixel of margin each
                // way for rounding).
                double from = t.x0, to = t.x1;
                bool empty = false;
                for (int i = 0; i < 3; ++i) {
                    const double yb = y + (t.b[i] > 0.0 ? 1.0 : 0.0);
                    const double rest = t.b[i] * yb + t.c[i];
                    if (t.a[i] > 0.0)
                        from = std::max(from, std::floor(-rest * t.inverseA[i] - 1.0));
                    else if (t.a[i] < 0.0)
                        to = std::min(to, std::ceil(-rest * t.inverseA[i]));
                    else if (rest < 0.0)
                        empty = true;
                }
                if (empty || from > to) continue;
                for (int x = static_cast<int>(from); x <= static_cast<int>(to); ++x) {
                    const size_t base = (static_cast<size_t>(y) * W + static_cast<size_t>(x)) * spp;
                    for (size_t k = 0; k < spp; ++k) {
                        const glm::vec2 o = offsets[base + k];
                        const double px = x + static_cast<double>(o.x),
                                     py = y + static_cast<double>(o.y);
                        const auto invDepth = static_cast<float>(t.da * px + t.db * py + t.dc);
                        const float nearest = depth[base + k];
                        if (!(invDepth > nearest ||
                              (invDepth == nearest && t.triangle < triangles[base + k])))
                            continue;
                        bool inside = true;
                        for (int i = 0; i < 3; ++i) {
                            const double e = t.a[i] * px + t.b[i] * py + t.c[i];
                            inside &= e > 0.0 || (e == 0.0 && t.tie[i]);
                        }
                        if (!inside) continue;
                        depth[base + k] = invDepth;
                        triangles[base + k] = t.triangle;
                    }
                }
            }
        }
    });
}

Hit VisibilityRaster::hitOn(uint32_t triangle, const glm::vec3& origin,
                            const glm::vec3& dir) const {
    // Möller–Trumbore: origin + t dir = (1 − b1 − b2) p0 + b1 p1 + b2 p2.
    const Edges& g = edges_[triangle];
    const glm::vec3 pv = glm::cross(dir, g.e2);
    const float det = glm::dot(g.e1, pv);
    Hit hit;
    if (!(std::fabs(det) > 0.0f)) return hit;
    const float inv = 1.0f / det;
    const glm::vec3 tv = origin - g.p0;
    float b1 = glm::dot(tv, pv) * inv;
    const glm::vec3 qv = glm::cross(tv, g.e1);
    float b2 = glm::dot(dir, qv) * inv;
    const float t = glm::dot(g.e2, qv) * inv;
    if (!(t > 0.0f)) return hit;
    b1 = std::max(b1, 0.0f), b2 = std::max(b2, 0.0f);
    if (b1 + b2 > 1.0f) {
        const float s = 1.0f / (b1 + b2);
        b1 *= s, b2 *= s;
    }
    hit.found = true;
    hit.t = t;
    hit.triangle = triangle;
    hit.b1 = b1;
    hit.b2 = b2;
    hit.geometricNormal = g.normal;
    return hit;
}

}  // namespace relume
