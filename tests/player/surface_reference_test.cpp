// A surface cache's frames from viewpoints the bake never saw against the
// reference path tracer (issue 27: "from three new viewpoints it matches
// relume-reference statistically"). The model is tests/transport/trees_test.cpp's
// Transport.NoReuseIndirectMatchesTheReferencePathTracer, for a screen cache.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "relume/cache_format/reader.h"
#include "relume/core/image.h"
#include "relume/player/player.h"
#include "relume/player/surface_frames.h"
#include "relume/precompute/precompute.h"
#include "relume/scene/camera.h"
#include "relume/scene/gbuffer.h"
#include "relume/scene/gltf_writer.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"
#include "relume/tools/reference.h"
#include "relume/transport/surface.h"
#include "test_support.h"

using namespace relume;

namespace {

// Whether any surface lies within `radius` of the point x on its side n (64
// short probe rays, cosine-distributed, from `rng`): trees_test.cpp's probe.
// The clamp G ≤ G_max = 1/c² binds only where a VPL lies closer than c, and
// a VPL on x's own plane has cos θ_x = 0, so a point with no other surface
// within c has no clamp bias.
bool nearAnotherSurface(const RayTracer& tracer, const glm::vec3& x, const glm::vec3& n,
                        float radius, Rng& rng) {
    for (int i = 0; i < 64; ++i) {
        const glm::vec3 d = sampleCosineHemisphere(n, rng.uniform(), rng.uniform());
        if (tracer.occluded(x + tracer.epsilon() * n, d, radius)) return true;
    }
    return false;
}

double rgbSum(const glm::vec3& v) {
    return double{v.x} + double{v.y} + double{v.z};
}

// Per block of the compared pixels: the mean of the K batch estimates of the
// block's indirect energy (Σ over its pixels of R + G + B, W/(sr·m²)) with
// its standard error, and the reference's with its own.
struct Block {
    double estimate = 0, estimateError = 0, reference = 0, referenceError = 0;
    int pixels = 0;
    double sigmas() const {
        return std::abs(estimate - reference) /
               std::sqrt(estimateError * estimateError + referenceError * referenceError);
    }
};

struct ViewCheck {
    double meanError = 0, meanSigmas = 0, worstSigmas = 0, worstBlock = 0;
    int pixels = 0, blocks = 0;
};

}  // namespace

