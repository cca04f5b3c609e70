#include "relume/player/surface_frames.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <numeric>
#include <stdexcept>

#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include "relume/cache_format/reader.h"
#include "relume/core/cpu.h"
#include "relume/core/error.h"
#include "relume/core/stopwatch.h"
#include "relume/player/playback.h"
#include "relume/scene/lightmap.h"
#include "relume/scene/lit_glb.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"
#include "shadow_packets.h"

namespace relume {

// One camera sample of the view: its hit, and the texels its indirect light is read from.
struct SurfaceSample {
    glm::vec3 position{0.0f};
    glm::vec3 normal{0.0f};        // facing the camera
    glm::vec3 albedoOverPi{0.0f};  // ρ(x)/π / S: the pixel's mean folded in
    uint32_t pixel = 0;
    bool front = false;  // the camera sees the triangle's front: its texels' side
};

namespace {

// Whether two surface points see each other over their front sides: the
// segment between the points lifted `lift` along their normals (scene units;
// RayTracer::visible pushes towards the other point instead, which for two
// points of one plane is a rounding's choice of side, and behind a wall lies
// the next room). Lifted half a texel, a chord across a convex crease of a
// chart (its normals within 40°) clears the surface it cuts under, while a
// wall standing on the chart, taller than that, still blocks it.
// The chord's occlusion ray, stopping ε short of the other end; the empty
// ray (nothing blocks it) when the points (nearly) coincide.
Ray liftedChord(const RayTracer& tracer, const glm::vec3& a, const glm::vec3& na,
                const glm::vec3& b, const glm::vec3& nb, float lift) {
    const float eps = tracer.epsilon();
    const glm::vec3 from = a + lift * na, to = b + lift * nb;
    const glm::vec3 d = to - from;
    const float length = glm::length(d);
    if (!(length > 2.0f * eps))
        return Ray{from.x, from.y, from.z, kEmptyRayTnear, 0.0f, 0.0f, 1.0f, 0.0f, kEmptyRayTfar,
                   ~0u,    0u,     0u};
    const glm::vec3 dir = d / length;
    return Ray{from.x, from.y, from.z, 0.0f, dir.x, dir.y, dir.z, 0.0f, length - eps, ~0u, 0u, 0u};
}

bool seeEachOther(const RayTracer& tracer, const glm::vec3& a, const glm::vec3& na,
                  const glm::vec3& b, const glm::vec3& nb, float lift) {
    const Ray r = liftedChord(tracer, a, na, b, nb, lift);
    if (!(r.tnear <= r.tfar)) return true;  // the empty ray
    return !tracer.occluded({r.orgX, r.orgY, r.orgZ}, {r.dirX, r.dirY, r.dirZ}, r.tfar);
}

#if defined(__x86_64__)
constexpr size_t kBlockLights = 8;  // shadeRow's AVX2 path: at most this many point lights

// Eight samples' irradiance from one point light and their shadow rays, as
// PunctualLight::irradianceAt and RayTracer::shadowRay compute them: the
// same IEEE operations in the same order (glm's dot: (x x + y y) + z z; no
// FMA), so the same values bit for bit. Lanes from `count` on repeat the
// block's last sample (the caller reads `count` lanes).
struct LitBlock {
    alignas(32) float irradiance[3][8];  // W/m², where lit
    alignas(32) float org[3][8];
    alignas(32) float dir[3][8];
    alignas(32) float tnear[8];
    alignas(32) float tfar[8];
    alignas(32) int lit[8];  // non-zero: irradiance > 0 in a channel, a ray to trace
};

__attribute__((target("avx2"))) void lightBlockAvx2(const SurfaceSample* samples, int count,
                                                    const PunctualLight& light, float epsilon,
                                                    LitBlock& out) {
    static_assert(sizeof(SurfaceSample) % sizeof(float) == 0);
    constexpr int kStride = sizeof(SurfaceSample) / sizeof(float);
    alignas(32) int index[8];
    for (int l = 0; l < 8; ++l) index[l] = std::min(l, count - 1) * kStride;
    const __m256i vindex = _mm256_load_si256(reinterpret_cast<const __m256i*>(index));
    const auto* base = reinterpret_cast<const float*>(samples);
    const float* position = base + offsetof(SurfaceSample, position) / sizeof(float);
    const float* normal = base + offsetof(SurfaceSample, normal) / sizeof(float);
    const __m256 px = _mm256_i32gather_ps(position, vindex, 4),
                 py = _mm256_i32gather_ps(position + 1, vindex, 4),
                 pz = _mm256_i32gather_ps(position + 2, vindex, 4);
    const __m256 nx = _mm256_i32gather_ps(normal, vindex, 4),
                 ny = _mm256_i32gather_ps(normal + 1, vindex, 4),
                 nz = _mm256_i32gather_ps(normal + 2, vindex, 4);
    const __m256 lx = _mm256_set1_ps(light.positionWorld.x),
                 ly = _mm256_set1_ps(light.positionWorld.y),
                 lz = _mm256_set1_ps(light.positionWorld.z);
    const __m256 zero = _mm256_setzero_ps();
    // irradianceAt: I (n·ω) / d², ω = (z − p) / d.
    const __m256 tx = _mm256_sub_ps(lx, px), ty = _mm256_sub_ps(ly, py), tz = _mm256_sub_ps(lz, pz);
    const __m256 d2 = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(tx, tx), _mm256_mul_ps(ty, ty)),
                                    _mm256_mul_ps(tz, tz));
    const __m256 dist = _mm256_sqrt_ps(d2);
    const __m256 nDotT = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(nx, tx), _mm256_mul_ps(ny, ty)),
                                       _mm256_mul_ps(nz, tz));
    const __m256 cosTheta = _mm256_div_ps(nDotT, dist);
    const __m256 facing = _mm256_and_ps(_mm256_cmp_ps(d2, zero, _CMP_GT_OQ),
                                        _mm256_cmp_ps(cosTheta, zero, _CMP_GT_OQ));
    const __m256 scale = _mm256_div_ps(cosTheta, d2);
    __m256 anyChannel = zero;
    for (int c = 0; c < 3; ++c) {
        const __m256 e = _mm256_and_ps(
            facing, _mm256_mul_ps(_mm256_set1_ps(light.intensityWattsPerSr[c]), scale));
        _mm256_store_ps(out.irradiance[c], e);
        anyChannel = _mm256_or_ps(anyChannel, _mm256_cmp_ps(e, zero, _CMP_GT_OQ));
    }
    // shadowRay: from p pushed ε to the side z lies on, towards z, ε short.
    const __m256 side = _mm256_blendv_ps(_mm256_set1_ps(-epsilon), _mm256_set1_ps(epsilon),
                                         _mm256_cmp_ps(nDotT, zero, _CMP_GE_OQ));
    const __m256 ox = _mm256_add_ps(px, _mm256_mul_ps(side, nx)),
                 oy = _mm256_add_ps(py, _mm256_mul_ps(side, ny)),
                 oz = _mm256_add_ps(pz, _mm256_mul_ps(side, nz));
    const __m256 sx = _mm256_sub_ps(lx, ox), sy = _mm256_sub_ps(ly, oy), sz = _mm256_sub_ps(lz, oz);
    const __m256 length = _mm256_sqrt_ps(_mm256_add_ps(
        _mm256_add_ps(_mm256_mul_ps(sx, sx), _mm256_mul_ps(sy, sy)), _mm256_mul_ps(sz, sz)));
    const __m256 tfar = _mm256_sub_ps(length, _mm256_set1_ps(epsilon));
    const __m256 traced = _mm256_cmp_ps(tfar, zero, _CMP_GT_OQ);  // else the empty ray
    _mm256_store_ps(out.org[0], ox);
    _mm256_store_ps(out.org[1], oy);
    _mm256_store_ps(out.org[2], oz);
    _mm256_store_ps(out.dir[0], _mm256_blendv_ps(sx, _mm256_div_ps(sx, length), traced));
    _mm256_store_ps(out.dir[1], _mm256_blendv_ps(sy, _mm256_div_ps(sy, length), traced));
    _mm256_store_ps(out.dir[2], _mm256_blendv_ps(sz, _mm256_div_ps(sz, length), traced));
    _mm256_store_ps(out.tnear, _mm256_blendv_ps(_mm256_set1_ps(kEmptyRayTnear), zero, traced));
    _mm256_store_ps(out.tfar, _mm256_blendv_ps(_mm256_set1_ps(kEmptyRayTfar), tfar, traced));
    _mm256_store_si256(reinterpret_cast<__m256i*>(out.lit), _mm256_castps_si256(anyChannel));
}
#endif

}  // namespace

