#include "relume/player/visibility_raster.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <fmt/format.h>
#include <tbb/parallel_for.h>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include "relume/core/cpu.h"
#include "relume/core/simd.h"

namespace relume {

// A triangle as the depth test draws it: set up once per image, in pixels.
struct rasterdetail::ScreenTriangle {
    double a[3], b[3], c[3];  // edge i: a x + b y + c, positive inside
    double inverseA[3];       // 1 / a (0 where a is 0): the rows' spans
    bool tie[3];              // a sample exactly on edge i is inside
    bool narrow;              // under kNarrowPixels wide: its rows test its bounds whole
    bool cullable;            // its 1/d well conditioned: a tile's depth floor may skip it
    double da, db, dc;        // 1/d = da x + db y + dc
    double nearest;           // the largest 1/d of its corners
    int x0, y0, x1, y1;       // pixel bounds, inclusive, clamped to the image
    uint32_t triangle;
};

namespace {

using rasterdetail::ScreenTriangle;

constexpr size_t kChunkTriangles = 4096;  // scene triangles set up per task
constexpr int kBandRows = 16;             // image rows per depth-test task
constexpr int kNarrowPixels = 8;          // a triangle this wide tests its bounds' rows whole
constexpr int kTilePixels = 16;           // a band's tiles, each with its depth floor
// A triangle whose corners' largest 1/d, raised by this factor, lies below
// every 1/d a tile holds wins none of its samples (see render, step 3).
constexpr double kCullMargin = 1.0 + 0x1p-16;

using dvec3 = glm::dvec3;

// Row y's span [from, to] of pixels: those whose square [x, x + 1) ×
// [y, y + 1) reaches every edge's positive side (a pixel of margin each way
// for rounding); false when none does. A narrow triangle's rows take its
// bounds whole (the depth test rejects what it does not cover): cheaper
// than their spans. Only a bound: the depth test decides.
inline bool spanOf(const ScreenTriangle& t, int y, int& fromX, int& toX) {
    double from = t.x0, to = t.x1;
    if (!t.narrow)
        for (int i = 0; i < 3; ++i) {
            const double yb = y + (t.b[i] > 0.0 ? 1.0 : 0.0);
            const double rest = t.b[i] * yb + t.c[i];
            if (t.a[i] > 0.0)
                from = std::max(from, std::floor(-rest * t.inverseA[i] - 1.0));
            else if (t.a[i] < 0.0)
                to = std::min(to, std::ceil(-rest * t.inverseA[i]));
            else if (rest < 0.0)
                return false;
        }
    if (from > to) return false;
    fromX = static_cast<int>(from), toX = static_cast<int>(to);
    return true;
}

// The depth test of triangle t over rows yFrom..yTo: where it covers a
// sample nearer than what the sample holds, it takes the sample (px, py:
// the samples' image positions, W pixels of S samples a row). Branch-free
// per sample, so that the AVX2 kernel below does exactly these IEEE
// operations in this order (no FMA) and the two agree bit for bit.
struct DepthTarget {
    const double* px;
    const double* py;
    float* depth;
    uint32_t* triangles;
    size_t width, spp;
};

void drawRowsPortable(const ScreenTriangle& t, int yFrom, int yTo, int clipFrom, int clipTo,
                      const DepthTarget& d) {
    for (int row = yFrom; row <= yTo; ++row) {
        int fromX, toX;
        if (!spanOf(t, row, fromX, toX)) continue;
        fromX = std::max(fromX, clipFrom), toX = std::min(toX, clipTo);
        if (fromX > toX) continue;
        const size_t rowStart = static_cast<size_t>(row) * d.width;
        const size_t end = (rowStart + static_cast<size_t>(toX) + 1) * d.spp;
        for (size_t j = (rowStart + static_cast<size_t>(fromX)) * d.spp; j < end; ++j) {
            const double x = d.px[j], y = d.py[j];
            const auto invDepth = static_cast<float>(t.da * x + t.db * y + t.dc);
            const float nearest = d.depth[j];
            const uint32_t current = d.triangles[j];
            bool win = invDepth > nearest || (invDepth == nearest && t.triangle < current);
            for (int i = 0; i < 3; ++i) {
                const double e = t.a[i] * x + t.b[i] * y + t.c[i];
                win = win && (t.tie[i] ? e >= 0.0 : e > 0.0);
            }
            d.depth[j] = win ? invDepth : nearest;
            d.triangles[j] = win ? t.triangle : current;
        }
    }
}

#if defined(__x86_64__)
// Four samples a step in double lanes; the float depth and the triangle
// compared widened exactly to double (the order of floats, and of 32-bit
// integers shifted by 2^31, survives the widening). A step whose samples
// all hold a nearer triangle (most, drawn front to back) skips the edges;
// a span's last one to three samples are a masked step.
__attribute__((target("avx2"))) void drawRowsAvx2(const ScreenTriangle& t, int yFrom, int yTo,
                                                  int clipFrom, int clipTo, const DepthTarget& d) {
    const __m256d da = _mm256_set1_pd(t.da), db = _mm256_set1_pd(t.db), dc = _mm256_set1_pd(t.dc);
    __m256d a[3], b[3], c[3];
    for (int i = 0; i < 3; ++i)
        a[i] = _mm256_set1_pd(t.a[i]), b[i] = _mm256_set1_pd(t.b[i]), c[i] = _mm256_set1_pd(t.c[i]);
    const __m128i sign = _mm_set1_epi32(static_cast<int>(0x80000000u));
    const __m128i id = _mm_set1_epi32(static_cast<int>(t.triangle));
    const __m256d idShifted = _mm256_cvtepi32_pd(_mm_xor_si128(id, sign));
    const __m256i lowHalves = _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6);
    const __m256i laneIndex = _mm256_setr_epi64x(0, 1, 2, 3);
    const __m256d zero = _mm256_setzero_pd();
    for (int row = yFrom; row <= yTo; ++row) {
        int fromX, toX;
        if (!spanOf(t, row, fromX, toX)) continue;
        fromX = std::max(fromX, clipFrom), toX = std::min(toX, clipTo);
        if (fromX > toX) continue;
        const size_t rowStart = static_cast<size_t>(row) * d.width;
        const size_t end = (rowStart + static_cast<size_t>(toX) + 1) * d.spp;
        for (size_t j = (rowStart + static_cast<size_t>(fromX)) * d.spp; j < end; j += 4) {
            const bool full = j + 4 <= end;
            // Lane l takes part when j + l < end (64- and 32-bit masks).
            const __m256i lane64 =
                _mm256_cmpgt_epi64(_mm256_set1_epi64x(static_cast<int64_t>(end - j)), laneIndex);
            const __m128i lane32 =
                _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(lane64, lowHalves));
            const __m256d x =
                full ? _mm256_loadu_pd(d.px + j) : _mm256_maskload_pd(d.px + j, lane64);
            const __m256d y =
                full ? _mm256_loadu_pd(d.py + j) : _mm256_maskload_pd(d.py + j, lane64);
            const __m128 invDepth = _mm256_cvtpd_ps(
                _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(da, x), _mm256_mul_pd(db, y)), dc));
            const __m128 nearest =
                full ? _mm_loadu_ps(d.depth + j) : _mm_maskload_ps(d.depth + j, lane32);
            const __m128i current =
                full ? _mm_loadu_si128(reinterpret_cast<const __m128i*>(d.triangles + j))
                     : _mm_maskload_epi32(reinterpret_cast<const int*>(d.triangles + j), lane32);
            const __m256d inv = _mm256_cvtps_pd(invDepth), near = _mm256_cvtps_pd(nearest);
            const __m256d currentShifted = _mm256_cvtepi32_pd(_mm_xor_si128(current, sign));
            __m256d win =
                _mm256_or_pd(_mm256_cmp_pd(inv, near, _CMP_GT_OQ),
                             _mm256_and_pd(_mm256_cmp_pd(inv, near, _CMP_EQ_OQ),
                                           _mm256_cmp_pd(idShifted, currentShifted, _CMP_LT_OQ)));
            win = _mm256_and_pd(win, _mm256_castsi256_pd(lane64));
            if (_mm256_movemask_pd(win) == 0) continue;
            for (int i = 0; i < 3; ++i) {
                const __m256d e = _mm256_add_pd(
                    _mm256_add_pd(_mm256_mul_pd(a[i], x), _mm256_mul_pd(b[i], y)), c[i]);
                win = _mm256_and_pd(win, t.tie[i] ? _mm256_cmp_pd(e, zero, _CMP_GE_OQ)
                                                  : _mm256_cmp_pd(e, zero, _CMP_GT_OQ));
            }
            // The four 64-bit lanes' masks as four 32-bit ones.
            const __m128i win32 = _mm256_castsi256_si128(
                _mm256_permutevar8x32_epi32(_mm256_castpd_si256(win), lowHalves));
            if (full) {
                _mm_storeu_ps(d.depth + j,
                              _mm_blendv_ps(nearest, invDepth, _mm_castsi128_ps(win32)));
                _mm_storeu_si128(reinterpret_cast<__m128i*>(d.triangles + j),
                                 _mm_blendv_epi8(current, id, win32));
            } else {
                _mm_maskstore_ps(d.depth + j, win32, invDepth);
                _mm_maskstore_epi32(reinterpret_cast<int*>(d.triangles + j), win32, id);
            }
        }
    }
}
#endif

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

