// Gathering: the image I_s(x) of every tree s at the G-buffer samples of one
// tile (docs/estimator.md, "A tree's image"):
//   I_s(x) = Σ_v Φ_v · (ρ_v/π) · min(G, G_max) · V(v, x) · (ρ_x/π),
//   G = cosθ_v · cosθ_x / |x − v|²,
// averaged over the pixel's samples. The clamp G_max bounds the geometry
// term near corners (biased, by a measured amount; docs/precompute.md).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include <glm/glm.hpp>

#include "relume/scene/ray_tracer.h"

namespace relume {

class RayTracer;
struct Compensation;
struct Forest;
struct GBuffer;

inline constexpr int kTileSize = 32;  // pixels per tile side; one tile of RGBE is 4 KiB

struct GatherSettings {
    float maxGeometryTerm = 1e30f;  // G_max in 1/m²
    // Discontinuity buffer (paper §2.4): with n > 1, the pixels of each n×n
    // block share out a tree's VPLs (VPL v goes to block class (v + h_s) mod n²,
    // h_s a per-tree offset), so each pixel traces 1/n² of the shadow rays;
    // then every pixel sums the partial irradiances of the block's pixels
    // whose geometry is similar (normals within ~25°, each other's point within
    // ~3° of the tangent plane), scaled by n² / (number similar). 0 or 1: off.
    int discontinuity = 0;
    // Bias compensation (estimator/compensation.h): the chain points of every
    // G-buffer sample, gathered as extra receivers of the sample's pixel with
    // weight T_j. Not owned; null or empty: off. With the discontinuity buffer
    // a chain point takes its pixel's class and no block mates.
    const Compensation* compensation = nullptr;
    // A surface cache's texels (transport/surface.h): the receivers' ρ_x/π is
    // left out, so each image holds the irradiance E_s(x) = Σ_v Φ_v (ρ_v/π)
    // min(G, G_max) V in W/m² per unit of the tree's weight, which the player
    // multiplies by the albedo of whatever camera ray hits x.
    bool irradiance = false;
    // With the discontinuity buffer: block mates also lie within this
    // distance of each other (scene units; 0: no bound). Neighbouring texels
    // of an atlas may stand for distant points (two charts side by side),
    // where neighbouring pixels of a screen rarely do with similar geometry.
    float maxMateDistance = 0.0f;
};

// Per-tree images of one tile: tree t's pixel (px, py) of the tile is
// rgb[(t · kTileSize² + py · kTileSize + px)] in W/(sr·m²) per unit of the
// tree's weight. Pixels outside the image are zero.
struct TileImages {
    int tileX = 0, tileY = 0;
    std::vector<glm::vec3> rgb;
    std::vector<uint8_t> nonBlack;  // per tree: any pixel non-zero
    uint64_t occlusionRays = 0;
};

// Thread-safe: call concurrently for different tiles. `out` is reused between
// calls to avoid allocation.
void gatherTile(const Forest& forest, const GBuffer& gbuffer, const RayTracer& tracer,
                const GatherSettings& settings, int tileX, int tileY, TileImages& out);

// What gathering one tile needs before any tree, light-independent: the
// tile's G-buffer samples (and compensation chain points) grouped by
// discontinuity class, and with the discontinuity buffer each sample's
// similar block mates (the n² × n² similarity tests of every block). A live
// engine prepares every tile once and gathers each new tree against it.
class PreparedTile {
  public:
    PreparedTile();
    ~PreparedTile();
    PreparedTile(PreparedTile&&) noexcept;
    PreparedTile& operator=(PreparedTile&&) noexcept;
    size_t bytes() const;  // memory held

  private:
    struct Data;
    friend void prepareTile(const GBuffer&, const RayTracer&, const GatherSettings&, int, int,
                            PreparedTile&);
    friend void gatherTile(const Forest&, const PreparedTile&, const RayTracer&,
                           const GatherSettings&, TileImages&);
    std::unique_ptr<Data> data_;
};

// Prepares tile (tileX, tileY) for `settings` (its discontinuity buffer and
// compensation; the geometry term bound does not matter here).
void prepareTile(const GBuffer& gbuffer, const RayTracer& tracer, const GatherSettings& settings,
                 int tileX, int tileY, PreparedTile& prepared);
// The tile's images as gatherTile above gives them, bit for bit, from a tile
// prepared with the same G-buffer and settings. Thread-safe for concurrent calls.
void gatherTile(const Forest& forest, const PreparedTile& prepared, const RayTracer& tracer,
                const GatherSettings& settings, TileImages& out);

// The occlusion packets gatherTile traces for one tile, in the same order,
// without shading: for benchmarking the gather loop against bare Embree.
// Inactive lanes have tnear > tfar. Appends to `packets`.
void collectGatherPackets(const Forest& forest, const GBuffer& gbuffer, const RayTracer& tracer,
                          const GatherSettings& settings, int tileX, int tileY,
                          std::vector<RayPacket16>& packets);

}  // namespace relume