struct SurfaceFrames::RowSamples {
    std::vector<SurfaceSample> samples;  // the row's hits, pixel-major
    std::vector<Taps> taps;              // each one's taps
    std::vector<SplitCheck> checks;      // the row's split taps, until traced
};

struct SurfaceFrames::ViewSamples {
    SurfaceView view;    // the view the samples below are made for
    bool valid = false;  // its offsets and (for the raster) triangles made
    bool raster = false;
    // Per image row, once the view is shown a second time (a still camera):
    // kept from view to view, the rows' capacity with them.
    bool kept = false;
    std::vector<RowSamples> rows;
    // A view shown once (a moving camera) makes each row into its thread's
    // scratch and shades it in the same task: the row's 76 bytes a sample
    // stay in the core's cache instead of going to memory and back.
    tbb::enumerable_thread_specific<RowSamples> scratch;
    // Per thread, the row being made: its samples' image positions and camera
    // rays' directions (not kept with a kept row).
    struct RowRays {
        std::vector<glm::vec2> positions;
        std::vector<glm::vec3> directions;
    };
    tbb::enumerable_thread_specific<RowRays> rowRays;
    std::vector<glm::vec2> offsets;  // per sample: its position in its pixel
    int offsetsWidth = -1, offsetsHeight = -1, offsetsSpp = -1;  // what they were made for
    uint64_t offsetsSeed = 0;
    std::vector<uint32_t> triangles;  // per sample: the raster's triangle
};

namespace {

bool sameView(const SurfaceView& a, const SurfaceView& b) {
    return a.width == b.width && a.height == b.height && a.samplesPerPixel == b.samplesPerPixel &&
           a.seed == b.seed && a.camera.eyeWorld == b.camera.eyeWorld &&
           a.camera.worldFromCamera == b.camera.worldFromCamera &&
           a.camera.yfovRad == b.camera.yfovRad && a.visibility == b.visibility;
}

}  // namespace

