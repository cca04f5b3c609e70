#include "relume/precompute/gather.h"

#include <algorithm>
#include <cmath>

#include "relume/precompute/gbuffer.h"
#include "relume/precompute/trees.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/sampling.h"

namespace relume {
namespace {

constexpr int kTilePixels = kTileSize * kTileSize;

// The tile's valid G-buffer samples in SoA form, with their pixel.
struct TileSamples {
    std::vector<float> px, py, pz, nx, ny, nz;
    std::vector<glm::vec3> albedoOverPi;  // ρ_x / π / spp: the pixel average folded in
    std::vector<uint16_t> pixel;          // index within the tile
    void clear() {
        px.clear(), py.clear(), pz.clear(), nx.clear(), ny.clear(), nz.clear();
        albedoOverPi.clear(), pixel.clear();
    }
};

}  // namespace

void gatherTile(const Forest& forest, const GBuffer& g, const RayTracer& tracer, const GatherSettings& settings,
                int tileX, int tileY, TileImages& out) {
    thread_local TileSamples samples;
    samples.clear();
    const float invSpp = 1.0f / static_cast<float>(g.samplesPerPixel);
    for (int ty = 0; ty < kTileSize; ++ty)
        for (int tx = 0; tx < kTileSize; ++tx) {
            int x = tileX * kTileSize + tx, y = tileY * kTileSize + ty;
            if (x >= g.width || y >= g.height) continue;
            const GBufferSample* s = g.pixel(x, y);
            for (int k = 0; k < g.samplesPerPixel; ++k) {
                if (!s[k].valid()) continue;
                // Offset the receiver towards its visible side once, here.
                glm::vec3 p = s[k].position + tracer.epsilon() * s[k].normal;
                samples.px.push_back(p.x), samples.py.push_back(p.y), samples.pz.push_back(p.z);
                samples.nx.push_back(s[k].normal.x), samples.ny.push_back(s[k].normal.y), samples.nz.push_back(s[k].normal.z);
                samples.albedoOverPi.push_back(s[k].albedo * (kInvPi * invSpp));
                samples.pixel.push_back(static_cast<uint16_t>(ty * kTileSize + tx));
            }
        }
    out.tileX = tileX;
    out.tileY = tileY;
    out.rgb.assign(forest.trees.size() * kTilePixels, glm::vec3(0.0f));
    out.nonBlack.assign(forest.trees.size(), 0);
    out.occlusionRays = 0;
    const size_t n = samples.pixel.size();
    if (n == 0) return;

    const float gMax = settings.maxGeometryTerm;
    RayPacket16 packet;
    int valid[16];
    uint32_t laneSample[16];
    float laneG[16];
    for (size_t t = 0; t < forest.trees.size(); ++t) {
        const Tree& tree = forest.trees[t];
        glm::vec3* image = &out.rgb[t * kTilePixels];
        bool any = false;
        for (uint32_t vi = 0; vi < tree.vplCount; ++vi) {
            const Vpl& v = forest.vpls[tree.firstVpl + vi];
            const glm::vec3 emitted = v.fluxArriving * v.albedo * kInvPi;  // Φ_v ρ_v / π
            const glm::vec3 origin = v.position + tracer.epsilon() * v.normal;
            int lanes = 0;
            auto flush = [&] {
                for (int l = lanes; l < 16; ++l) valid[l] = 0;
                tracer.occluded16(valid, packet, true);
                out.occlusionRays += static_cast<uint64_t>(lanes);
                for (int l = 0; l < lanes; ++l) {
                    if (packet.tfar[l] < 0.0f) continue;
                    uint32_t i = laneSample[l];
                    image[samples.pixel[i]] += (laneG[l] * emitted) * samples.albedoOverPi[i];
                    any = true;
                }
                lanes = 0;
            };
            for (size_t i = 0; i < n; ++i) {
                float dx = samples.px[i] - origin.x, dy = samples.py[i] - origin.y, dz = samples.pz[i] - origin.z;
                float d2 = dx * dx + dy * dy + dz * dz;
                float cosV = v.normal.x * dx + v.normal.y * dy + v.normal.z * dz;
                float cosX = -(samples.nx[i] * dx + samples.ny[i] * dy + samples.nz[i] * dz);
                if (cosV <= 0.0f || cosX <= 0.0f || !(d2 > 0.0f)) continue;
                float dist = std::sqrt(d2);
                float geometry = std::fmin(cosV * cosX / (d2 * d2), gMax);
                float inv = 1.0f / dist;
                packet.orgX[lanes] = origin.x, packet.orgY[lanes] = origin.y, packet.orgZ[lanes] = origin.z;
                packet.tnear[lanes] = 0.0f;
                packet.dirX[lanes] = dx * inv, packet.dirY[lanes] = dy * inv, packet.dirZ[lanes] = dz * inv;
                packet.time[lanes] = 0.0f;
                packet.tfar[lanes] = dist - tracer.epsilon();
                packet.mask[lanes] = ~0u, packet.id[lanes] = 0, packet.flags[lanes] = 0;
                valid[lanes] = -1;
                laneSample[lanes] = static_cast<uint32_t>(i);
                laneG[lanes] = geometry;
                if (++lanes == 16) flush();
            }
            if (lanes > 0) flush();
        }
        out.nonBlack[t] = any ? 1 : 0;
    }
}

}  // namespace relume