// Three viewpoints the bake never saw, against relume-reference.
//
// The cache: the bundled Cornell box (2 m; relume's own atlas of h = 8 cm
// texels, 96 × 96), one key (the light's first frame, (1.55, 1.45, 1), 15 W),
// so no reuse and every tree's balance weight is I / n; clamp c = 5 cm
// (G_max = 400 / m²), no compensation; stratified emission, split 10, no
// depth limit. Its indirect layer from a view is
//   L̂(x) = (ρ(x)/π) · Σ_i w_i Σ_s (I/n) E_s(texel_i)   (W/(sr·m²)),
// linear in the trees, so K = 16 independent caches of 100 trees each (bake
// seeds 1000 + k) give K iid unbiased estimates of the same frame, each with
// its own camera jitter (view seed 1000 + k: the pixel-sampling noise of
// SurfaceFrames' 4 camera samples per pixel is in their spread too). The
// frame under test is their mean (1600 trees, 64 camera samples per pixel);
// the standard error of a block's energy (Σ over its pixels of R + G + B) is
// the spread of its K values / √K, 15 degrees of freedom (stratification
// acts within a batch, so the batches stay iid). The reference: 8 renders
// of 128 paths per pixel (seeds 77 + j); its standard error from the
// per-pixel spread of the 8 (its pixels are independent streams: a block's
// variance is the sum of its pixels'). Both 24 × 24 pixels, compared over
// 6 × 6-pixel blocks (those with at least half their pixels compared) and
// over each whole view.
//
// The viewpoints (the bake's camera: eye (1, 1, −2.85) looking along +z,
// 39°; none of these is near it):
//   A: inside the box, high in the front-left corner, looking down across
//      the short block at the tall block and the red wall: eye (0.25, 1.3,
//      0.2) → (1.7, 0.5, 1.7), 70°;
//   B: inside, high by the red wall, looking down across the floor at the
//      short block and the green wall: eye (1.7, 1.7, 0.4) → (0.5, 0.2,
//      1.2), 60°;
//   C: in front of the box, off its axis, looking up into the back-left
//      ceiling corner: eye (1.5, 1.3, −1.2) → (0.6, 1.6, 1.8), 45°.
//
// Bias allowed: none is added to the tolerances; the test is built to leave
// out what would need it. The clamp's: only pixels none of whose camera
// samples (in any of the K jitters) has another surface within 2c + 2h are
// compared (a lookup reads texels up to √2·h away, and a texel is free of
// clamp bias with no other surface within c; the model test takes 2c), so
// 27 to 39 % of each view is left out: the creases, the corners and the
// blocks' feet. The atlas': bilinear interpolation of E between texel
// centres errs by at most h²/8 · |∂²E| per axis, ≲ 0.2 % where E varies on
// the box's scale (|E''/E| ≲ 1/(0.5 m)²); measured with the same trees and
// pixels, the views' means at 8 and at 4 cm texels differ by at most 0.03 %.
//
// Tolerances: per view, the mean relative error within 3 %, and every block
// within 4 standard errors of the estimate and the reference combined (a t
// of 15 degrees of freedom beyond 4 has probability ~1e-3 per block). The
// views' standard errors are 0.5 to 0.7 % of their means (the estimate's;
// the reference's 0.4 %), a block's about 2 %. Measured: mean errors −0.1,
// −0.7 and −0.4 %, worst blocks 2.3, 1.9 and 1.6 standard errors (over five
// other seed sets at most 1.8 % and 2.9). What fails it (each tried): the
// lookup × 1.05 (means +4.3 to +4.9 %) or × 1.1 (+9.3 to +9.9 %, blocks 7
// standard errors), ρ/π or π dropped, ρ applied twice (−32 %), the light
// of the fourth bounce on missing (maxDepth 3: −9 to −11 %), the lookup half
// a texel off (blocks 4.1 to 4.7 standard errors) or reading another
// chart's texels (35 to 46). Dropping the chart rule passes here: relume's
// atlas leaves 6 texels between charts, so no tap reaches another chart
// (SurfaceFrames.ALookupNeverMixesTwoCharts tests the rule on a tight
// atlas). Seeds fixed: deterministic (the bakes, the reference and the
// frames do not depend on the thread count). About 5 s on 2 cores.
TEST(SurfaceReference, NewViewpointsMatchThePathTracer) {
    constexpr int kRes = 24, kSpp = 4, kBlock = 6, kBatches = 16, kReferenceBatches = 8;
    constexpr int kReferenceSpp = 128;
    constexpr uint32_t kTreesPerBatch = 100;
    constexpr double kTexel = 0.08;  // h, m
    constexpr float kClamp = 0.05f;  // c, m
    const auto start = std::chrono::steady_clock::now();
    auto seconds = [&] {
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    };
    test::TempDir dir;
    const std::string scenePath = dir.file("box.gltf");
    defaultCornellScene(1).write(scenePath);
    const Scene scene = loadGltf(scenePath);
    const RayTracer tracer(scene);
    const PunctualLight light = scene.light().at(scene.light().frameTimes()[0]);
    const std::vector<Camera> cameras = {
        parseCameraSpec("eye=0.25,1.3,0.2 target=1.7,0.5,1.7 fov=70"),
        parseCameraSpec("eye=1.7,1.7,0.4 target=0.5,0.2,1.2 fov=60"),
        parseCameraSpec("eye=1.5,1.3,-1.2 target=0.6,1.6,1.8 fov=45"),
    };
    const size_t views = cameras.size(), pixels = static_cast<size_t>(kRes * kRes);
    // Batch k's bake seed and camera jitter.
    auto batchSeed = [](int k) { return static_cast<uint64_t>(1000 + k); };

    // The pixels compared: none of their camera samples, in any batch's
    // jitter (renderGBuffer's for the same seed: SurfaceFrames' samples),
    // within 2c + 2h of another surface.
    const float radius = 2.0f * kClamp + 2.0f * static_cast<float>(kTexel);
    std::vector<std::vector<bool>> use(views, std::vector<bool>(pixels, true));
    Rng probe(3, 0);
    for (size_t v = 0; v < views; ++v)
        for (int k = 0; k < kBatches; ++k) {
            const GBuffer g =
                renderGBuffer(scene, tracer, cameras[v], kRes, kRes, kSpp, batchSeed(k));
            for (size_t i = 0; i < g.samples.size(); ++i) {
                const GBufferSample& s = g.samples[i];
                if (use[v][i / kSpp] && s.valid() &&
                    nearAnotherSurface(tracer, s.position, s.normal, radius, probe))
                    use[v][i / kSpp] = false;
            }
        }

    // The reference: per pixel, the mean of the 8 renders and that mean's variance.
    std::vector<std::vector<double>> refMean(views, std::vector<double>(pixels, 0.0));
    std::vector<std::vector<double>> refVar(views, std::vector<double>(pixels, 0.0));
    for (size_t v = 0; v < views; ++v) {
        std::vector<double> sum2(pixels, 0.0);
        for (int j = 0; j < kReferenceBatches; ++j) {
            ReferenceSettings rs;
            rs.width = rs.height = kRes;
            rs.samplesPerPixel = kReferenceSpp;
            rs.seed = static_cast<uint64_t>(77 + j);
            rs.quiet = true;
            const ReferenceImage r = renderReference(scene, tracer, cameras[v], light, rs);
            for (size_t i = 0; i < pixels; ++i) {
                const double e = rgbSum(r.indirect.pixels[i]);
                refMean[v][i] += e / kReferenceBatches;
                sum2[i] += e * e;
            }
        }
        for (size_t i = 0; i < pixels; ++i)
            refVar[v][i] =
                std::max(0.0, sum2[i] / kReferenceBatches - refMean[v][i] * refMean[v][i]) /
                (kReferenceBatches - 1);
    }
    const double referenceSeconds = seconds();

    // The K caches, and per view and batch the indirect energy of every pixel.
    const SurfaceTexels atlas = makeSurfaceTexels(scene, kTexel, 0);
    std::vector<std::vector<std::vector<double>>> batch(
        views, std::vector<std::vector<double>>(kBatches, std::vector<double>(pixels, 0.0)));
    for (int k = 0; k < kBatches; ++k) {
        PrecomputeSettings s;
        s.surface = true;
        s.texelSize = kTexel;
        s.width = static_cast<int>(atlas.atlas.width);
        s.height = static_cast<int>(atlas.atlas.height);
        s.samplesPerPixel = 1;
        s.clampDistance = kClamp;
        s.stratified = true;
        s.seed = batchSeed(k);
        s.quiet = true;
        s.syncToDisk = false;
        const std::vector<Key> keys = {Key{light, kTreesPerBatch, 0.0}};
        const std::string cacheDir = dir.file("surface-" + std::to_string(k));
        runPrecompute(scene, scene.camera(), keys, s, cacheDir,
                      recordedSettings(s, keys, scenePath), false);
        CachePlayer player(cacheDir, {});
        ASSERT_TRUE(player.reader().manifest().surface());
        SurfaceFrames frames(player);
        for (size_t v = 0; v < views; ++v) {
            SurfaceView view;
            view.camera = cameras[v];
            view.width = view.height = kRes;
            view.samplesPerPixel = kSpp;
            view.seed = batchSeed(k);
            const Frame f = frames.render({light}, view);
            for (size_t i = 0; i < pixels; ++i) batch[v][k][i] = rgbSum(f.indirect.pixels[i]);
        }
        std::filesystem::remove_all(cacheDir);
    }

    // The pixels `use` of a size × size square at (x0, y0): the estimate, the
    // reference and their standard errors.
    auto blockOf = [&](size_t v, int x0, int y0, int size) {
        Block b;
        std::vector<double> perBatch(kBatches, 0.0);
        for (int y = y0; y < y0 + size; ++y)
            for (int x = x0; x < x0 + size; ++x) {
                const size_t i = static_cast<size_t>(y * kRes + x);
                if (!use[v][i]) continue;
                for (size_t k = 0; k < perBatch.size(); ++k) perBatch[k] += batch[v][k][i];
                b.reference += refMean[v][i];
                b.referenceError += refVar[v][i];
                ++b.pixels;
            }
        double var = 0;
        for (double e : perBatch) b.estimate += e / kBatches;
        for (double e : perBatch) var += (e - b.estimate) * (e - b.estimate);
        b.estimateError = std::sqrt(var / (kBatches - 1) / kBatches);
        b.referenceError = std::sqrt(b.referenceError);
        return b;
    };
    for (size_t v = 0; v < views; ++v) {
        ViewCheck c;
        double blockError = 0;  // the mean over the blocks of their relative standard errors
        for (int by = 0; by < kRes; by += kBlock)
            for (int bx = 0; bx < kRes; bx += kBlock) {
                const Block b = blockOf(v, bx, by, kBlock);
                if (b.pixels < kBlock * kBlock / 2 || b.reference <= 0) continue;
                c.worstSigmas = std::max(c.worstSigmas, b.sigmas());
                c.worstBlock = std::max(c.worstBlock, std::abs(b.estimate / b.reference - 1.0));
                blockError += std::hypot(b.estimateError, b.referenceError) / b.reference;
                ++c.blocks;
            }
        const Block all = blockOf(v, 0, 0, kRes);
        c.meanError = all.estimate / all.reference - 1.0;
        c.meanSigmas = all.sigmas();
        c.pixels = all.pixels;
        const std::string tag(1, static_cast<char>('A' + v));
        std::printf(
            "view %s: %d pixels, %d blocks; mean %+.4f (%.2f sigma; estimate's standard error "
            "%.4f, reference's %.4f), worst block %.2f sigma (%.4f; blocks' mean relative "
            "standard error %.4f)\n",
            tag.c_str(), c.pixels, c.blocks, c.meanError, c.meanSigmas,
            all.estimateError / all.estimate, all.referenceError / all.reference, c.worstSigmas,
            c.worstBlock, blockError / std::max(c.blocks, 1));
        EXPECT_GT(c.pixels, kRes * kRes / 2) << "view " << tag;
        EXPECT_GE(c.blocks, 6) << "view " << tag;
        EXPECT_LT(std::abs(c.meanError), 0.03) << "view " << tag << ": mean relative error";
        EXPECT_LT(c.worstSigmas, 4.0) << "view " << tag << ": worst block's standard errors";
        RecordProperty(tag + "_mean_relative_error", std::to_string(c.meanError));
        RecordProperty(tag + "_mean_sigmas", std::to_string(c.meanSigmas));
        RecordProperty(tag + "_worst_block_sigmas", std::to_string(c.worstSigmas));
        RecordProperty(tag + "_worst_block_relative_error", std::to_string(c.worstBlock));
        RecordProperty(tag + "_block_relative_standard_error",
                       std::to_string(blockError / std::max(c.blocks, 1)));
        RecordProperty(tag + "_pixels", std::to_string(c.pixels));
    }
    std::printf("reference and mask %.2f s, %d caches %.2f s\n", referenceSeconds, kBatches,
                seconds() - referenceSeconds);
}