SurfaceFrames::SurfaceFrames(const CachePlayer& player) : player_(player) {
    const cache::ManifestView& m = player.reader().manifest();
    if (!m.surface())
        throw std::invalid_argument(player.reader().directory() +
                                    ": a screen cache plays its own camera only (a cache for "
                                    "any camera is built with relume-precompute --surface)");
    const Scene& scene = player.scene();
    if (m.atlasTriangles.size() != scene.triangleCount())
        throw FileError(player.reader().directory(), "section ATRI",
                        fmt::format("{} atlas triangles, but the scene has {}",
                                    m.atlasTriangles.size(), scene.triangleCount()));
    atlasWidth_ = static_cast<int>(player.reader().info().width);
    atlasHeight_ = static_cast<int>(player.reader().info().height);
    std::vector<glm::vec2> uvs(3 * scene.triangleCount());
    chartOfTriangle_.resize(scene.triangleCount());
    uvOfVertex_.resize(uvs.size());
    for (size_t t = 0; t < scene.triangleCount(); ++t) {
        const cache::AtlasTriangleRecord& r = m.atlasTriangles[t];
        chartOfTriangle_[t] = r.chart;
        for (size_t k = 0; k < 3; ++k) {
            uvs[3 * t + k] = glm::vec2(r.uv[k][0], r.uv[k][1]);
            uvOfVertex_[3 * t + k] = uvs[3 * t + k] * glm::vec2(static_cast<float>(atlasWidth_),
                                                                static_cast<float>(atlasHeight_));
        }
    }
    // Which chart each texel stands for: the bake's own rasterisation of the
    // same UVs (the texels it gathered at), so a lookup drops exactly the
    // texels of other charts.
    const LightmapTexels texels =
        rasterizeLightmap(scene, uvs, static_cast<uint32_t>(atlasWidth_),
                          static_cast<uint32_t>(atlasHeight_), m.atlas->paddingTexels);
    texelChart_.assign(texels.texels.size(), kNoChart);
    std::vector<uint8_t> interior(texels.texels.size(), 0);
    for (size_t i = 0; i < texels.texels.size(); ++i)
        if (texels.texels[i].triangle != LightmapTexel::kNone) {
            texelChart_[i] = chartOfTriangle_[texels.texels[i].triangle];
            interior[i] = texels.texels[i].padding ? 0 : 1;
        }
    findSplitTexels(interior);
}

void SurfaceFrames::findSplitTexels(const std::vector<uint8_t>& interior) {
    // A texel and its right or lower neighbour of the same chart that do not
    // see each other have geometry between them (a wall standing on a floor
    // that runs on beneath it): both are split, and a lookup that reads
    // either checks that its point sees the texel's (makeRow). Only
    // texels whose centre lies inside their triangle are compared: a padding
    // texel's point lies on its chart's edge, often where another surface
    // meets it (a corner), and a ray from there grazes that surface. Each row
    // writes its own two flags per texel; the pairs are joined after.
    const auto gbuffer = player_.reader().gbuffer();
    const RayTracer& tracer = player_.tracer();
    const auto w = static_cast<size_t>(atlasWidth_), h = static_cast<size_t>(atlasHeight_);
    std::vector<uint8_t> blockedRight(w * h, 0), blockedDown(w * h, 0);
    splitLift_ =
        std::max(tracer.epsilon(), 0.5f * player_.reader().manifest().atlas->texelSizeWorld);
    const float lift = splitLift_;
    auto point = [&](size_t i, glm::vec3& p, glm::vec3& n) {
        const cache::GBufferSample& g = gbuffer[i];
        p = glm::vec3(g.positionWorld[0], g.positionWorld[1], g.positionWorld[2]);
        n = glm::vec3(g.normalWorld[0], g.normalWorld[1], g.normalWorld[2]);
    };
    player_.runInPool([&] {
        tbb::parallel_for(size_t{0}, h, [&](size_t y) {
            for (size_t x = 0; x < w; ++x) {
                const size_t i = y * w + x;
                if (!interior[i]) continue;
                glm::vec3 p, n, q, m;
                point(i, p, n);
                for (const size_t j : {x + 1 < w ? i + 1 : i, y + 1 < h ? i + w : i}) {
                    if (j == i || !interior[j] || texelChart_[j] != texelChart_[i]) continue;
                    point(j, q, m);
                    if (!seeEachOther(tracer, p, n, q, m, lift))
                        (j == i + 1 ? blockedRight : blockedDown)[i] = 1;
                }
            }
        });
    });
    split_.assign(w * h, 0);
    for (size_t i = 0; i < w * h; ++i) {
        if (blockedRight[i]) split_[i] |= kSplit | kBlockedRight, split_[i + 1] |= kSplit;
        if (blockedDown[i]) split_[i] |= kSplit | kBlockedDown, split_[i + w] |= kSplit;
    }
    // The padding around a split texel is split too (its point, on the
    // chart's edge, stands for the same side as the texel it was dilated
    // from, or for the other).
    std::vector<uint8_t> interiorSplit = split_;
    for (size_t y = 0; y < h; ++y)
        for (size_t x = 0; x < w; ++x) {
            const size_t i = y * w + x;
            if (interior[i] || texelChart_[i] == kNoChart) continue;
            for (size_t v = y > 0 ? y - 1 : 0; v <= std::min(h - 1, y + 1); ++v)
                for (size_t u = x > 0 ? x - 1 : 0; u <= std::min(w - 1, x + 1); ++u)
                    if (interiorSplit[v * w + u] & kSplit) split_[i] |= kSplit | kSplitPadding;
        }
    quadChart_.assign(w * h, kNoChart);
    for (size_t y = 0; y + 1 < h; ++y)
        for (size_t x = 0; x + 1 < w; ++x) {
            const size_t i = y * w + x;
            const uint32_t chart = texelChart_[i];
            if (chart == kNoChart || texelChart_[i + 1] != chart || texelChart_[i + w] != chart ||
                texelChart_[i + w + 1] != chart)
                continue;
            // tapsInto's checked taps: split padding, or a blocked edge of the quad.
            const bool padding = ((split_[i] | split_[i + 1] | split_[i + w] | split_[i + w + 1]) &
                                  kSplitPadding) != 0;
            const bool blocked =
                ((split_[i] & (kBlockedRight | kBlockedDown)) | (split_[i + w] & kBlockedRight) |
                 (split_[i + 1] & kBlockedDown)) != 0;
            if (!padding && !blocked) quadChart_[i] = chart;
        }
    splitTexels_ = static_cast<uint64_t>(
        std::count_if(split_.begin(), split_.end(), [](uint8_t f) { return (f & kSplit) != 0; }));
}

