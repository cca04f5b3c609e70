// The precompute's part of the estimator (docs/estimator.md): trees and
// their VPL flux, gathering, and the transport of the gathered images against
// the reference path tracer. D(s) and W(s) are tested in tests/estimator.
#include <cmath>

#include <gtest/gtest.h>

#include "relume/estimator/estimator.h"
#include "relume/precompute/gather.h"
#include "relume/precompute/gbuffer.h"
#include "relume/precompute/keys.h"
#include "relume/precompute/trees.h"
#include "relume/scene/emission.h"
#include "relume/scene/gltf_writer.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"
#include "relume/tools/reference.h"
#include "test_support.h"

using namespace relume;

namespace {

class CornellBox : public ::testing::Test {
  protected:
    void SetUp() override {
        defaultCornellScene(8).write(dir_.file("box.gltf"));
        scene_ = loadGltf(dir_.file("box.gltf"));
        tracer_ = std::make_unique<RayTracer>(scene_);
        keys_ = keysFromAnimation(scene_.light(), scene_.light().frameTimes(), 1);
    }
    test::TempDir dir_;
    Scene scene_;
    std::unique_ptr<RayTracer> tracer_;
    std::vector<Key> keys_;
};

}  // namespace

TEST_F(CornellBox, VplFluxesFollowTheSplitAndRussianRoulette) {
    ShootSettings s;
    s.split = 10;
    Forest f = shootForest(scene_, *tracer_, keys_, s);
    ASSERT_EQ(f.trees.size(), keys_.size());
    int hits = 0;
    for (const Tree& t : f.trees) {
        if (!t.hit) {  // escaped through the open side: a tree without VPLs
            EXPECT_EQ(t.vplCount, 0u);
            continue;
        }
        ++hits;
        const Vpl& first = f.vpls[t.firstVpl];
        EXPECT_EQ(first.fluxArriving, glm::vec3(1.0f));
        EXPECT_EQ(first.position, t.x1);
        // n1 faces the light.
        EXPECT_GT(glm::dot(t.n1, keys_[t.key].light.positionWorld - t.x1), 0.0f);
        // Every child's second vertex carries ρ1 / S.
        int atSplit = 0;
        for (uint32_t i = 1; i < t.vplCount; ++i)
            atSplit += glm::length(f.vpls[t.firstVpl + i].fluxArriving - t.rho1 / 10.0f) < 1e-7f;
        EXPECT_GE(atSplit, 5);  // most of the 10 children hit something
    }
    EXPECT_GE(hits, static_cast<int>(f.trees.size()) - 2);
}

TEST_F(CornellBox, DependentSamplingReusesTheRandomNumbers) {
    ShootSettings s;
    s.dependent = true;
    Forest f = shootForest(scene_, *tracer_, keys_, s);
    for (const Tree& t : f.trees) EXPECT_EQ(t.omega0, f.trees[0].omega0);
    s.dependent = false;
    Forest g = shootForest(scene_, *tracer_, keys_, s);
    EXPECT_NE(g.trees[1].omega0, g.trees[0].omega0);
}

TEST_F(CornellBox, ShootingIsIndependentOfTheThreadCount) {
    ShootSettings s;
    s.threads = 1;
    Forest one = shootForest(scene_, *tracer_, keys_, s);
    s.threads = 2;
    Forest two = shootForest(scene_, *tracer_, keys_, s);
    ASSERT_EQ(one.vpls.size(), two.vpls.size());
    for (size_t i = 0; i < one.vpls.size(); ++i)
        EXPECT_EQ(one.vpls[i].position, two.vpls[i].position);
}

TEST(SpotEmission, DensityIntegratesToOneAndSamplingFollowsIt) {
    PunctualLight l = parseLightSpec("pos=0,0,0 spot=0,0,1,15,40");
    // ∫ pl dω = 1 (midpoint rule in cosθ, double).
    const int n = 200000;
    double integral = 0.0, meanCos = 0.0;
    for (int i = 0; i < n; ++i) {
        double c = -1.0 + (i + 0.5) * 2.0 / n;
        double s = std::sqrt(1 - c * c);
        double p = static_cast<double>(
            emissionDensity(l, glm::vec3(static_cast<float>(s), 0.0f, static_cast<float>(c))));
        integral += 2 * 3.141592653589793 * p * 2.0 / n;
        meanCos += 2 * 3.141592653589793 * p * c * 2.0 / n;
    }
    EXPECT_NEAR(integral, 1.0, 1e-4);
    // Samples: all inside the outer cone, with the density's mean cosθ
    // (σ(cosθ) < 0.1 here, so 100k samples give s.e. < 3e-4; tolerance 2e-3).
    Rng rng(9, 0);
    double sampled = 0.0;
    for (int i = 0; i < 100000; ++i) {
        glm::vec3 d = sampleEmission(l, rng.uniform(), rng.uniform(), rng.uniform());
        ASSERT_GE(d.z, std::cos(40.0f * kPi / 180.0f) - 1e-5f);
        sampled += static_cast<double>(d.z);
    }
    EXPECT_NEAR(sampled / 100000, meanCos, 2e-3);
}

