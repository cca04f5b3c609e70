// Frames of a surface cache (relume-precompute --surface) from any camera.
//
// A surface cache's tree images are irradiance on a lightmap atlas (W/m² per
// unit of the tree's weight, transport/surface.h). For a camera, every pixel
// takes S stratified camera samples (the G-buffer's pixel filter); at a
// sample's hit x on triangle t,
//   L(x) = Σ_l (ρ(x)/π) E_l(x) V_l(x) + (ρ(x)/π) · Ẽ(x),
//   Ẽ(x) = Σ_i w_i E(texel_i),   E = Σ_s W(s) E_s  (CachePlayer::combine),
// the w_i bilinear in x's lightmap UV over the four texels around it, with
// the taps of another chart (or of no surface) dropped and the others scaled
// to sum to 1, so light never bleeds from a neighbouring chart of the atlas.
// Texels hold the front side of their triangle (glTF's counter-clockwise
// winding); a camera that sees a triangle's back gets no indirect light there.
// The frame is the mean over the pixel's samples.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "relume/core/image.h"
#include "relume/player/player.h"
#include "relume/player/visibility_raster.h"
#include "relume/scene/camera.h"
#include "relume/scene/light.h"

namespace relume {

// How a view finds what its camera samples see: the same triangles (but
// for samples within rounding of an edge) and the same hits either way.
enum class PrimaryVisibility {
    Automatic,  // the raster where the scene has no more triangles than the view has samples
    Raster,     // VisibilityRaster: a depth buffer (a walk-through's frames)
    RayTracer,  // Embree's packets of 16 (a scene of many more triangles than samples)
};

// A view of the scene: the camera and the image it makes.
struct SurfaceView {
    Camera camera;
    int width = 640, height = 360;
    int samplesPerPixel = 1;  // stratified camera samples per pixel
    // Their jitter: renderGBuffer's for the same seed, so that the bake's own
    // camera, size and samples see exactly its G-buffer's points.
    uint64_t seed = 1;
    PrimaryVisibility visibility = PrimaryVisibility::Automatic;
    // relume's kernels for this view (core/simd.h): the raster's depth test
    // and the direct light's point lights, AVX2 where the CPU has it and this
    // allows it; the same frame bit for bit either way.
    SimdLimit simd = simdLimit();
};

class SurfaceFrames {
  public:
    // Throws std::invalid_argument naming the cache when it is a screen
    // cache (no atlas). The player must outlive this object.
    explicit SurfaceFrames(const CachePlayer& player);
    ~SurfaceFrames();
    SurfaceFrames(const SurfaceFrames&) = delete;
    SurfaceFrames& operator=(const SurfaceFrames&) = delete;

    // The frame of `lights` seen by `view`: Frame::direct and ::indirect at
    // the view's size, the timings, the weights. A view's first frame makes
    // each row of camera samples (one ray each, their texel taps) and shades
    // it at once; the view's second frame keeps its rows for the frames
    // after: a still camera then traces only shadow rays. The same frame
    // either way, bit for bit. The combined atlas is kept for the next frame
    // of the same weights: a camera moving under still lights combines
    // nothing (FrameTiming::combine then ~0). Timings: visibility holds the
    // weights and a new view's camera samples, direct the shadow rays and
    // the lookups (a first frame's row tasks split between the two by their
    // own time). Errors as CachePlayer::render. Not thread-safe (one caller;
    // it runs in the player's pool).
    Frame render(const std::vector<PunctualLight>& lights, const SurfaceView& view);

    // Ẽ at barycentrics (b1, b2) of `triangle` in `atlas` (the combine of a
    // frame's weights, W/m² per texel): the chart-aware bilinear lookup
    // above, without the visibility test of split texels (a frame's has it).
    // Zero where no texel within two of the point is of its chart.
    glm::vec3 lookup(const ImageRGB& atlas, uint32_t triangle, float b1, float b2) const;

    // The atlas lit by `lights`, per texel of a surface (others 0): the
    // irradiance on the texel's front side in W/m², direct (Σ_l E_l V_l, one
    // shadow ray per texel and light) and indirect (the combine of the
    // lights' weights, kept as render() keeps it), what a game engine's
    // lightmap holds; and the radiance leaving the texel, (ρ/π)(direct +
    // indirect), what a viewer without lighting shows (W/(sr·m²)). Thread-
    // safety as render().
    struct LitAtlas {
        ImageRGB direct, indirect, radiance;
        ImageRGB sum;  // direct + indirect, W/m²
    };
    LitAtlas litAtlas(const std::vector<PunctualLight>& lights);

    int atlasWidth() const { return atlasWidth_; }
    int atlasHeight() const { return atlasHeight_; }
    static constexpr uint32_t kNoChart = 0xFFFFFFFFu;
    // Per texel (row-major): the chart whose surface it stands for, or kNoChart.
    const std::vector<uint32_t>& texelCharts() const { return texelChart_; }
    // Texels that do not see a neighbour of their chart over a chord lifted
    // half a texel off the surface (2 rays per texel on opening): geometry
    // stands between, as where a wall stands on a floor that runs on beneath
    // it. A camera sample whose bilinear quad holds such a pair (or a split
    // padding texel) reads those taps only where its point sees the texel's
    // (one more ray per such tap, per view), so light never leaks through a
    // wall thinner than a texel.
    uint64_t splitTexels() const { return splitTexels_; }

