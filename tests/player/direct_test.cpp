// The direct layer in passes (CachePlayer::directPreview, refineDirect) and
// the weights and coverages memoised per light set, against independent
// computations: single rays summed in double, the whole layer, forced Embree
// ISAs, and calls from several threads.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "box_cache.h"
#include "relume/cache_format/reader.h"
#include "relume/estimator/estimator.h"
#include "relume/player/player.h"
#include "relume/scene/gltf_writer.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/scene.h"
#include "test_support.h"

using namespace relume;

namespace {

constexpr uint32_t kOwnSamples = 8;  // the player's own stratified samples per pixel

class DirectLayer : public ::testing::Test {
  protected:
    static void SetUpTestSuite() {
        dir_ = new test::TempDir();
        cache_ = new std::string(test::buildBoxCache(*dir_, 40, 36, 5));
    }
    static void TearDownTestSuite() {
        delete cache_;
        delete dir_;
        cache_ = nullptr;
        dir_ = nullptr;
    }
    static PlayerOptions own() {
        PlayerOptions o;
        o.directSamplesPerPixel = static_cast<int>(kOwnSamples);
        return o;
    }
    // A point light and a coloured spot: two lights, one with a cone edge.
    static std::vector<PunctualLight> lights(float shift = 0.0f) {
        PunctualLight point;
        point.positionWorld = {1.0f + shift, 1.5f, 1.0f};
        point.intensityWattsPerSr = glm::vec3(1.5f);
        PunctualLight spot;
        spot.type = PunctualLight::Type::Spot;
        spot.positionWorld = {0.8f, 1.7f, 1.2f};
        spot.directionWorld = glm::normalize(glm::vec3(0.3f, -1.0f, -0.2f));
        spot.intensityWattsPerSr = {2.0f, 1.0f, 0.5f};
        spot.innerConeRad = 0.3f;
        spot.outerConeRad = 0.6f;
        return {point, spot};
    }
    static test::TempDir* dir_;
    static std::string* cache_;
};
test::TempDir* DirectLayer::dir_ = nullptr;
std::string* DirectLayer::cache_ = nullptr;

// The bound of player.h: |mean − direct| ≤ (S + 2) L 2^−23 · direct.
void expectMeanNear(const std::vector<glm::dvec3>& mean, const ImageRGB& direct, uint32_t S,
                    size_t L) {
    const double bound = (S + 2.0) * static_cast<double>(L) * std::ldexp(1.0, -23);
    size_t lit = 0;
    for (size_t i = 0; i < mean.size(); ++i)
        for (int c = 0; c < 3; ++c) {
            const double d = direct.pixels[i][c];
            lit += d > 0;
            ASSERT_LE(std::abs(mean[i][c] - d), bound * d) << "pixel " << i << " channel " << c;
        }
    EXPECT_GT(lit, mean.size());  // the lights light most of the image
}

}  // namespace

TEST_F(DirectLayer, PreviewsOfSSuccessiveFramesAverageToTheDirectLayer) {
    for (const int spp : {-1, static_cast<int>(kOwnSamples)}) {
        PlayerOptions o;
        o.directSamplesPerPixel = spp;
        CachePlayer player(*cache_, o);
        const uint32_t S = player.directSamplesPerPixel();
        SCOPED_TRACE("S = " + std::to_string(S));
        const ImageRGB direct = player.direct(lights());
        std::vector<glm::dvec3> mean(direct.pixels.size(), glm::dvec3(0.0));
        const uint64_t first = 1000003;  // any S successive frame numbers
        for (uint64_t f = first; f < first + S; ++f) {
            const ImageRGB preview = player.directPreview(lights(), f);
            for (size_t i = 0; i < mean.size(); ++i)
                mean[i] += glm::dvec3(preview.pixels[i]) / static_cast<double>(S);
        }
        expectMeanNear(mean, direct, S, lights().size());
        // A cycle of S: frame f + S is frame f, and successive frames differ.
        const ImageRGB a = player.directPreview(lights(), 7), b = player.directPreview(lights(), 8);
        EXPECT_EQ(a.pixels, player.directPreview(lights(), 7 + S).pixels);
        if (S > 1) {
            EXPECT_NE(a.pixels, b.pixels);
        }
    }
}