SurfaceFrames::~SurfaceFrames() = default;

SurfaceFrames::Taps SurfaceFrames::tapsAt(uint32_t triangle, float b1, float b2,
                                          uint32_t* splitTaps) const {
    Taps taps;
    tapsInto(triangle, b1, b2, taps, splitTaps);
    return taps;
}

void SurfaceFrames::tapsInto(uint32_t triangle, float b1, float b2, Taps& taps,
                             uint32_t* splitTaps) const {
    const glm::vec2* uv = &uvOfVertex_[3 * static_cast<size_t>(triangle)];
    // Texel (x, y) stands for its centre (x + ½, y + ½).
    const glm::vec2 p = (1.0f - b1 - b2) * uv[0] + b1 * uv[1] + b2 * uv[2] - glm::vec2(0.5f);
    const uint32_t chart = chartOfTriangle_[triangle];
    // floor without a libm call (p lies within a texel or two of the atlas).
    int x0 = static_cast<int>(p.x), y0 = static_cast<int>(p.y);
    x0 -= p.x < static_cast<float>(x0), y0 -= p.y < static_cast<float>(y0);
    const float fx = p.x - static_cast<float>(x0), fy = p.y - static_cast<float>(y0);
    // A whole quad of the chart with none of its taps checked (quadChart_)
    // skips the four charts and the split flags. (Negative x0 or y0 wrap
    // to large unsigned values: outside too.)
    const auto ux = static_cast<unsigned>(x0), uy = static_cast<unsigned>(y0);
    const size_t anchor = static_cast<size_t>(uy) * static_cast<size_t>(atlasWidth_) + ux;
    const bool whole = ux < static_cast<unsigned>(atlasWidth_ - 1) &&
                       uy < static_cast<unsigned>(atlasHeight_ - 1) && quadChart_[anchor] == chart;
    // The weights and texels in registers until they are final (a Taps
    // written lane by lane and read back whole stalls the store buffer).
    uint32_t texels[4];
    float weights[4];
    float total = 0.0f;
    for (int i = 0; i < 4; ++i) {
        const int x = x0 + (i & 1), y = y0 + (i >> 1);
        const float w = ((i & 1) ? fx : 1.0f - fx) * ((i >> 1) ? fy : 1.0f - fy);
        const bool inside = x >= 0 && y >= 0 && x < atlasWidth_ && y < atlasHeight_;
        const size_t texel = inside ? static_cast<size_t>(y) * static_cast<size_t>(atlasWidth_) +
                                          static_cast<size_t>(x)
                                    : 0;
        texels[i] = static_cast<uint32_t>(texel);
        weights[i] = inside && (whole || texelChart_[texel] == chart) ? w : 0.0f;
        total += weights[i];
    }
    if (total > 0.0f) {
        const float scale = 1.0f / total;
        for (int i = 0; i < 4; ++i) weights[i] *= scale;
        if (splitTaps && whole) {
            *splitTaps = 0;
        } else if (splitTaps) {
            // The quad's taps a, b, c, d (0..3): a split padding tap is
            // checked, an interior one where an edge of the quad at it is
            // blocked (a–b, c–d: blocked right at a, c; a–c, b–d: blocked
            // down at a, b). A tap whose blocked neighbour lies outside the
            // quad stands on the sample's side of that geometry: no chord.
            uint8_t f[4];
            for (int i = 0; i < 4; ++i) f[i] = weights[i] > 0.0f ? split_[texels[i]] : 0;
            const bool ab = f[0] & kBlockedRight, cd = f[2] & kBlockedRight;
            const bool ac = f[0] & kBlockedDown, bd = f[1] & kBlockedDown;
            const bool blockedEdge[4] = {ab || ac, ab || bd, ac || cd, cd || bd};
            uint32_t mask = 0;
            for (uint32_t i = 0; i < 4; ++i)
                if ((f[i] & kSplitPadding) || ((f[i] & kSplit) && blockedEdge[i])) mask |= 1u << i;
            *splitTaps = mask;
        }
        for (int i = 0; i < 4; ++i) taps.texel[i] = texels[i], taps.weight[i] = weights[i];
        return;
    }
    taps = Taps{};
    // No tap of the chart (a sliver of a chart, a point on its very edge):
    // the nearest texel of the chart within two texels.
    float best = 1e30f;
    for (int y = y0 - 1; y <= y0 + 2; ++y)
        for (int x = x0 - 1; x <= x0 + 2; ++x) {
            if (x < 0 || y < 0 || x >= atlasWidth_ || y >= atlasHeight_) continue;
            const size_t texel =
                static_cast<size_t>(y) * static_cast<size_t>(atlasWidth_) + static_cast<size_t>(x);
            if (texelChart_[texel] != chart) continue;
            const float dx = static_cast<float>(x) - p.x, dy = static_cast<float>(y) - p.y;
            if (dx * dx + dy * dy < best) {
                best = dx * dx + dy * dy;
                taps.texel[0] = static_cast<uint32_t>(texel);
                taps.weight[0] = 1.0f;
            }
        }
    // One tap, of no quad: checked where it is split.
    if (splitTaps) *splitTaps = taps.weight[0] > 0.0f && (split_[taps.texel[0]] & kSplit) ? 1u : 0u;
}