namespace {

// Whether any surface lies within `radius` of G-buffer sample x on its visible
// side (64 short probe rays, fixed seed). The clamp G ≤ G_max can only bind
// where a VPL is closer than 1/√G_max, so pixels without such a neighbour are
// free of clamp bias.
bool nearAnotherSurface(const RayTracer& tracer, const glm::vec3& x, const glm::vec3& n,
                        float radius, Rng& rng) {
    for (int i = 0; i < 64; ++i) {
        glm::vec3 d = sampleCosineHemisphere(n, rng.uniform(), rng.uniform());
        if (tracer.occluded(x + tracer.epsilon() * n, d, radius)) return true;
    }
    return false;
}

}  // namespace

// With reuse off and many trees, the indirect layer of a key frame matches
// relume-reference's indirect layer of the same frame, away from the corners
// that the clamp darkens.
//
// Estimate: L_ind(x) = Σ_{s of key f} I / (n_f · pl_f) · I_s(x) (no reuse).
// Both sides are unbiased estimates of the same pixel integral (the reference
// with 1024 paths per pixel, the VPLs with 3000 trees of split 10 gathered
// at 4 G-buffer samples per pixel); the
// comparison is over 6×6-pixel blocks of a 24×24 image. Tolerances: 4 % on
// the mean over all unclamped pixels (measured: within ±1.5 % over four shot
// seeds), and every block within 4 standard errors of its tree-sampling noise
// (plus 1 % for the reference's own noise): a false alarm has probability
// ~1e-4 per block, while a factor such as π or a missing bounce (≥ 15 %
// everywhere) is tens of standard errors. Seeds are fixed: deterministic.
TEST(Transport, NoReuseIndirectMatchesTheReferencePathTracer) {
    test::TempDir dir;
    defaultCornellScene(4).write(dir.file("box.gltf"));
    Scene scene = loadGltf(dir.file("box.gltf"));
    RayTracer tracer(scene);
    const Camera& camera = scene.camera();
    const PunctualLight light = scene.light().at(scene.light().frameTimes()[0]);
    const int res = 24, spp = 4;
    const uint32_t trees = 3000;

    std::vector<Key> keys = {Key{light, trees, 0.0}};
    ShootSettings shoot;
    shoot.seed = 5;
    Forest forest = shootForest(scene, tracer, keys, shoot);
    GBuffer gbuffer = renderGBuffer(scene, tracer, camera, res, res, spp, 5);
    GatherSettings gather;
    const float clampDistance = 0.05f;  // G_max = 400 / m²
    gather.maxGeometryTerm = 1.0f / (clampDistance * clampDistance);
    TileImages tile;
    gatherTile(forest, gbuffer, tracer, gather, 0, 0, tile);

    // No-reuse weights: I / (n_f · pl_f) = 4π I / n_f for an isotropic key.
    const glm::vec3 w = light.intensityWattsPerSr * (4.0f * kPi / static_cast<float>(trees));
    ImageRGB estimate(res, res);
    for (size_t t = 0; t < forest.trees.size(); ++t)
        for (int y = 0; y < res; ++y)
            for (int x = 0; x < res; ++x)
                estimate.at(x, y) += w * tile.rgb[t * kTileSize * kTileSize + y * kTileSize + x];

    ReferenceSettings rs;
    rs.width = rs.height = res;
    rs.samplesPerPixel = 1024;
    rs.seed = 77;
    rs.quiet = true;
    ReferenceImage reference = renderReference(scene, tracer, camera, light, rs);

    // Pixels free of clamp bias: no G-buffer sample has another surface within 2 × clampDistance.
    std::vector<bool> clean(static_cast<size_t>(res * res), true);
    Rng probe(3, 0);
    for (int y = 0; y < res; ++y)
        for (int x = 0; x < res; ++x)
            for (int k = 0; k < spp; ++k) {
                const GBufferSample& s = gbuffer.pixel(x, y)[k];
                if (s.valid() &&
                    nearAnotherSurface(tracer, s.position, s.normal, 2.0f * clampDistance, probe))
                    clean[static_cast<size_t>(y * res + x)] = false;
            }
    // Per 6×6 block: the estimate E = Σ_t b_t is a sum over iid trees, so its
    // standard error comes from the spread of the per-tree block sums b_t.
    double sumEst = 0, sumRef = 0, worstSigmas = 0, worstBlock = 0;
    int cleanPixels = 0, blocks = 0;
    std::vector<double> perTree(forest.trees.size());
    for (int by = 0; by < res; by += 6)
        for (int bx = 0; bx < res; bx += 6) {
            double e = 0, r = 0;
            int count = 0;
            std::fill(perTree.begin(), perTree.end(), 0.0);
            for (int y = by; y < by + 6; ++y)
                for (int x = bx; x < bx + 6; ++x) {
                    if (!clean[static_cast<size_t>(y * res + x)]) continue;
                    for (size_t t = 0; t < forest.trees.size(); ++t) {
                        glm::vec3 v = w * tile.rgb[t * kTileSize * kTileSize +
                                                   static_cast<size_t>(y * kTileSize + x)];
                        perTree[t] += static_cast<double>(v.x + v.y + v.z);
                    }
                    const glm::vec3& rv = reference.indirect.at(x, y);
                    r += static_cast<double>(rv.x + rv.y + rv.z);
                    ++count;
                }
            double mean = 0, var = 0;
            for (double b : perTree) e += b;
            mean = e / static_cast<double>(perTree.size());
            for (double b : perTree) var += (b - mean) * (b - mean);
            double standardError = std::sqrt(var * static_cast<double>(perTree.size()) /
                                             static_cast<double>(perTree.size() - 1));
            sumEst += e, sumRef += r, cleanPixels += count;
            if (count >= 18 && r > 0) {
                // 1 % of the reference stands for its own (smaller) noise.
                worstSigmas = std::max(worstSigmas, std::abs(e - r) / (standardError + 0.01 * r));
                worstBlock = std::max(worstBlock, std::abs(e / r - 1.0));
                ++blocks;
            }
        }
    ASSERT_GT(cleanPixels, res * res / 3);
    ASSERT_GE(blocks, 10);
    double meanError = sumEst / sumRef - 1.0;
    EXPECT_LT(std::abs(meanError), 0.04) << "mean relative error " << meanError;
    EXPECT_LT(worstSigmas, 4.0) << "worst block is " << worstSigmas << " standard errors off";
    RecordProperty("worst_block_sigmas", std::to_string(worstSigmas));
    RecordProperty("mean_relative_error", std::to_string(meanError));
    RecordProperty("worst_block_relative_error", std::to_string(worstBlock));
    RecordProperty("clean_pixels", std::to_string(cleanPixels));
    RecordProperty("blocks", std::to_string(blocks));
}