// renderPreview is render()'s frame with directPreview's layer: its direct
// layer, indirect layer (combine() plus the compensation's near field, the
// same calls in the same order) and weights equal those computed one by one,
// bit for bit, with the recorded samples and the player's own, with and
// without the compensation; it carries no coverage.
TEST_F(DirectLayer, APreviewFrameIsTheFrameWithThePreviewsDirectLayer) {
    test::TempDir dir;
    const std::string compensated = test::buildBoxCache(dir, 24, 20, 7, 2);
    for (const std::string& cache : {*cache_, compensated})
        for (const int spp : {-1, static_cast<int>(kOwnSamples)}) {
            PlayerOptions o;
            o.directSamplesPerPixel = spp;
            CachePlayer player(cache, o);
            SCOPED_TRACE(cache + ", S = " + std::to_string(player.directSamplesPerPixel()));
            ASSERT_EQ(player.compensates(), cache == compensated);
            const Frame still = player.render(lights());
            for (const uint64_t frame : {uint64_t{0}, uint64_t{3}, uint64_t{1000003}}) {
                const Frame f = player.renderPreview(lights(), frame);
                const std::vector<float> w = player.weights(lights());
                ImageRGB indirect = player.combine(w);
                if (player.compensates()) {
                    const ImageRGB nearField = player.compensation(lights());
                    for (size_t i = 0; i < indirect.pixels.size(); ++i)
                        indirect.pixels[i] += nearField.pixels[i];
                }
                EXPECT_EQ(f.direct.pixels, player.directPreview(lights(), frame).pixels);
                EXPECT_EQ(f.indirect.pixels, indirect.pixels);
                EXPECT_EQ(f.indirect.pixels, still.indirect.pixels);
                EXPECT_EQ(f.weights, w);
                EXPECT_TRUE(f.coverage.empty());
                EXPECT_EQ(f.progress.treesRead, still.progress.treesRead);
            }
        }
}

// A preview at 1/factor of the resolution: each pixel's direct layer is the
// full preview's at the block's pixel of that frame, bit for bit (the same
// terms in the same order), its indirect the mean of the block's pixels of
// render()'s (within 2^-20 relative: the same sums, the division rounded);
// across factor² frames every pixel of a block is taken once.
// A light so strong that its light overflows float (the direct layer's and,
// through the weights, the indirect's): every preview, full or reduced, is
// refused as not finite, as render()'s frame is, never a frame with infinite
// pixels.
TEST_F(DirectLayer, APreviewWithInfiniteDirectLightIsAnError) {
    CachePlayer player(*cache_, own());
    std::vector<PunctualLight> blinding = lights();
    for (PunctualLight& l : blinding) l.intensityWattsPerSr = glm::vec3(3e38f);
    for (const int factor : {1, 2}) {
        SCOPED_TRACE("factor " + std::to_string(factor));
        try {
            player.renderPreview(blinding, 0, factor);
            ADD_FAILURE() << "a frame with infinite direct light was returned";
        } catch (const std::exception& e) {
            EXPECT_NE(std::string(e.what()).find("not finite"), std::string::npos) << e.what();
        }
    }
}

