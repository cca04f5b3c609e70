#include "relume/transport/gather.h"

#include <algorithm>
#include <cmath>

#include "relume/core/simd.h"
#include "relume/estimator/compensation.h"
#include "relume/scene/gbuffer.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/sampling.h"
#include "relume/transport/trees.h"

namespace relume {
namespace {

constexpr int kTilePixels = kTileSize * kTileSize;

// The tile's valid G-buffer samples in SoA form, grouped by discontinuity
// class (all samples are class 0 without the discontinuity buffer).
struct TileSamples {
    std::vector<float> px, py, pz, nx, ny, nz;
    std::vector<glm::vec3> albedoOverPi;  // ρ_x / π / spp: the pixel average folded in
    std::vector<uint16_t> pixel;          // index within the tile
    std::vector<uint16_t> sampleInPixel;
    std::vector<uint8_t> chainPoint;   // 1: a compensation chain point, not a G-buffer sample
    std::vector<uint32_t> classBegin;  // samples of class c: [classBegin[c], classBegin[c+1])
    size_t size() const { return pixel.size(); }
};

int classOf(int tx, int ty, int n) {
    return n > 1 ? (ty % n) * n + (tx % n) : 0;
}

void collectSamples(const GBuffer& g, const RayTracer& tracer, const Compensation* comp, int tileX,
                    int tileY, int n, bool irradiance, TileSamples& s) {
    const int classes = n > 1 ? n * n : 1;
    s = TileSamples();
    s.classBegin.assign(static_cast<size_t>(classes) + 1, 0);
    const float invSpp = 1.0f / static_cast<float>(g.samplesPerPixel);
    for (int c = 0; c < classes; ++c) {
        s.classBegin[static_cast<size_t>(c)] = static_cast<uint32_t>(s.size());
        for (int ty = 0; ty < kTileSize; ++ty)
            for (int tx = 0; tx < kTileSize; ++tx) {
                if (classOf(tx, ty, n) != c) continue;
                int x = tileX * kTileSize + tx, y = tileY * kTileSize + ty;
                if (x >= g.width || y >= g.height) continue;
                const GBufferSample* gs = g.pixel(x, y);
                const size_t first = (static_cast<size_t>(y) * static_cast<size_t>(g.width) +
                                      static_cast<size_t>(x)) *
                                     static_cast<size_t>(g.samplesPerPixel);
                auto add = [&](const glm::vec3& position, const glm::vec3& normal,
                               const glm::vec3& weight, int k, uint8_t chainPoint) {
                    // Offset the receiver towards its visible side once, here.
                    glm::vec3 p = position + tracer.epsilon() * normal;
                    s.px.push_back(p.x), s.py.push_back(p.y), s.pz.push_back(p.z);
                    s.nx.push_back(normal.x), s.ny.push_back(normal.y), s.nz.push_back(normal.z);
                    s.albedoOverPi.push_back(weight * (kInvPi * invSpp));
                    s.pixel.push_back(static_cast<uint16_t>(ty * kTileSize + tx));
                    s.sampleInPixel.push_back(static_cast<uint16_t>(k));
                    s.chainPoint.push_back(chainPoint);
                };
                for (int k = 0; k < g.samplesPerPixel; ++k) {
                    if (!gs[k].valid()) continue;
                    // Irradiance: ρ_x = π stands for the receiver's ρ_x/π left out.
                    add(gs[k].position, gs[k].normal, irradiance ? glm::vec3(kPi) : gs[k].albedo, k,
                        0);
                    if (!comp || comp->begin.empty()) continue;
                    // The sample's chain points: T_j ρ_{y_j}/π per unit irradiance at y_j.
                    const size_t sample = first + static_cast<size_t>(k);
                    const CompensationPoint* cp = comp->of(sample);
                    for (uint32_t j = 0; j < comp->count(sample); ++j)
                        add(cp[j].position, cp[j].normal, cp[j].throughput * cp[j].albedo, k, 1);
                }
            }
    }
    s.classBegin[static_cast<size_t>(classes)] = static_cast<uint32_t>(s.size());
}

uint32_t treeClassOffset(size_t tree) {
    return static_cast<uint32_t>(mix64(tree) & 0xffffffffu);
}

// Pass 1 of the candidate search, for samples [begin, end) and one VPL at
// `origin` with normal `n`: the clamped geometry term G (0 where either cosine
// is not positive), the unit direction and the shadow ray's length.
// Branch-free, so the compiler vectorises it; built for AVX2 and for the
// baseline, picked at run time (geometryTerms below).
struct Candidates {
    std::vector<float> g, dirX, dirY, dirZ, tfar;
    void reserve(size_t n) {
        if (g.size() >= n) return;
        g.resize(n), dirX.resize(n), dirY.resize(n), dirZ.resize(n), tfar.resize(n);
    }
};

// The loop is compiled twice, for the baseline ISA and for AVX2, and chosen at
// run time (RELUME_SIMD=scalar forces the baseline: core/simd.h). Both do the
// same IEEE operations in the same order (no FMA: target "avx2" does not
// enable contraction), so they agree bit for bit.
__attribute__((always_inline)) inline void geometryTermsLoop(
    const float* __restrict px, const float* __restrict py, const float* __restrict pz,
    const float* __restrict nx, const float* __restrict ny, const float* __restrict nz,
    uint32_t count, float ox, float oy, float oz, float vx, float vy, float vz, float gMax,
    float eps, float* __restrict g, float* __restrict dirX, float* __restrict dirY,
    float* __restrict dirZ, float* __restrict tfar) {
    for (uint32_t i = 0; i < count; ++i) {
        float dx = px[i] - ox, dy = py[i] - oy, dz = pz[i] - oz;
        float d2 = dx * dx + dy * dy + dz * dz;
        float cosV = vx * dx + vy * dy + vz * dz;              // |d| cosθ_v
        float cosX = -(nx[i] * dx + ny[i] * dy + nz[i] * dz);  // |d| cosθ_x
        float dist = std::sqrt(d2);
        float inv = 1.0f / dist;
        float inv2 = inv * inv;
        float geometry = cosV * cosX * inv2 * inv2;  // cosθ_v cosθ_x / d²
        geometry = geometry < gMax ? geometry : gMax;
        bool ok = cosV > 0.0f && cosX > 0.0f && d2 > 0.0f;
        g[i] = ok ? geometry : 0.0f;
        dirX[i] = dx * inv, dirY[i] = dy * inv, dirZ[i] = dz * inv;
        tfar[i] = dist - eps;
    }
}

#define RELUME_GEOMETRY_TERMS_PARAMS                                                            \
    const float *__restrict px, const float *__restrict py, const float *__restrict pz,         \
        const float *__restrict nx, const float *__restrict ny, const float *__restrict nz,     \
        uint32_t count, float ox, float oy, float oz, float vx, float vy, float vz, float gMax, \
        float eps, float *__restrict g, float *__restrict dirX, float *__restrict dirY,         \
        float *__restrict dirZ, float *__restrict tfar
#define RELUME_GEOMETRY_TERMS_ARGS \
    px, py, pz, nx, ny, nz, count, ox, oy, oz, vx, vy, vz, gMax, eps, g, dirX, dirY, dirZ, tfar

void geometryTermsBaseline(RELUME_GEOMETRY_TERMS_PARAMS) {
    geometryTermsLoop(RELUME_GEOMETRY_TERMS_ARGS);
}

#if defined(__x86_64__)
__attribute__((target("avx2"))) void geometryTermsAvx2(RELUME_GEOMETRY_TERMS_PARAMS) {
    geometryTermsLoop(RELUME_GEOMETRY_TERMS_ARGS);
}
#endif

void geometryTerms(RELUME_GEOMETRY_TERMS_PARAMS) {
#if defined(__x86_64__)
    static const bool avx2 = __builtin_cpu_supports("avx2") && simdLimit() != SimdLimit::Scalar;
    if (avx2) return geometryTermsAvx2(RELUME_GEOMETRY_TERMS_ARGS);
#endif
    geometryTermsBaseline(RELUME_GEOMETRY_TERMS_ARGS);
}

// Walks every candidate (VPL, sample) pair of one tree, in packets of 16
// occlusion rays from the VPL (coherent: one origin). `onPacket(packet,
// lanes, laneSample, laneG, vpl)` is called for each filled packet.
template <class OnPacket>
void forEachPacket(const Forest& forest, size_t treeIndex, const TileSamples& samples,
                   const RayTracer& tracer, const GatherSettings& settings, OnPacket&& onPacket) {
    thread_local Candidates cand;
    const Tree& tree = forest.trees[treeIndex];
    const int n = settings.discontinuity > 1 ? settings.discontinuity : 1;
    const uint32_t classes = static_cast<uint32_t>(n * n);
    const uint32_t offset = treeClassOffset(forest.firstTree + treeIndex);
    cand.reserve(samples.size());
    const float eps = tracer.epsilon();
    RayPacket16 packet;
    packet.reset();
    uint32_t laneSample[16];
    float laneG[16];
    for (uint32_t vi = 0; vi < tree.vplCount; ++vi) {
        const Vpl& v = forest.vpls[tree.firstVpl + vi];
        const glm::vec3 origin = v.position + eps * v.normal;
        for (int l = 0; l < 16; ++l)
            packet.orgX[l] = origin.x, packet.orgY[l] = origin.y, packet.orgZ[l] = origin.z;
        const uint32_t c = classes > 1 ? (vi + offset) % classes : 0;
        const uint32_t begin = samples.classBegin[c], end = samples.classBegin[c + 1];
        geometryTerms(samples.px.data() + begin, samples.py.data() + begin,
                      samples.pz.data() + begin, samples.nx.data() + begin,
                      samples.ny.data() + begin, samples.nz.data() + begin, end - begin, origin.x,
                      origin.y, origin.z, v.normal.x, v.normal.y, v.normal.z,
                      settings.maxGeometryTerm, eps, cand.g.data(), cand.dirX.data(),
                      cand.dirY.data(), cand.dirZ.data(), cand.tfar.data());
        int lanes = 0;
        for (uint32_t k = 0; k < end - begin; ++k) {
            const float geometry = cand.g[k];
            if (!(geometry > 0.0f)) continue;
            packet.dirX[lanes] = cand.dirX[k];
            packet.dirY[lanes] = cand.dirY[k];
            packet.dirZ[lanes] = cand.dirZ[k];
            packet.tfar[lanes] = cand.tfar[k];
            laneSample[lanes] = begin + k;
            laneG[lanes] = geometry;
            if (++lanes == 16) {
                onPacket(packet, lanes, laneSample, laneG, v);
                lanes = 0;
            }
        }
        if (lanes > 0) onPacket(packet, lanes, laneSample, laneG, v);
    }
}

// Geometry-aware similarity of two samples of the same block (see gather.h).
bool similar(const TileSamples& s, uint32_t i, uint32_t j, float maxDistance) {
    float dot = s.nx[i] * s.nx[j] + s.ny[i] * s.ny[j] + s.nz[i] * s.nz[j];
    if (dot < 0.9f) return false;
    float dx = s.px[j] - s.px[i], dy = s.py[j] - s.py[i], dz = s.pz[j] - s.pz[i];
    float plane = std::fabs(dx * s.nx[i] + dy * s.ny[i] + dz * s.nz[i]);
    const float distance = std::sqrt(dx * dx + dy * dy + dz * dz);
    if (maxDistance > 0.0f && distance > maxDistance) return false;
    return plane <= 0.05f * distance + 1e-12f;
}

}  // namespace

// The tile's samples and, with the discontinuity buffer, each sample's
// similar block mates, flattened: sample i's are mates[mateBegin[i] ..
// mateBegin[i + 1]), in the order of its block's samples.
struct PreparedTile::Data {
    int tileX = 0, tileY = 0;
    TileSamples samples;
    std::vector<uint32_t> mateBegin, mates;
};

PreparedTile::PreparedTile() : data_(std::make_unique<Data>()) {}
PreparedTile::~PreparedTile() = default;
PreparedTile::PreparedTile(PreparedTile&&) noexcept = default;
PreparedTile& PreparedTile::operator=(PreparedTile&&) noexcept = default;

size_t PreparedTile::bytes() const {
    const TileSamples& s = data_->samples;
    return s.size() * (6 * sizeof(float) + sizeof(glm::vec3) + 2 * sizeof(uint16_t) + 1) +
           (data_->mateBegin.size() + data_->mates.size()) * sizeof(uint32_t);
}

void prepareTile(const GBuffer& g, const RayTracer& tracer, const GatherSettings& settings,
                 int tileX, int tileY, PreparedTile& prepared) {
    PreparedTile::Data& d = *prepared.data_;
    const int n = settings.discontinuity > 1 ? settings.discontinuity : 1;
    d.tileX = tileX;
    d.tileY = tileY;
    TileSamples& samples = d.samples;
    collectSamples(g, tracer, settings.compensation, tileX, tileY, n, settings.irradiance, samples);
    d.mateBegin.clear();
    d.mates.clear();
    const size_t count = samples.size();
    if (n <= 1 || count == 0) return;
    // For every sample, the similar samples of its block (same sample index
    // within the pixel), itself included.
    std::vector<std::vector<uint32_t>> blockMates(count);
    std::vector<std::vector<uint32_t>> byBlock(
        static_cast<size_t>((kTileSize / n) * (kTileSize / n)) *
        static_cast<size_t>(g.samplesPerPixel));
    for (uint32_t i = 0; i < count; ++i) {
        // A chain point is its own only mate: its geometry is not its pixel's.
        if (samples.chainPoint[i]) {
            blockMates[i].push_back(i);
            continue;
        }
        int tx = samples.pixel[i] % kTileSize, ty = samples.pixel[i] / kTileSize;
        size_t block = static_cast<size_t>((ty / n) * (kTileSize / n) + tx / n);
        byBlock[block * static_cast<size_t>(g.samplesPerPixel) + samples.sampleInPixel[i]]
            .push_back(i);
    }
    for (const auto& members : byBlock)
        for (uint32_t i : members)
            for (uint32_t j : members)
                if (similar(samples, i, j, settings.maxMateDistance)) blockMates[i].push_back(j);
    d.mateBegin.reserve(count + 1);
    for (const std::vector<uint32_t>& m : blockMates) {
        d.mateBegin.push_back(static_cast<uint32_t>(d.mates.size()));
        d.mates.insert(d.mates.end(), m.begin(), m.end());
    }
    d.mateBegin.push_back(static_cast<uint32_t>(d.mates.size()));
}

void gatherTile(const Forest& forest, const GBuffer& g, const RayTracer& tracer,
                const GatherSettings& settings, int tileX, int tileY, TileImages& out) {
    thread_local PreparedTile prepared;
    prepareTile(g, tracer, settings, tileX, tileY, prepared);
    gatherTile(forest, prepared, tracer, settings, out);
}

void gatherTile(const Forest& forest, const PreparedTile& prepared, const RayTracer& tracer,
                const GatherSettings& settings, TileImages& out) {
    // Per sample: Σ over its VPLs of Φ ρ_v/π G V (no ρ_x).
    thread_local std::vector<glm::vec3> partial;
    const PreparedTile::Data& d = *prepared.data_;
    const TileSamples& samples = d.samples;
    const int n = settings.discontinuity > 1 ? settings.discontinuity : 1;
    out.tileX = d.tileX;
    out.tileY = d.tileY;
    out.rgb.assign(forest.trees.size() * kTilePixels, glm::vec3(0.0f));
    out.nonBlack.assign(forest.trees.size(), 0);
    out.occlusionRays = 0;
    const size_t count = samples.size();
    if (count == 0) return;
    if (n > 1) partial.assign(count, glm::vec3(0.0f));
    alignas(64) int valid[16];
    for (size_t t = 0; t < forest.trees.size(); ++t) {
        glm::vec3* image = &out.rgb[t * kTilePixels];
        bool any = false;
        forEachPacket(
            forest, t, samples, tracer, settings,
            [&](RayPacket16& packet, int lanes, const uint32_t* laneSample, const float* laneG,
                const Vpl& v) {
                for (int l = 0; l < 16; ++l) valid[l] = l < lanes ? -1 : 0;
                tracer.occluded16(valid, packet, true);
                out.occlusionRays += static_cast<uint64_t>(lanes);
                const glm::vec3 emitted = v.fluxArriving * v.albedo * kInvPi;  // Φ_v ρ_v / π
                for (int l = 0; l < lanes; ++l) {
                    if (packet.tfar[l] < 0.0f) continue;
                    uint32_t i = laneSample[l];
                    if (n > 1)
                        partial[i] += laneG[l] * emitted;
                    else
                        image[samples.pixel[i]] += (laneG[l] * emitted) * samples.albedoOverPi[i];
                    any = true;
                }
            });
        if (n > 1 && any) {
            const float classes = static_cast<float>(n * n);
            for (uint32_t i = 0; i < count; ++i) {
                glm::vec3 sum(0.0f);
                const uint32_t first = d.mateBegin[i], last = d.mateBegin[i + 1];
                for (uint32_t m = first; m < last; ++m) sum += partial[d.mates[m]];
                image[samples.pixel[i]] +=
                    sum * (classes / static_cast<float>(last - first)) * samples.albedoOverPi[i];
            }
            std::fill(partial.begin(), partial.end(), glm::vec3(0.0f));
        }
        out.nonBlack[t] = any ? 1 : 0;
    }
}

void collectGatherPackets(const Forest& forest, const GBuffer& g, const RayTracer& tracer,
                          const GatherSettings& settings, int tileX, int tileY,
                          std::vector<RayPacket16>& packets) {
    TileSamples samples;
    collectSamples(g, tracer, settings.compensation, tileX, tileY,
                   settings.discontinuity > 1 ? settings.discontinuity : 1, settings.irradiance,
                   samples);
    for (size_t t = 0; t < forest.trees.size(); ++t)
        forEachPacket(
            forest, t, samples, tracer, settings,
            [&](RayPacket16& packet, int lanes, const uint32_t*, const float*, const Vpl&) {
                RayPacket16 copy = packet;
                for (int l = lanes; l < 16; ++l)
                    copy.tnear[l] = kEmptyRayTnear, copy.tfar[l] = kEmptyRayTfar;
                packets.push_back(copy);
            });
}

}  // namespace relume