// The 4×4 discontinuity buffer traces 1/16 of the shadow rays and, after the
// geometry-aware filter, keeps the image's energy: it redistributes each
// block's VPL subsets, it does not drop any on smooth surfaces.
TEST_F(CornellBox, DiscontinuityBufferTracesAFractionOfTheRaysAndKeepsTheEnergy) {
    std::vector<Key> keys = keysFromAnimation(scene_.light(), {scene_.light().frameTimes()[0]}, 64);
    ShootSettings s;
    Forest forest = shootForest(scene_, *tracer_, keys, s);
    GBuffer g = renderGBuffer(scene_, *tracer_, scene_.camera(), 32, 32, 1, 1);
    GatherSettings full, interleaved;
    full.maxGeometryTerm = interleaved.maxGeometryTerm = 400.0f;
    interleaved.discontinuity = 4;
    TileImages a, b;
    gatherTile(forest, g, *tracer_, full, 0, 0, a);
    gatherTile(forest, g, *tracer_, interleaved, 0, 0, b);
    double ratio = static_cast<double>(b.occlusionRays) / static_cast<double>(a.occlusionRays);
    EXPECT_GT(ratio, 1.0 / 24.0);
    EXPECT_LT(ratio, 1.0 / 10.0);
    double ea = 0, eb = 0;
    for (size_t i = 0; i < a.rgb.size(); ++i)
        ea += static_cast<double>(a.rgb[i].x), eb += static_cast<double>(b.rgb[i].x);
    EXPECT_NEAR(eb / ea, 1.0, 0.05);
    RecordProperty("ray_ratio", std::to_string(ratio));
    RecordProperty("energy_ratio", std::to_string(eb / ea));
}