TEST_F(DirectLayer, AReducedPreviewTakesOnePixelOfEachBlock) {
    CachePlayer player(*cache_, own());
    const int W = player.width(), H = player.height();
    const Frame still = player.render(lights());
    for (const int factor : {2, 3}) {
        SCOPED_TRACE("factor " + std::to_string(factor));
        const int w = (W + factor - 1) / factor, h = (H + factor - 1) / factor;
        const auto block = static_cast<uint64_t>(factor * factor);
        std::vector<int> taken(static_cast<size_t>(W) * static_cast<size_t>(H), 0);
        for (uint64_t frame = 5 * block; frame < 6 * block; ++frame) {
            const Frame f = player.renderPreview(lights(), frame, factor);
            ASSERT_EQ(f.direct.width, w);
            ASSERT_EQ(f.direct.height, h);
            ASSERT_EQ(f.indirect.width, w);
            ASSERT_EQ(f.indirect.height, h);
            EXPECT_TRUE(f.coverage.empty());
            const int m = static_cast<int>(frame % block);
            const ImageRGB full = player.directPreview(lights(), frame / block);
            for (int y = 0; y < h; ++y)
                for (int x = 0; x < w; ++x) {
                    const int u = std::min(W - 1, factor * x + m % factor),
                              v = std::min(H - 1, factor * y + m / factor);
                    ASSERT_EQ(f.direct.at(x, y), full.at(u, v)) << x << ", " << y;
                    ++taken[static_cast<size_t>(v) * static_cast<size_t>(W) +
                            static_cast<size_t>(u)];
                    glm::dvec3 mean(0.0);
                    int n = 0;
                    for (int b = factor * y; b < std::min(H, factor * (y + 1)); ++b)
                        for (int a = factor * x; a < std::min(W, factor * (x + 1)); ++a, ++n)
                            mean += glm::dvec3(still.indirect.at(a, b));
                    mean /= n;
                    for (int c = 0; c < 3; ++c)
                        ASSERT_NEAR(f.indirect.at(x, y)[c], mean[c],
                                    std::ldexp(std::abs(mean[c]), -20) + 1e-30);
                }
        }
        // Blocks inside the image: every pixel once.
        for (int v = 0; v < H / factor * factor; ++v)
            for (int u = 0; u < W / factor * factor; ++u)
                ASSERT_EQ(
                    taken[static_cast<size_t>(v) * static_cast<size_t>(W) + static_cast<size_t>(u)],
                    1)
                    << u << ", " << v;
    }
    EXPECT_EQ(player.renderPreview(lights(), 4, 1).direct.pixels,
              player.renderPreview(lights(), 4).direct.pixels);
    EXPECT_THROW(player.renderPreview(lights(), 0, 0), std::invalid_argument);
}

// renderRefined's passes: each frame's direct layer is the refinement's
// image so far, its indirect render()'s; the last pass is render()'s frame
// bit for bit.
TEST_F(DirectLayer, RefinedFramesEndAtTheRenderedFrameBitForBit) {
    CachePlayer player(*cache_, own());
    const Frame expected = player.render(lights());
    CachePlayer fresh(*cache_, own());  // no direct layer memoised yet
    CachePlayer::DirectRefinement r;
    for (uint32_t pass = 0; pass < kOwnSamples; ++pass) {
        const uint32_t count = pass == 0 ? 1 : (pass < 3 ? 2 : kOwnSamples);
        const Frame f = fresh.renderRefined(lights(), count, r);
        EXPECT_EQ(f.direct.pixels, r.image().pixels);
        EXPECT_EQ(f.indirect.pixels, expected.indirect.pixels);
        EXPECT_EQ(f.coverage, expected.coverage);
        if (r.final()) break;
    }
    ASSERT_TRUE(r.final());
    EXPECT_EQ(r.samples, kOwnSamples);
    EXPECT_EQ(fresh.renderRefined(lights(), 1, r).direct.pixels, expected.direct.pixels);
    EXPECT_EQ(fresh.render(lights()).direct.pixels, expected.direct.pixels);
}