void SurfaceFrames::addSplitChecks(uint32_t sample, const Taps& taps, uint32_t splitTaps,
                                   const glm::vec3& position, const glm::vec3& normal,
                                   std::vector<SplitCheck>& out) const {
    const auto gbuffer = player_.reader().gbuffer();
    for (uint32_t k = 0; k < 4; ++k) {
        if (!(splitTaps & (1u << k))) continue;
        const cache::GBufferSample& g = gbuffer[taps.texel[k]];
        const glm::vec3 q(g.positionWorld[0], g.positionWorld[1], g.positionWorld[2]);
        const glm::vec3 m(g.normalWorld[0], g.normalWorld[1], g.normalWorld[2]);
        // seeEachOther's chord, to be traced with the row's others.
        out.push_back(SplitCheck{
            sample, k, liftedChord(player_.tracer(), position, normal, q, m, splitLift_)});
    }
}

void SurfaceFrames::resolveSplitChecks(std::vector<SplitCheck>& checks, Taps* taps) const {
    // The chords in packets of 16 (they start near one another: the row's
    // points), a blocked one's tap dropped; then each checked sample's taps
    // scaled to sum to 1 again (none seen: no indirect light).
    const RayTracer& tracer = player_.tracer();
    RayPacket16 packet;
    packet.reset();
    size_t lane[16];
    int lanes = 0;
    auto flush = [&] {
        alignas(64) int valid[16];
        for (int l = 0; l < 16; ++l) valid[l] = l < lanes ? -1 : 0;
        tracer.occluded16(valid, packet, false);
        for (int l = 0; l < lanes; ++l)
            if (packet.tfar[l] < 0.0f) taps[checks[lane[l]].sample].weight[checks[lane[l]].tap] = 0;
        lanes = 0;
    };
    for (size_t i = 0; i < checks.size(); ++i) {
        if (!(checks[i].ray.tnear <= checks[i].ray.tfar)) continue;  // the empty ray: seen
        packet.set(lanes, checks[i].ray);
        lane[lanes] = i;
        if (++lanes == 16) flush();
    }
    if (lanes > 0) flush();
    for (size_t i = 0; i < checks.size(); ++i) {
        if (i > 0 && checks[i].sample == checks[i - 1].sample) continue;
        Taps& t = taps[checks[i].sample];
        const float total = t.weight[0] + t.weight[1] + t.weight[2] + t.weight[3];
        if (total > 0.0f)
            for (float& w : t.weight) w /= total;
    }
    checks.clear();
}

glm::vec3 SurfaceFrames::lookup(const ImageRGB& atlas, uint32_t triangle, float b1,
                                float b2) const {
    const Taps taps = tapsAt(triangle, b1, b2);
    glm::vec3 sum(0.0f);
    for (int i = 0; i < 4; ++i)
        if (taps.weight[i] > 0.0f) sum += taps.weight[i] * atlas.pixels[taps.texel[i]];
    return sum;
}

void SurfaceFrames::traceView(const SurfaceView& view) {
    if (view.width < 1 || view.height < 1 || view.samplesPerPixel < 1)
        throw std::invalid_argument(fmt::format("a {}x{} view at {} samples per pixel", view.width,
                                                view.height, view.samplesPerPixel));
    if (!view_) view_ = std::make_unique<ViewSamples>();
    ViewSamples& v = *view_;
    v.valid = v.kept = false;  // until made (an exception leaves them so)
    v.view = view;
    const Scene& scene = player_.scene();
    const auto spp = static_cast<uint32_t>(view.samplesPerPixel);
    const auto width = static_cast<size_t>(view.width);
    const size_t sampleCount = width * static_cast<size_t>(view.height) * spp;
    v.raster =
        view.visibility == PrimaryVisibility::Raster ||
        (view.visibility == PrimaryVisibility::Automatic && scene.triangleCount() <= sampleCount);
    v.offsets.resize(sampleCount);
    glm::vec2* offsets = v.offsets.data();
    player_.runInPool([&] {
        // The samples' positions in their pixels: renderGBuffer's stream
        // ("gbuf"), so that the bake's own camera, size, samples and seed see
        // its G-buffer's points. They depend on the size, the samples and the
        // seed only: a moving camera keeps them.
        const bool sameOffsets = v.offsetsWidth == view.width && v.offsetsHeight == view.height &&
                                 v.offsetsSpp == view.samplesPerPixel && v.offsetsSeed == view.seed;
        v.offsetsWidth = -1;  // until they are made (an exception leaves them so)
        if (!sameOffsets)
            tbb::parallel_for(0, view.height, [&](int y) {
                std::vector<uint32_t> permutation(spp);
                for (size_t x = 0; x < width; ++x) {
                    const size_t pixel = static_cast<size_t>(y) * width + x;
                    Rng rng(view.seed ^ 0x67627566ull, pixel);
                    std::iota(permutation.begin(), permutation.end(), 0u);
                    for (uint32_t i = spp; i > 1; --i)
                        std::swap(permutation[i - 1], permutation[rng.below(i)]);
                    for (uint32_t k = 0; k < spp; ++k)
                        offsets[pixel * spp + k] = stratifiedSample2D(k, permutation[k], spp,
                                                                      rng.uniform(), rng.uniform());
                }
            });
        v.offsetsWidth = view.width, v.offsetsHeight = view.height;
        v.offsetsSpp = view.samplesPerPixel, v.offsetsSeed = view.seed;
        if (v.raster) {
            if (!raster_) raster_ = std::make_unique<VisibilityRaster>(scene);
            v.triangles.resize(sampleCount);
            raster_->render(view.camera, view.width, view.height, view.samplesPerPixel, offsets,
                            v.triangles.data(), view.simd);
        }
    });
    v.valid = true;
}