VisibilityRaster::~VisibilityRaster() = default;

void VisibilityRaster::render(const Camera& camera, int width, int height, int samplesPerPixel,
                              const glm::vec2* offsets, uint32_t* triangles, SimdLimit simd,
                              HiddenTiles hiddenTiles) {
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
            t.narrow = t.x1 - t.x0 < kNarrowPixels;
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
            // Culled by a tile's floor only where 1/d's plane is well
            // conditioned: at least a pixel across and not a sliver
            // (|area2| ≥ 10⁻³ extent²), so that its value at any covered
            // sample stays within 10⁻⁸ of its corners' (far below kCullMargin).
            const double extent = std::max(maxX - minX, maxY - minY);
            t.cullable = extent >= 1.0 && std::fabs(area2) >= 1e-3 * extent * extent;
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
                bands_[static_cast<size_t>(b)].push_back(BandEntry{t.nearest, t.triangle, &t});

    // 3. The depth test, per sample, over each row's span of each triangle.
    const auto spp = static_cast<size_t>(samplesPerPixel);
    const auto W = static_cast<size_t>(width);
    const size_t sampleCount = W * static_cast<size_t>(height) * spp;
    depth_.resize(sampleCount);
    sampleX_.resize(sampleCount);
    sampleY_.resize(sampleCount);
    // The AVX2 kernel (core/cpu.h's rule for relume's AVX2 kernels) unless capped.
    [[maybe_unused]] const bool avx2 = simd != SimdLimit::Scalar && cpu::hasAvx2Fma();
    const size_t tilesPerRow = (W + kTilePixels - 1) / kTilePixels;
    tileFloor_.resize(static_cast<size_t>(bandCount) * tilesPerRow);
    tileStale_.resize(tileFloor_.size());
    skippedPerBand_.resize(static_cast<size_t>(bandCount));
    const bool skip = hiddenTiles == HiddenTiles::Skip;
    tbb::parallel_for(0, bandCount, [&](int b) {
        const int y0 = b * kBandRows, y1 = std::min(height, y0 + kBandRows) - 1;
        const size_t first = static_cast<size_t>(y0) * W * spp;
        const size_t last = (static_cast<size_t>(y1) + 1) * W * spp;
        std::fill(depth_.begin() + static_cast<std::ptrdiff_t>(first),
                  depth_.begin() + static_cast<std::ptrdiff_t>(last), 0.0f);
        std::fill(triangles + first, triangles + last, kNone);
        // The band's samples' image positions, exact in double.
        double* px = sampleX_.data();
        double* py = sampleY_.data();
        for (size_t i = first, y = static_cast<size_t>(y0); y <= static_cast<size_t>(y1); ++y)
            for (size_t x = 0; x < W; ++x)
                for (size_t k = 0; k < spp; ++k, ++i) {
                    px[i] = static_cast<double>(x) + static_cast<double>(offsets[i].x);
                    py[i] = static_cast<double>(y) + static_cast<double>(offsets[i].y);
                }
        // Front to back (the nearest corner first): a hidden sample then
        // keeps its nearer triangle.
        std::vector<BandEntry>& list = bands_[static_cast<size_t>(b)];
        std::sort(list.begin(), list.end(), [](const BandEntry& p, const BandEntry& q) {
            return p.nearest != q.nearest ? p.nearest > q.nearest : p.triangle < q.triangle;
        });
        const DepthTarget target{px, py, depth_.data(), triangles, W, spp};
        // Each tile of the band (kTilePixels columns) keeps a floor: a lower
        // bound of the 1/d its samples hold. 1/d only grows, so a floor once
        // taken stays a bound; it is taken again, lazily, when a tile drawn
        // into is next asked. A cullable triangle (1/d at a covered sample at
        // most its corners' largest, within rounding) whose largest 1/d,
        // raised by kCullMargin, lies below a tile's floor wins none of the
        // tile's samples (no tie either): the tile is skipped, and the
        // triangles come out the same as when every tile is drawn.
        float* floor = tileFloor_.data() + static_cast<size_t>(b) * tilesPerRow;
        uint8_t* stale = tileStale_.data() + static_cast<size_t>(b) * tilesPerRow;
        std::fill(floor, floor + tilesPerRow, 0.0f);
        std::fill(stale, stale + tilesPerRow, uint8_t{0});
        uint64_t& skipped = skippedPerBand_[static_cast<size_t>(b)];
        skipped = 0;
        auto floorOf = [&](int tile) {
            if (stale[tile]) {
                const size_t from = static_cast<size_t>(tile) * kTilePixels;
                const size_t to = std::min(W, from + kTilePixels);
                float m = std::numeric_limits<float>::infinity();
                for (int row = y0; row <= y1; ++row) {
                    const float* depth = depth_.data() + (static_cast<size_t>(row) * W) * spp;
                    for (size_t j = from * spp; j < to * spp; ++j) m = depth[j] < m ? depth[j] : m;
                }
                floor[tile] = m;
                stale[tile] = 0;
            }
            return floor[tile];
        };
        auto draw = [&](const ScreenTriangle& t, int yFrom, int yTo, int clipFrom, int clipTo) {
#if defined(__x86_64__)
            if (avx2) {
                drawRowsAvx2(t, yFrom, yTo, clipFrom, clipTo, target);
                return;
            }
#endif
            drawRowsPortable(t, yFrom, yTo, clipFrom, clipTo, target);
        };
        for (const BandEntry& entry : list) {
            const ScreenTriangle& t = *entry.screen;
            const int yFrom = std::max(t.y0, y0), yTo = std::min(t.y1, y1);
            const int firstTile = t.x0 / kTilePixels, lastTile = t.x1 / kTilePixels;
            const bool cullable = skip && t.cullable;
            const double reach = t.nearest * kCullMargin;
            // Runs of tiles not culled, each drawn clipped to its columns.
            int run = -1;
            for (int tile = firstTile; tile <= lastTile + 1; ++tile) {
                const bool hidden =
                    tile <= lastTile && cullable && reach < static_cast<double>(floorOf(tile));
                skipped += hidden;
                const bool drawn = tile <= lastTile && !hidden;
                if (drawn) {
                    if (run < 0) run = tile;
                    stale[tile] = 1;
                    continue;
                }
                if (run >= 0)
                    draw(t, yFrom, yTo, std::max(t.x0, run * kTilePixels),
                         std::min(t.x1, tile * kTilePixels - 1));
                run = -1;
            }
        }
    });
    skippedTileDraws_ = 0;
    for (const uint64_t n : skippedPerBand_) skippedTileDraws_ += n;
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