// A preview of one frame sums, over the pixels of a region, S^-1-uniform
// choices independent from pixel to pixel (the rotation o_p): its mean is
// the direct layer's sum over the region, its variance Σ_p Var_p with Var_p
// the variance of the pixel's S sample values, which the S previews of a
// cycle give exactly. z = (Σ preview − Σ direct) / sqrt(Σ Var_p) is ~N(0, 1)
// by the central limit theorem (1440 pixels, most with some spread). Tested:
// |z| ≤ 4.5 (two-sided 6.8e-6 each) for the whole image and its 4 quadrants,
// 3 channels and every frame of the cycle: 120 tests, a false alarm at most
// 8.2e-4 for a fair rotation. The rotation's hash, the cache's seed (5) and
// its own samples' seed fix every value.
TEST_F(DirectLayer, APreviewIsAnUnbiasedEstimateOfTheDirectLayer) {
    CachePlayer player(*cache_, own());
    const uint32_t S = player.directSamplesPerPixel();
    ASSERT_EQ(S, kOwnSamples);
    const ImageRGB direct = player.direct(lights());
    std::vector<ImageRGB> previews;
    for (uint32_t f = 0; f < S; ++f) previews.push_back(player.directPreview(lights(), f));
    const int w = player.width(), h = player.height();
    auto region = [&](int q, int x, int y) {
        return q == 4 || (q == (y < h / 2 ? 0 : 2) + (x < w / 2 ? 0 : 1));
    };
    double largest = 0;
    for (int q = 0; q < 5; ++q)
        for (int c = 0; c < 3; ++c) {
            double expected = 0, variance = 0;
            for (int y = 0; y < h; ++y)
                for (int x = 0; x < w; ++x) {
                    if (!region(q, x, y)) continue;
                    const size_t i =
                        static_cast<size_t>(y) * static_cast<size_t>(w) + static_cast<size_t>(x);
                    double m = 0, m2 = 0;
                    for (const ImageRGB& p : previews) {
                        const double v = p.pixels[i][c];
                        m += v / S, m2 += v * v / S;
                    }
                    expected += static_cast<double>(direct.pixels[i][c]);
                    variance += std::max(0.0, m2 - m * m);
                }
            ASSERT_GT(variance, 0.0);
            for (uint32_t f = 0; f < S; ++f) {
                double got = 0;
                for (int y = 0; y < h; ++y)
                    for (int x = 0; x < w; ++x)
                        if (region(q, x, y)) got += static_cast<double>(previews[f].at(x, y)[c]);
                const double z = (got - expected) / std::sqrt(variance);
                largest = std::max(largest, std::abs(z));
                EXPECT_LE(std::abs(z), 4.5) << "region " << q << " channel " << c << " frame " << f;
            }
        }
    RecordProperty("largest_abs_z", std::to_string(largest));
}

TEST_F(DirectLayer, RefinedPassByPassItEndsAtTheDirectLayerBitForBit) {
    CachePlayer player(*cache_, own());
    CachePlayer fresh(*cache_, own());  // direct() traced whole, no memo shared
    const ImageRGB direct = fresh.direct(lights());
    CachePlayer::DirectRefinement r;
    EXPECT_FALSE(r.final());
    EXPECT_TRUE(std::all_of(r.image().pixels.begin(), r.image().pixels.end(),
                            [](const glm::vec3& p) { return p == glm::vec3(0.0f); }));
    uint32_t samples = 0;
    for (const uint32_t count : {1u, 2u, 0u, 4u, 5u}) {
        const bool final = player.refineDirect(lights(), count, r);
        samples = std::min(kOwnSamples, samples + count);
        EXPECT_EQ(r.samples, samples);
        EXPECT_EQ(final, samples == kOwnSamples);
    }
    ASSERT_TRUE(r.final());
    EXPECT_EQ(r.image().pixels, direct.pixels);
    EXPECT_EQ(player.direct(lights()).pixels, direct.pixels);  // the memo the last pass left
    // The first pass of one sample is the preview of frame 0.
    CachePlayer::DirectRefinement one;
    player.refineDirect(lights(), 1, one);
    const ImageRGB preview = player.directPreview(lights(), 0), first = one.image();
    for (size_t i = 0; i < preview.pixels.size(); ++i)
        for (int c = 0; c < 3; ++c)
            EXPECT_NEAR(first.pixels[i][c], preview.pixels[i][c],
                        4 * std::ldexp(1.0, -23) * static_cast<double>(preview.pixels[i][c]));
    // Other lights start again from the first sample.
    player.refineDirect(lights(0.1f), 1, r);
    EXPECT_EQ(r.samples, 1u);
    EXPECT_FALSE(r.final());
}