void SurfaceFrames::makeRow(size_t y, RowSamples& out) const {
    const ViewSamples& v = *view_;
    const SurfaceView& view = v.view;
    const Scene& scene = player_.scene();
    const auto spp = static_cast<uint32_t>(view.samplesPerPixel);
    const float invSpp = 1.0f / static_cast<float>(spp);
    const auto width = static_cast<size_t>(view.width);
    const CameraRays rays(view.camera, view.width, view.height);
    const glm::vec3& eye = view.camera.eyeWorld;
    const glm::vec2* offsets = v.offsets.data();
    out.samples.clear();
    out.taps.clear();
    out.checks.clear();
    // A sample's hit: its point, side, albedo and taps.
    auto keep = [&](uint32_t pixel, const glm::vec3& dir, uint32_t triangle, float t, float b1,
                    float b2, const glm::vec3& geometricNormal) {
        // Written in place: a sample made on the stack and copied whole is
        // read back before its fields' stores have drained.
        SurfaceSample& s = out.samples.emplace_back();
        s.position = eye + t * dir;
        s.front = glm::dot(geometricNormal, dir) < 0.0f;
        s.normal = s.front ? geometricNormal : -geometricNormal;
        s.albedoOverPi = scene.albedo(triangle, b1, b2) * (kInvPi * invSpp);
        s.pixel = pixel;
        Taps& taps = out.taps.emplace_back();
        uint32_t splitTaps = 0;
        if (s.front) tapsInto(triangle, b1, b2, taps, &splitTaps);
        if (splitTaps)
            addSplitChecks(static_cast<uint32_t>(out.taps.size() - 1), taps, splitTaps, s.position,
                           s.normal, out.checks);
    };
    // The row's directions, eight at a time where the CPU can.
    const size_t rowFirst = y * width * spp, rowCount = width * spp;
    ViewSamples::RowRays& rowRays = view_->rowRays.local();
    std::vector<glm::vec2>& positions = rowRays.positions;
    std::vector<glm::vec3>& directions = rowRays.directions;
    positions.resize(rowCount);
    directions.resize(rowCount);
    for (size_t x = 0; x < width; ++x)
        for (uint32_t k = 0; k < spp; ++k) {
            const size_t j = x * spp + k;
            positions[j] = glm::vec2(static_cast<float>(x) + offsets[rowFirst + j].x,
                                     static_cast<float>(y) + offsets[rowFirst + j].y);
        }
    rays.directions(positions.data(), rowCount, directions.data(), view.simd);
    if (v.raster) {
        for (size_t x = 0; x < width; ++x)
            for (uint32_t k = 0; k < spp; ++k) {
                const size_t i = (y * width + x) * spp + k;
                if (v.triangles[i] == VisibilityRaster::kNone) continue;
                const glm::vec3& dir = directions[i - rowFirst];
                const Hit hit = raster_->hitOn(v.triangles[i], eye, dir);
                if (hit.found)
                    keep(static_cast<uint32_t>(y * width + x), dir, hit.triangle, hit.t, hit.b1,
                         hit.b2, hit.geometricNormal);
            }
        resolveSplitChecks(out.checks, out.taps.data());
        return;
    }
    // The row's camera rays in packets of 16 (coherent: one origin), their
    // hits taken in the order the rays were made.
    const RayTracer& tracer = player_.tracer();
    HitPacket16 packet;
    packet.ray.reset();
    int lanes = 0;
    uint32_t lanePixel[16];
    glm::vec3 laneDir[16];
    auto flush = [&] {
        alignas(64) int valid[16];
        for (int l = 0; l < 16; ++l) valid[l] = l < lanes ? -1 : 0;
        tracer.intersect16(valid, packet, true);
        for (int l = 0; l < lanes; ++l)
            if (packet.geomID[l] != HitPacket16::kNoHit16)
                keep(lanePixel[l], laneDir[l], packet.primID[l], packet.ray.tfar[l], packet.u[l],
                     packet.v[l],
                     glm::normalize(glm::vec3(packet.ngX[l], packet.ngY[l], packet.ngZ[l])));
        lanes = 0;
    };
    for (size_t x = 0; x < width; ++x)
        for (uint32_t k = 0; k < spp; ++k) {
            const size_t i = (y * width + x) * spp + k;
            const glm::vec3& dir = directions[i - rowFirst];
            packet.ray.set(lanes, Ray{eye.x, eye.y, eye.z, 0.0f, dir.x, dir.y, dir.z, 0.0f,
                                      kInfinity, ~0u, 0u, 0u});
            lanePixel[lanes] = static_cast<uint32_t>(y * width + x);
            laneDir[lanes] = dir;
            if (++lanes == 16) flush();
        }
    if (lanes > 0) flush();
    resolveSplitChecks(out.checks, out.taps.data());
}