  private:
    struct Taps {
        uint32_t texel[4];
        float weight[4];  // 0 for a dropped tap
    };
    // The bilinear taps at barycentrics (b1, b2) of `triangle`, those of other
    // charts dropped; `splitTaps`, where given, gets the taps (bits 0..3)
    // whose visibility from the sample's point a frame checks.
    Taps tapsAt(uint32_t triangle, float b1, float b2, uint32_t* splitTaps = nullptr) const;
    void tapsInto(uint32_t triangle, float b1, float b2, Taps& taps, uint32_t* splitTaps) const;
    // A split tap is read only where the sample's point (position, normal
    // facing the camera) sees the texel's: seeEachOther's chord, a ray per
    // split tap, traced for a whole row of samples in packets of 16.
    struct SplitCheck {
        uint32_t sample, tap;  // index into the row's taps, tap 0..3
        Ray ray;               // the empty ray where the points (nearly) coincide: seen
    };
    void addSplitChecks(uint32_t sample, const Taps& taps, uint32_t splitTaps,
                        const glm::vec3& position, const glm::vec3& normal,
                        std::vector<SplitCheck>& out) const;
    // Drops the blocked taps of `taps` (the row's, indexed by SplitCheck::sample)
    // and scales each checked sample's others to sum to 1; clears `checks`.
    void resolveSplitChecks(std::vector<SplitCheck>& checks, Taps* taps) const;
    void findSplitTexels(const std::vector<uint8_t>& interior);
    struct RowSamples;
    struct ViewSamples;
    // The view's samples' positions in their pixels and, for the raster,
    // their triangles (view_, its rows not kept).
    void traceView(const SurfaceView& view);
    // Image row y's samples of view_: hits, taps, split taps resolved.
    void makeRow(size_t y, RowSamples& out) const;
    // Every row of view_, kept for its next frames.
    void keepRows();
    // Adds row y's samples' light to f.direct and f.indirect; false where a
    // pixel of the row is not finite.
    bool shadeRow(size_t y, const RowSamples& row, const std::vector<PunctualLight>& lights,
                  const ImageRGB& atlas, SimdLimit simd, Frame& f) const;
    // The combined atlas for these lights and their weights, with the
    // compensation's near field where the cache holds one (kept while the
    // weights stay).
    const ImageRGB& combinedAtlas(const std::vector<PunctualLight>& lights,
                                  const std::vector<float>& weights, FrameTiming* timing);

    const CachePlayer& player_;
    int atlasWidth_ = 0, atlasHeight_ = 0;
    std::vector<uint32_t> texelChart_;
    std::vector<uint32_t> chartOfTriangle_;
    std::vector<glm::vec2> uvOfVertex_;  // 3 per triangle, in texels
    // Per texel, flags: kSplit (geometry between it and a neighbour),
    // kBlockedRight / kBlockedDown (between it and texel x + 1 / y + 1, both
    // interior), kSplitPadding (a padding texel next to a split one).
    static constexpr uint8_t kSplit = 1, kBlockedRight = 2, kBlockedDown = 4, kSplitPadding = 8;
    std::vector<uint8_t> split_;
    // Per texel (x, y): the chart of the bilinear quad it anchors (texels x..x
    // + 1 by y..y + 1) where all four stand for that chart and no tap of it
    // would be checked (no blocked pair in the quad, no split padding), else
    // kNoChart. A sample inside such a quad of its own chart reads this one
    // value instead of four charts and four flags (tapsInto's common case).
    std::vector<uint32_t> quadChart_;
    uint64_t splitTexels_ = 0;
    float splitLift_ = 0.0f;  // the visibility tests' lift off the surface: half a texel
    std::unique_ptr<ViewSamples> view_;
    std::unique_ptr<VisibilityRaster> raster_;  // made on the first raster view
    // The last frame's combined atlas and the weights it was combined with.
    std::shared_ptr<const ImageRGB> atlas_;
    std::vector<float> atlasWeights_;
};

// A lit atlas as the files a game engine or a glTF viewer reads
// (relume-player --lightmaps and --gltf, relume-view's Export).
// The lightmap's EXR layers: "" (direct + indirect), "direct" and
// "indirect", W/m² on the texels' front sides (pointers into `atlas`, which
// outlives them).
std::vector<ExrLayer> lightmapLayers(const SurfaceFrames::LitAtlas& atlas);
// frameAttributes (playback.h) and what the layers hold.
std::map<std::string, std::string> lightmapAttributes(const std::string& renderer,
                                                      const std::string& cacheDir,
                                                      const std::vector<PunctualLight>& lights);
// The scene lit by the atlas, as binary glTF bytes (writeLitGlb: the cache's
// atlas UVs as TEXCOORD_1, the radiance tone-mapped by `exposureStops` as an
// sRGB PNG).
std::string litAtlasGlb(const CachePlayer& player, const SurfaceFrames::LitAtlas& atlas,
                        float exposureStops, const std::string& generator);

}  // namespace relume