// The packets against single rays: the same shadow rays traced one by one
// (RayTracer::occluded), the terms summed in double.
TEST_F(DirectLayer, PacketsEqualSingleRaysSummedInDouble) {
    // The G-buffer's own samples, read from the cache.
    CachePlayer g(*cache_, PlayerOptions{});
    const std::vector<PunctualLight> ls = lights();
    const RayTracer& tracer = g.tracer();
    const auto gbuffer = g.reader().gbuffer();
    const uint32_t spp = g.directSamplesPerPixel();
    const ImageRGB gd = g.direct(ls);
    size_t differing = 0;
    for (size_t p = 0; p < gd.pixels.size(); ++p) {
        glm::dvec3 sum(0.0);
        for (uint32_t k = 0; k < spp; ++k) {
            const cache::GBufferSample& s = gbuffer[p * spp + k];
            if (!(s.flags & cache::kGBufferFlagHit)) continue;
            const glm::vec3 x(s.positionWorld[0], s.positionWorld[1], s.positionWorld[2]);
            const glm::vec3 n(s.normalWorld[0], s.normalWorld[1], s.normalWorld[2]);
            const glm::vec3 albedo(s.albedo[0], s.albedo[1], s.albedo[2]);
            for (const PunctualLight& l : ls) {
                const glm::vec3 e = l.irradianceAt(x, n);
                if (!(std::max({e.x, e.y, e.z}) > 0.0f)) continue;
                const Ray ray = tracer.shadowRay(x, n, l.positionWorld);
                if (ray.tnear > ray.tfar ||
                    !tracer.occluded({ray.orgX, ray.orgY, ray.orgZ}, {ray.dirX, ray.dirY, ray.dirZ},
                                     ray.tfar, ray.tnear))
                    sum += glm::dvec3(e) * glm::dvec3(albedo) / (M_PI * spp);
            }
        }
        // S L terms ≥ 0 in float, each a few roundings: ≤ (S L + 4) 2^−24 relative.
        const double bound = (spp * ls.size() + 4.0) * std::ldexp(1.0, -24);
        bool same = true;
        for (int c = 0; c < 3; ++c)
            same &=
                std::abs(static_cast<double>(gd.pixels[p][c]) - sum[c]) <= bound * sum[c] + 1e-30;
        differing += !same;
    }
    EXPECT_EQ(differing, 0u);
}

// RELUME_EMBREE_ISA=avx2 and sse4.2 (where the CPU has them) against the
// native path, on the G-buffer's samples and on the player's own: every
// preview and the whole layer within 1e-5 relative (the own samples' hit
// points, traced by the other ISA, move by float ulps: ~1e-7 relative in
// the terms) but for a shadow ray's decision per 1000 pixels (another ISA may
// decide a grazing ray the other way, as the cache's scene check allows).
TEST_F(DirectLayer, ForcedIsasGiveTheNativeFrames) {
    const char* was = std::getenv("RELUME_EMBREE_ISA");
    const std::string saved = was ? was : "";
    const std::vector<std::string> cpu = RayTracer::embreeIsasOfThisCpu();
    for (const PlayerOptions& options : {PlayerOptions{}, own()}) {
        CachePlayer native(*cache_, options);
        for (const std::string isa : {"avx2", "sse4.2"}) {
            if (std::find(cpu.begin(), cpu.end(), isa) == cpu.end()) continue;
            SCOPED_TRACE("RELUME_EMBREE_ISA=" + isa +
                         ", S = " + std::to_string(native.directSamplesPerPixel()));
            setenv("RELUME_EMBREE_ISA", isa.c_str(), 1);
            CachePlayer forced(*cache_, options);
            if (was)
                setenv("RELUME_EMBREE_ISA", saved.c_str(), 1);
            else
                unsetenv("RELUME_EMBREE_ISA");
            for (int f = -1; f < 3; ++f) {
                const ImageRGB a =
                    f < 0 ? native.direct(lights()) : native.directPreview(lights(), f);
                const ImageRGB b =
                    f < 0 ? forced.direct(lights()) : forced.directPreview(lights(), f);
                size_t off = 0;
                for (size_t i = 0; i < a.pixels.size(); ++i)
                    for (int c = 0; c < 3; ++c)
                        if (std::abs(a.pixels[i][c] - b.pixels[i][c]) >
                            1e-5f * std::max(a.pixels[i][c], b.pixels[i][c])) {
                            ++off;
                            break;
                        }
                EXPECT_LE(off, a.pixels.size() / 1000) << "frame " << f;
            }
            // W(s): the same but for a grazing visibility ray's tree per 100.
            const std::vector<float> wa = native.weights(lights()), wb = forced.weights(lights());
            ASSERT_EQ(wa.size(), wb.size());
            size_t trees = 0;
            for (size_t i = 0; i < wa.size(); i += 3)
                trees += wa[i] != wb[i] || wa[i + 1] != wb[i + 1] || wa[i + 2] != wb[i + 2];
            EXPECT_LE(trees, wa.size() / 300);
        }
    }
}