void SurfaceFrames::keepRows() {
    ViewSamples& v = *view_;
    v.kept = false;  // until every row is made (an exception leaves it so)
    v.rows.resize(static_cast<size_t>(v.view.height));
    // Rows in parallel, each into its own list: the same samples whatever
    // the thread count.
    player_.runInPool([&] {
        tbb::parallel_for(size_t{0}, v.rows.size(), [&](size_t y) { makeRow(y, v.rows[y]); });
    });
    v.kept = true;
}

bool SurfaceFrames::shadeRow(size_t y, const RowSamples& row,
                             const std::vector<PunctualLight>& lights, const ImageRGB& atlas,
                             SimdLimit simd, Frame& f) const {
    const RayTracer& tracer = player_.tracer();
    auto indirect = [&](size_t i) {
        const SurfaceSample& s = row.samples[i];
        if (!s.front) return;
        const Taps& t = row.taps[i];
        glm::vec3 e(0.0f);
        for (int k = 0; k < 4; ++k)
            if (t.weight[k] > 0.0f) e += t.weight[k] * atlas.pixels[t.texel[k]];
        f.indirect.pixels[s.pixel] += e * s.albedoOverPi;
    };
    {
        playerdetail::ShadowPackets packets(tracer, f.direct);
#if defined(__x86_64__)
        // Up to kBlockLights point lights: eight samples at a time.
        const bool pointsOnly =
            lights.size() <= kBlockLights &&
            std::all_of(lights.begin(), lights.end(), [](const PunctualLight& l) {
                return l.type == PunctualLight::Type::Point;
            });
        if (pointsOnly && simd != SimdLimit::Scalar && cpu::hasAvx2Fma()) {
            LitBlock lit[kBlockLights];
            const size_t n = row.samples.size();
            for (size_t first = 0; first < n; first += 8) {
                const int count = static_cast<int>(std::min<size_t>(8, n - first));
                for (size_t l = 0; l < lights.size(); ++l)
                    lightBlockAvx2(&row.samples[first], count, lights[l], tracer.epsilon(), lit[l]);
                // In the portable loop's order: a sample's indirect light,
                // then its lights' rays (the same sums into each pixel).
                for (int lane = 0; lane < count; ++lane) {
                    indirect(first + static_cast<size_t>(lane));
                    const SurfaceSample& s = row.samples[first + static_cast<size_t>(lane)];
                    for (size_t l = 0; l < lights.size(); ++l) {
                        const LitBlock& b = lit[l];
                        if (!b.lit[lane]) continue;
                        packets.add(Ray{b.org[0][lane], b.org[1][lane], b.org[2][lane],
                                        b.tnear[lane], b.dir[0][lane], b.dir[1][lane],
                                        b.dir[2][lane], 0.0f, b.tfar[lane], ~0u, 0u, 0u},
                                    s.pixel,
                                    glm::vec3(b.irradiance[0][lane], b.irradiance[1][lane],
                                              b.irradiance[2][lane]) *
                                        s.albedoOverPi);
                    }
                }
            }
        } else
#endif
            for (size_t i = 0; i < row.samples.size(); ++i) {
                indirect(i);
                const SurfaceSample& s = row.samples[i];
                for (const PunctualLight& light : lights) {
                    const glm::vec3 irradiance = light.irradianceAt(s.position, s.normal);
                    if (!(irradiance.x > 0.0f || irradiance.y > 0.0f || irradiance.z > 0.0f))
                        continue;
                    packets.add(tracer.shadowRay(s.position, s.normal, light.positionWorld),
                                s.pixel, irradiance * s.albedoOverPi);
                }
            }
    }  // the row's last packet traced
    const size_t first = y * static_cast<size_t>(f.direct.width);
    bool finite = true;
    for (const ImageRGB* image : {&f.direct, &f.indirect})
        for (size_t i = first; i < first + static_cast<size_t>(f.direct.width); ++i) {
            const glm::vec3& p = image->pixels[i];
            if (!(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z))) finite = false;
        }
    return finite;
}

const ImageRGB& SurfaceFrames::combinedAtlas(const std::vector<PunctualLight>& lights,
                                             const std::vector<float>& weights,
                                             FrameTiming* timing) {
    // The same weights (the lights stay while the camera moves): the same
    // atlas. Weights equal for every tree come from the same lights (up to
    // their names), so they key the lights' compensation part too.
    if (!atlas_ || atlasWeights_ != weights) {
        ImageRGB atlas = player_.combine(weights, timing);
        if (player_.compensates()) {
            // The compensation's near field, per texel (irradiance: the
            // chains start with ρ_x = π).
            const ImageRGB near = player_.compensation(lights);
            for (size_t i = 0; i < atlas.pixels.size(); ++i) atlas.pixels[i] += near.pixels[i];
        }
        atlas_ = std::make_shared<const ImageRGB>(std::move(atlas));
        atlasWeights_ = weights;
    }
    return *atlas_;
}

