// The transport's part of the estimator (docs/estimator.md): trees and
// their VPL flux, gathering, and the transport of the gathered images against
// the reference path tracer. D(s) and W(s) are tested in tests/estimator.
#include <cmath>

#include <gtest/gtest.h>

#include "relume/estimator/compensation.h"
#include "relume/estimator/estimator.h"
#include "relume/scene/emission.h"
#include "relume/scene/gbuffer.h"
#include "relume/scene/gltf_writer.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"
#include "relume/tools/reference.h"
#include "relume/transport/gather.h"
#include "relume/transport/keys.h"
#include "relume/transport/trees.h"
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

// Stratified emission (--stratify): the n trees of a key take one stratum
// each of both sample coordinates (n a power of two: the rotated Hammersley
// set is a (0, 1)-net in each), and a rotation moves every point uniformly,
// so each tree on its own is still distributed as pl_k.
TEST(StratifiedEmission, EachTreeTakesItsOwnStratumOfBothCoordinates) {
    for (uint32_t n : {1u, 8u, 64u, 256u}) {
        const glm::vec2 shift(0.37f, 0.81f);
        std::vector<int> a(n, 0), b(n, 0);
        for (uint32_t j = 0; j < n; ++j) {
            const glm::vec2 u = stratifiedEmissionSample(j, n, shift);
            ASSERT_GE(u.x, 0.0f);
            ASSERT_LT(u.x, 1.0f);
            ASSERT_GE(u.y, 0.0f);
            ASSERT_LT(u.y, 1.0f);
            ++a[static_cast<size_t>(u.x * static_cast<float>(n))];
            ++b[static_cast<size_t>(u.y * static_cast<float>(n))];
        }
        for (uint32_t i = 0; i < n; ++i) {
            EXPECT_EQ(a[i], 1) << "n " << n << " stratum " << i;
            EXPECT_EQ(b[i], 1) << "n " << n << " stratum " << i;
        }
    }
    // Over uniform rotations, tree j's sample is uniform: mean 1/2, variance 1/12.
    Rng rng(4, 0);
    double sum = 0, squares = 0;
    const int rotations = 20000;
    for (int i = 0; i < rotations; ++i) {
        const float x = rng.uniform(), y = rng.uniform();
        const float u = stratifiedEmissionSample(5, 16, glm::vec2(x, y)).y;
        sum += static_cast<double>(u), squares += static_cast<double>(u) * static_cast<double>(u);
    }
    const double mean = sum / rotations, variance = squares / rotations - mean * mean;
    EXPECT_NEAR(mean, 0.5, 0.01);  // 5 standard errors (0.002)
    EXPECT_NEAR(variance, 1.0 / 12.0, 0.005);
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

namespace {

// The no-reuse estimate of a key frame against relume-reference, block by
// block (docs/estimator.md, "No reuse"):
//   L_ind(x) = Σ_{s of key f} I / (n_f · pl_f) · I_s(x) [+ the compensation's
//   light-dependent part, which is the same for every tree].
// Both sides are unbiased estimates of the same pixel integral (the reference
// with 1024 paths per pixel, the VPLs with 3000 trees of split 10 gathered at
// 4 G-buffer samples per pixel); the comparison is over 6×6-pixel blocks of a
// 24×24 image. Tolerances: 4 % on the mean over the pixels compared, and
// every block within 4 standard errors of its tree-sampling noise (plus 1 %
// for the reference's own noise): a false alarm has probability ~1e-4 per
// block, while a factor such as π or a missing bounce (≥ 15 % everywhere) is
// tens of standard errors. Seeds are fixed: deterministic.
struct TransportCheck {
    double meanError = 0, worstSigmas = 0, worstBlock = 0;
    int pixels = 0, blocks = 0;
};

class Transport : public ::testing::Test {
  protected:
    static constexpr int kRes = 24, kSpp = 4;
    static constexpr uint32_t kTrees = 3000;

    void SetUp() override {
        defaultCornellScene(4).write(dir_.file("box.gltf"));
        scene_ = loadGltf(dir_.file("box.gltf"));
        tracer_ = std::make_unique<RayTracer>(scene_);
        light_ = scene_.light().at(scene_.light().frameTimes()[0]);
        std::vector<Key> keys = {Key{light_, kTrees, 0.0}};
        ShootSettings shoot;
        shoot.seed = 5;
        forest_ = shootForest(scene_, *tracer_, keys, shoot);
        gbuffer_ = renderGBuffer(scene_, *tracer_, scene_.camera(), kRes, kRes, kSpp, 5);
        ReferenceSettings rs;
        rs.width = rs.height = kRes;
        rs.samplesPerPixel = 1024;
        rs.seed = 77;
        rs.quiet = true;
        reference_ = renderReference(scene_, *tracer_, scene_.camera(), light_, rs);
    }

    // Whether every G-buffer sample of pixel (x, y) is free of surfaces within `radius`.
    std::vector<bool> pixelsAwayFromSurfaces(float radius) const {
        std::vector<bool> clean(static_cast<size_t>(kRes * kRes), true);
        Rng probe(3, 0);
        for (int y = 0; y < kRes; ++y)
            for (int x = 0; x < kRes; ++x)
                for (int k = 0; k < kSpp; ++k) {
                    const GBufferSample& s = gbuffer_.pixel(x, y)[k];
                    if (s.valid() &&
                        nearAnotherSurface(*tracer_, s.position, s.normal, radius, probe))
                        clean[static_cast<size_t>(y * kRes + x)] = false;
                }
        return clean;
    }

    // The light-dependent part of the compensation, as relume-player adds it:
    // Σ_j T_j (ρ_j/π) E(y_j) / spp over the chain points of each pixel's samples.
    ImageRGB compensationOfTheLight(const Compensation& c) const {
        ImageRGB image(kRes, kRes);
        for (size_t i = 0; i + 1 < c.begin.size(); ++i)
            for (uint32_t j = 0; j < c.count(i); ++j) {
                const CompensationPoint& p = c.of(i)[j];
                if (!tracer_->visible(p.position, p.normal, light_.positionWorld)) continue;
                image.pixels[i / kSpp] += light_.irradianceAt(p.position, p.normal) * p.throughput *
                                          p.albedo * (kInvPi / static_cast<float>(kSpp));
            }
        return image;
    }

    // The estimate over a set of pixels, its standard error and the reference.
    struct Sum {
        double estimate = 0, standardError = 0, reference = 0;
        int pixels = 0;
        double sigmas() const {  // 1 % of the reference stands for its own (smaller) noise
            return std::abs(estimate - reference) / (standardError + 0.01 * reference);
        }
    };
    // The estimate E = Σ_t b_t (+ the extra image) is a sum over iid trees, so
    // its standard error comes from the spread of the per-tree sums b_t.
    Sum sumOver(const TileImages& tile, const std::vector<bool>& use, const ImageRGB* extra, int x0,
                int y0, int size) const {
        // No-reuse weights: I / (n_f · pl_f) = 4π I / n_f for an isotropic key.
        const glm::vec3 w = light_.intensityWattsPerSr * (4.0f * kPi / static_cast<float>(kTrees));
        Sum out;
        std::vector<double> perTree(forest_.trees.size(), 0.0);
        for (int y = y0; y < y0 + size; ++y)
            for (int x = x0; x < x0 + size; ++x) {
                if (!use[static_cast<size_t>(y * kRes + x)]) continue;
                for (size_t t = 0; t < forest_.trees.size(); ++t) {
                    glm::vec3 v = w * tile.rgb[t * kTileSize * kTileSize +
                                               static_cast<size_t>(y * kTileSize + x)];
                    perTree[t] += static_cast<double>(v.x + v.y + v.z);
                }
                if (extra) {
                    const glm::vec3& xv = extra->at(x, y);
                    out.estimate += static_cast<double>(xv.x + xv.y + xv.z);
                }
                const glm::vec3& rv = reference_.indirect.at(x, y);
                out.reference += static_cast<double>(rv.x + rv.y + rv.z);
                ++out.pixels;
            }
        double mean = 0, var = 0;
        for (double b : perTree) out.estimate += b, mean += b;
        mean /= static_cast<double>(perTree.size());
        for (double b : perTree) var += (b - mean) * (b - mean);
        out.standardError = std::sqrt(var * static_cast<double>(perTree.size()) /
                                      static_cast<double>(perTree.size() - 1));
        return out;
    }

    TileImages gather(const GatherSettings& settings) const {
        TileImages tile;
        gatherTile(forest_, gbuffer_, *tracer_, settings, 0, 0, tile);
        return tile;
    }

    // Per 6×6 block of the pixels `use`, and over all of them.
    TransportCheck check(const TileImages& tile, const std::vector<bool>& use,
                         const ImageRGB* extra) const {
        TransportCheck out;
        for (int by = 0; by < kRes; by += 6)
            for (int bx = 0; bx < kRes; bx += 6) {
                const Sum b = sumOver(tile, use, extra, bx, by, 6);
                if (b.pixels >= 18 && b.reference > 0) {
                    out.worstSigmas = std::max(out.worstSigmas, b.sigmas());
                    out.worstBlock =
                        std::max(out.worstBlock, std::abs(b.estimate / b.reference - 1.0));
                    ++out.blocks;
                }
            }
        const Sum all = sumOver(tile, use, extra, 0, 0, kRes);
        out.meanError = all.estimate / all.reference - 1.0;
        out.pixels = all.pixels;
        return out;
    }

    void record(const char* tag, const TransportCheck& c) {
        const std::string t(tag);
        RecordProperty(t + "_worst_block_sigmas", std::to_string(c.worstSigmas));
        RecordProperty(t + "_mean_relative_error", std::to_string(c.meanError));
        RecordProperty(t + "_worst_block_relative_error", std::to_string(c.worstBlock));
        RecordProperty(t + "_pixels", std::to_string(c.pixels));
    }

    test::TempDir dir_;
    Scene scene_;
    std::unique_ptr<RayTracer> tracer_;
    PunctualLight light_;
    Forest forest_;
    GBuffer gbuffer_;
    ReferenceImage reference_;
};

}  // namespace

// With reuse off and many trees, the indirect layer of a key frame matches
// relume-reference's indirect layer away from the corners that the clamp
// darkens (no G-buffer sample within 2 × the clamp distance of another surface).
TEST_F(Transport, NoReuseIndirectMatchesTheReferencePathTracer) {
    GatherSettings settings;
    const float clampDistance = 0.05f;  // G_max = 400 / m²
    settings.maxGeometryTerm = 1.0f / (clampDistance * clampDistance);
    const TransportCheck c =
        check(gather(settings), pixelsAwayFromSurfaces(2.0f * clampDistance), nullptr);
    ASSERT_GT(c.pixels, kRes * kRes / 3);
    ASSERT_GE(c.blocks, 10);
    EXPECT_LT(std::abs(c.meanError), 0.04) << "mean relative error " << c.meanError;
    EXPECT_LT(c.worstSigmas, 4.0) << "worst block is " << c.worstSigmas << " standard errors off";
    record("clean", c);
}

// With bias compensation (estimator/compensation.h: the tree images gather at
// the chain points too, and the light's part is added as the player does),
// the match holds in every pixel, corners and creases included, with a clamp
// of a fifth of the box. The pixels near other surfaces (within 2 × the clamp
// distance), taken together, are within 4 standard errors of the reference;
// without the compensation the same pixels are more than 4 standard errors
// dark (measured: −9.4 %, 4.5 σ; compensated +1.8 %, 0.8 σ).
TEST_F(Transport, CompensatedIndirectMatchesTheReferenceInTheCornersToo) {
    const float clampDistance = 0.4f;  // G_max = 6.25 / m²; the box is 2 m wide
    GatherSettings settings;
    settings.maxGeometryTerm = 1.0f / (clampDistance * clampDistance);
    const std::vector<bool> every(static_cast<size_t>(kRes * kRes), true);
    std::vector<bool> near = pixelsAwayFromSurfaces(0.5f * clampDistance);
    for (size_t i = 0; i < near.size(); ++i) near[i] = !near[i];
    const TileImages clampedTile = gather(settings);
    const Sum clampedNear = sumOver(clampedTile, near, nullptr, 0, 0, kRes);
    ASSERT_GT(clampedNear.pixels, kRes * kRes / 4);
    EXPECT_GT(clampedNear.sigmas(), 4.0) << "the test cannot see the clamp's bias";

    const Compensation c = buildCompensation(
        scene_, *tracer_, gbuffer_.samples.size(),
        [&](size_t i, glm::vec3& p, glm::vec3& n, glm::vec3& a) {
            const GBufferSample& s = gbuffer_.samples[i];
            p = s.position, n = s.normal, a = s.albedo;
            return s.valid();
        },
        clampDistance, 16, 5);
    settings.compensation = &c;
    const TileImages tile = gather(settings);
    const ImageRGB ofTheLight = compensationOfTheLight(c);
    const Sum compensatedNear = sumOver(tile, near, &ofTheLight, 0, 0, kRes);
    EXPECT_LT(compensatedNear.sigmas(), 4.0)
        << "near other surfaces: " << compensatedNear.estimate / compensatedNear.reference - 1.0
        << " off, " << compensatedNear.sigmas() << " standard errors";
    const TransportCheck all = check(tile, every, &ofTheLight);
    ASSERT_GE(all.blocks, 14);
    EXPECT_LT(std::abs(all.meanError), 0.04) << "mean relative error " << all.meanError;
    EXPECT_LT(all.worstSigmas, 4.0)
        << "worst block is " << all.worstSigmas << " standard errors off";
    std::printf(
        "near: clamped %+.4f (%.1f sigma), compensated %+.4f (%.1f sigma); all: mean %+.4f, worst "
        "block %.1f sigma\n",
        clampedNear.estimate / clampedNear.reference - 1.0, clampedNear.sigmas(),
        compensatedNear.estimate / compensatedNear.reference - 1.0, compensatedNear.sigmas(),
        all.meanError, all.worstSigmas);
    record("compensated", all);
    RecordProperty("near_clamped_sigmas", std::to_string(clampedNear.sigmas()));
    RecordProperty("near_compensated_sigmas", std::to_string(compensatedNear.sigmas()));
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