TEST_F(DirectLayer, MemoisedWeightsAndCoveragesEqualRecomputedOnes) {
    CachePlayer player(*cache_, own());
    // More light sets than the memo holds, each asked twice, in turns.
    std::vector<std::vector<PunctualLight>> sets;
    for (size_t i = 0; i < kLightSetMemo + 2; ++i) sets.push_back(lights(0.05f * i));
    for (int round = 0; round < 2; ++round)
        for (const auto& set : sets) {
            std::vector<float> expected;
            player.runInPool([&] {
                expected = estimator::balanceWeights(player.trees(), set, player.tracer());
            });
            EXPECT_EQ(player.weights(set), expected);
            EXPECT_EQ(player.weights(set), expected);
            std::vector<double> coverage;
            for (const PunctualLight& l : set) coverage.push_back(player.coverage(l));
            EXPECT_EQ(player.coverages(set), coverage);
            const Frame f = player.render(set);
            EXPECT_EQ(f.weights, expected);
            EXPECT_EQ(f.coverage, coverage);
        }
    // The name is no part of a light set.
    std::vector<PunctualLight> renamed = lights();
    renamed[0].name = "another name";
    EXPECT_EQ(player.weights(renamed), player.weights(lights()));
}

// Several threads (a viewer's) at once, each on its own lights, against the
// same calls one at a time.
TEST_F(DirectLayer, ConcurrentCallsGiveTheSequentialResults) {
    CachePlayer player(*cache_, own());
    const int threads = 4;
    struct Result {
        ImageRGB direct, preview, refined;
        std::vector<float> weights;
        std::vector<double> coverage;
    };
    auto run = [&](int t) {
        const std::vector<PunctualLight> ls = lights(0.04f * static_cast<float>(t % 3));
        Result r;
        r.preview = player.directPreview(ls, static_cast<uint64_t>(t));
        CachePlayer::DirectRefinement refinement;
        while (!player.refineDirect(ls, 3, refinement)) {
        }
        r.refined = refinement.image();
        r.direct = player.direct(ls);
        r.weights = player.weights(ls);
        r.coverage = player.coverages(ls);
        return r;
    };
    std::vector<Result> sequential, concurrent(threads);
    {
        CachePlayer alone(*cache_, own());
        for (int t = 0; t < threads; ++t) {
            const std::vector<PunctualLight> ls = lights(0.04f * static_cast<float>(t % 3));
            Result r;
            r.preview = alone.directPreview(ls, static_cast<uint64_t>(t));
            r.direct = r.refined = alone.direct(ls);
            r.weights = alone.weights(ls);
            r.coverage = alone.coverages(ls);
            sequential.push_back(r);
        }
    }
    std::vector<std::thread> pool;
    for (int t = 0; t < threads; ++t) pool.emplace_back([&, t] { concurrent[t] = run(t); });
    for (std::thread& t : pool) t.join();
    for (int t = 0; t < threads; ++t) {
        SCOPED_TRACE("thread " + std::to_string(t));
        EXPECT_EQ(concurrent[t].preview.pixels, sequential[t].preview.pixels);
        EXPECT_EQ(concurrent[t].refined.pixels, sequential[t].direct.pixels);
        EXPECT_EQ(concurrent[t].direct.pixels, sequential[t].direct.pixels);
        EXPECT_EQ(concurrent[t].weights, sequential[t].weights);
        EXPECT_EQ(concurrent[t].coverage, sequential[t].coverage);
    }
}