SurfaceFrames::LitAtlas SurfaceFrames::litAtlas(const std::vector<PunctualLight>& lights) {
    LitAtlas out;
    out.indirect = combinedAtlas(lights, player_.weights(lights), nullptr);
    out.direct = ImageRGB(atlasWidth_, atlasHeight_);
    out.radiance = ImageRGB(atlasWidth_, atlasHeight_);
    const auto gbuffer = player_.reader().gbuffer();
    const RayTracer& tracer = player_.tracer();
    player_.runInPool([&] {
        tbb::parallel_for(0, atlasHeight_, [&](int y) {
            playerdetail::ShadowPackets packets(tracer, out.direct);
            for (int x = 0; x < atlasWidth_; ++x) {
                const size_t i = static_cast<size_t>(y) * static_cast<size_t>(atlasWidth_) +
                                 static_cast<size_t>(x);
                const cache::GBufferSample& g = gbuffer[i];
                if (!(g.flags & cache::kGBufferFlagHit)) continue;
                const glm::vec3 p(g.positionWorld[0], g.positionWorld[1], g.positionWorld[2]);
                const glm::vec3 n(g.normalWorld[0], g.normalWorld[1], g.normalWorld[2]);
                for (const PunctualLight& light : lights) {
                    const glm::vec3 e = light.irradianceAt(p, n);
                    if (e.x > 0.0f || e.y > 0.0f || e.z > 0.0f)
                        packets.add(tracer.shadowRay(p, n, light.positionWorld), i, e);
                }
            }
        });
    });
    for (size_t i = 0; i < out.radiance.pixels.size(); ++i) {
        const cache::GBufferSample& g = gbuffer[i];
        const glm::vec3 albedo(g.albedo[0], g.albedo[1], g.albedo[2]);
        out.radiance.pixels[i] = albedo * kInvPi * (out.direct.pixels[i] + out.indirect.pixels[i]);
    }
    out.sum = out.direct;
    for (size_t i = 0; i < out.sum.pixels.size(); ++i) out.sum.pixels[i] += out.indirect.pixels[i];
    return out;
}

std::vector<ExrLayer> lightmapLayers(const SurfaceFrames::LitAtlas& atlas) {
    return {ExrLayer{"", &atlas.sum}, ExrLayer{"direct", &atlas.direct},
            ExrLayer{"indirect", &atlas.indirect}};
}

std::map<std::string, std::string> lightmapAttributes(const std::string& renderer,
                                                      const std::string& cacheDir,
                                                      const std::vector<PunctualLight>& lights) {
    std::map<std::string, std::string> attributes = frameAttributes(renderer, cacheDir, lights);
    attributes["relume:quantity"] = "irradiance on the texels' front sides, W/m^2";
    return attributes;
}

std::string litAtlasGlb(const CachePlayer& player, const SurfaceFrames::LitAtlas& atlas,
                        float exposureStops, const std::string& generator) {
    const cache::ManifestView& m = player.reader().manifest();
    std::vector<glm::vec2> uvs;
    uvs.reserve(3 * m.atlasTriangles.size());
    for (const cache::AtlasTriangleRecord& t : m.atlasTriangles)
        for (int k = 0; k < 3; ++k) uvs.emplace_back(t.uv[k][0], t.uv[k][1]);
    return litGlbBytes(player.scene(), uvs, encodePngPreview(atlas.radiance, exposureStops, 6),
                       generator);
}

Frame SurfaceFrames::render(const std::vector<PunctualLight>& lights, const SurfaceView& view) {
    const Stopwatch start;
    Frame f;
    // A new view: its samples' offsets and triangles, its rows made as they
    // are shaded. The same view again (the camera stopped): its rows kept,
    // so a still camera traces only shadow rays from then on.
    if (!(view_ && view_->valid && sameView(view_->view, view)))
        traceView(view);
    else if (!view_->kept)
        keepRows();
    const ViewSamples& v = *view_;
    f.weights = player_.weights(lights);
    f.timing.visibility = start.seconds();
    const ImageRGB& atlas = combinedAtlas(lights, f.weights, &f.timing);
    const double afterCombine = start.seconds();
    f.timing.combine = afterCombine - f.timing.visibility;
    f.direct = ImageRGB(view.width, view.height);
    f.indirect = ImageRGB(view.width, view.height);
    // A row per task: no two tasks add into one pixel. A row made here
    // counts its making to visibility and its shading to direct, in the
    // proportion of the tasks' own time.
    std::atomic<bool> finite{true};
    std::atomic<int64_t> makingNs{0}, shadingNs{0};
    player_.runInPool([&] {
        tbb::parallel_for(size_t{0}, static_cast<size_t>(view.height), [&](size_t y) {
            if (v.kept) {
                if (!shadeRow(y, v.rows[y], lights, atlas, view.simd, f)) finite = false;
                return;
            }
            const Stopwatch task;
            RowSamples& row = view_->scratch.local();
            makeRow(y, row);
            const double made = task.seconds();
            if (!shadeRow(y, row, lights, atlas, view.simd, f)) finite = false;
            makingNs += static_cast<int64_t>(1e9 * made);
            shadingNs += static_cast<int64_t>(1e9 * (task.seconds() - made));
        });
    });
    const double pass = start.seconds() - afterCombine;
    const double making = static_cast<double>(makingNs.load()),
                 shading = static_cast<double>(shadingNs.load());
    const double madeShare = making + shading > 0.0 ? making / (making + shading) : 0.0;
    f.timing.visibility += madeShare * pass;
    f.timing.direct = (1.0 - madeShare) * pass;
    if (!finite)
        throw FileError(player_.reader().directory(), "frame",
                        "a non-finite pixel (a chunk whose values overflow float once "
                        "weighted)");
    return f;
}

}  // namespace relume
