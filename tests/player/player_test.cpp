// relume-player against independent computations: the combine in double
// precision, key frames computed naively, sums of lights, unbiasedness off
// the keys, coverage, and bad caches.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <numeric>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "relume/cache_format/errors.h"
#include "relume/cache_format/parse.h"
#include "relume/cache_format/reader.h"
#include "relume/cache_format/reseal.h"
#include "relume/cache_format/rgbe.h"
#include "relume/core/error.h"
#include "relume/core/file.h"
#include "relume/live/player_main.h"
#include "relume/player/player.h"
#include "relume/precompute/precompute.h"
#include "relume/scene/error.h"
#include "relume/scene/gltf_writer.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"
#include "test_support.h"

using namespace relume;

namespace {

// A cache of the bundled scene, built in-process.
struct BuiltCache {
    test::TempDir dir;
    std::string scenePath, cacheDir;
};

void build(const std::string& scenePath, const std::string& cacheDir, const std::vector<Key>& keys,
           uint64_t seed, int width = 40, int height = 36) {
    Scene scene = loadGltf(scenePath);
    PrecomputeSettings s;
    s.width = width;
    s.height = height;
    s.seed = seed;
    s.quiet = true;
    s.syncToDisk = false;
    s.clampDistance = defaultClampDistance(scene);
    runPrecompute(scene, scene.camera(), keys, s, cacheDir, recordedSettings(s, keys, scenePath),
                  false);
}

class PlayerTest : public ::testing::Test {
  protected:
    void SetUp() override {
        scenePath_ = dir_.file("box.gltf");
        defaultCornellScene(6).write(scenePath_);
        Scene scene = loadGltf(scenePath_);
        keys_ = keysFromAnimation(scene.light(), scene.light().frameTimes(), 3);
        cacheDir_ = dir_.file("cache");
        build(scenePath_, cacheDir_, keys_, 1);
    }
    test::TempDir dir_;
    std::string scenePath_, cacheDir_;
    std::vector<Key> keys_;
};

// Σ_s w_s · decode(I_s) in double, chunk by chunk, from the reader.
std::vector<glm::dvec3> referenceCombine(const cache::CacheReader& reader,
                                         const std::vector<float>& w) {
    std::vector<glm::dvec3> image(static_cast<size_t>(reader.info().width) * reader.info().height,
                                  glm::dvec3(0.0));
    for (uint32_t t = 0; t < reader.tileCount(); ++t) {
        cache::TileRect rect = reader.tileRect(t);
        for (const cache::TileRun& run : reader.tile(t))
            for (uint32_t c = 0; c < run.chunkCount; ++c) {
                const uint8_t* chunk = run.chunk(c);
                uint32_t tree = run.treeIndices[c];
                for (uint32_t y = 0; y < rect.height; ++y)
                    for (uint32_t x = 0; x < rect.width; ++x) {
                        const uint8_t* px = chunk + 4 * (y * cache::kTileSize + x);
                        double scale = px[3] ? std::ldexp(1.0, px[3] - 136) : 0.0;
                        glm::dvec3 v((px[0] + 0.5) * scale, (px[1] + 0.5) * scale,
                                     (px[2] + 0.5) * scale);
                        image[(rect.y0 + y) * reader.info().width + rect.x0 + x] +=
                            v * glm::dvec3(w[3 * tree], w[3 * tree + 1], w[3 * tree + 2]);
                    }
            }
    }
    return image;
}

double maxRelativeError(const ImageRGB& got, const std::vector<glm::dvec3>& expected) {
    double peak = 0, worst = 0;
    for (const auto& e : expected) peak = std::max(peak, std::max(e.x, std::max(e.y, e.z)));
    for (size_t i = 0; i < expected.size(); ++i)
        for (int c = 0; c < 3; ++c)
            worst =
                std::max(worst, std::abs(static_cast<double>(got.pixels[i][c]) - expected[i][c]));
    return worst / peak;
}

}  // namespace

TEST_F(PlayerTest, CombineEqualsADoublePrecisionReferenceForRandomWeights) {
    PlayerOptions o;
    CachePlayer player(cacheDir_, o);
    Rng rng(3, 0);
    std::vector<float> w(player.reader().trees().size() * 3);
    for (size_t i = 0; i < w.size(); i += 3) {
        bool zero = rng.uniform() < 0.3f;  // some trees weigh nothing and are skipped
        for (int c = 0; c < 3; ++c)
            w[i + static_cast<size_t>(c)] = zero ? 0.0f : 10.0f * rng.uniform();
    }
    FrameTiming timing;
    ImageRGB got = player.combine(w, &timing);
    // float accumulation of ≤ 18 positive terms: relative error ≤ 18 · 2^−24 ≈ 1e-6 of the peak.
    EXPECT_LT(maxRelativeError(got, referenceCombine(player.reader(), w)), 2e-6);
    EXPECT_GT(timing.chunksRead, 0u);
}

TEST_F(PlayerTest, ScalarAndAvx2CombinesGiveTheSameImage) {
    PlayerOptions scalar;
    scalar.forceScalarCombine = true;
    CachePlayer a(cacheDir_, PlayerOptions{}), b(cacheDir_, scalar);
    std::vector<PunctualLight> lights = {a.keyLights()[2]};
    std::vector<float> w = a.weights(lights);
    EXPECT_EQ(a.combine(w).pixels, b.combine(w).pixels);
    if (!cache::simdPathSupported(cache::SimdPath::Avx2))
        GTEST_SKIP() << "no AVX2 on this CPU: both paths were scalar";
}

// At a key frame the player's image equals the naive combination: W(s)
// recomputed here from the tree records with brute-force visibility in double.
TEST_F(PlayerTest, KeyFrameEqualsTheNaiveCombination) {
    CachePlayer player(cacheDir_, PlayerOptions{});
    Scene scene = loadGltf(scenePath_);
    RayTracer tracer(scene);
    for (uint32_t key : {0u, 3u}) {
        PunctualLight light = player.keyLights()[key];
        EXPECT_NEAR(glm::length(light.positionWorld - keys_[key].light.positionWorld), 0.0f, 1e-6f);
        auto trees = player.reader().trees();
        std::vector<float> w(trees.size() * 3, 0.0f);
        for (size_t i = 0; i < trees.size(); ++i) {
            const auto& t = trees[i];
            if ((t.flags & cache::kTreeFlagMissed) || !(t.denominator > 0)) continue;
            glm::dvec3 x1(t.x1World[0], t.x1World[1], t.x1World[2]),
                n1(t.n1World[0], t.n1World[1], t.n1World[2]);
            glm::dvec3 d = glm::dvec3(light.positionWorld) - x1;
            double d2 = glm::dot(d, d), cosTheta = glm::dot(n1, d) / std::sqrt(d2);
            if (cosTheta <= 0 || !tracer.visible(glm::vec3(x1), glm::vec3(n1), light.positionWorld))
                continue;
            for (int c = 0; c < 3; ++c)
                w[3 * i + static_cast<size_t>(c)] =
                    static_cast<float>(static_cast<double>(light.intensityWattsPerSr[c]) *
                                       cosTheta / d2 / t.denominator);
        }
        Frame f = player.render({light});
        EXPECT_LT(maxRelativeError(f.indirect, referenceCombine(player.reader(), w)), 1e-5)
            << "key " << key;
    }
}

TEST_F(PlayerTest, SeveralLightsGiveTheSumOfSingleLightRenders) {
    CachePlayer player(cacheDir_, PlayerOptions{});
    PunctualLight a = parseLightSpec("pos=0.7,1.4,0.9 color=1,0.5,0.2 intensity=2");
    PunctualLight b = parseLightSpec("pos=1.3,1.2,1.2 intensity=1 spot=0,-1,0,20,50");
    Frame both = player.render({a, b}), fa = player.render({a}), fb = player.render({b});
    double peak = 0, worst = 0;
    for (size_t i = 0; i < both.indirect.pixels.size(); ++i)
        for (int c = 0; c < 3; ++c) {
            double sumIndirect = static_cast<double>(fa.indirect.pixels[i][c]) +
                                 static_cast<double>(fb.indirect.pixels[i][c]);
            double sumDirect = static_cast<double>(fa.direct.pixels[i][c]) +
                               static_cast<double>(fb.direct.pixels[i][c]);
            peak = std::max(peak, sumIndirect + sumDirect);
            worst = std::max(
                worst, std::abs(static_cast<double>(both.indirect.pixels[i][c]) - sumIndirect));
            worst = std::max(worst,
                             std::abs(static_cast<double>(both.direct.pixels[i][c]) - sumDirect));
        }
    EXPECT_LT(worst / peak, 1e-5);  // float rounding only
    EXPECT_EQ(both.coverage.size(), 2u);
}

// Unbiasedness off the keys. A light halfway between two keys, rendered with
// reuse from caches of those two keys, averaged over 24 seeds, matches the
// no-reuse estimate of a cache that has the halfway point as its key (100
// trees per seed). Compared: the indirect energy of each 10×9-pixel block and of the
// whole image. Tolerance: 4 combined standard errors (seed-to-seed spread of
// both estimates), a false alarm probability of ~1e-4 each; seeds fixed.
TEST(PlayerStatistics, ReuseOffTheKeysIsUnbiased) {
    test::TempDir dir;
    std::string scenePath = dir.file("box.gltf");
    defaultCornellScene(4).write(scenePath);
    Scene scene = loadGltf(scenePath);
    PunctualLight a = scene.light().at(scene.light().frameTimes()[0]);
    PunctualLight b = scene.light().at(scene.light().frameTimes()[1]);
    PunctualLight mid = a;
    mid.positionWorld = 0.5f * (a.positionWorld + b.positionWorld);
    const int blocks = 16, seeds = 24;
    auto blockEnergy = [&](const ImageRGB& img) {
        std::vector<double> e(blocks, 0.0);
        for (int y = 0; y < img.height; ++y)
            for (int x = 0; x < img.width; ++x) {
                const glm::vec3& v = img.at(x, y);
                e[static_cast<size_t>((y * 4 / img.height) * 4 + x * 4 / img.width)] +=
                    static_cast<double>(v.x + v.y + v.z);
            }
        return e;
    };
    std::vector<double> sum(blocks, 0.0), sum2(blocks, 0.0), ref(blocks, 0.0), ref2(blocks, 0.0);
    double total = 0, total2 = 0, refTotal = 0, refTotal2 = 0;  // whole-image energy per seed
    for (int s = 0; s < seeds; ++s) {
        std::string cacheDir = dir.file("ab-" + std::to_string(s));
        build(scenePath, cacheDir, {Key{a, 100, 0.0}, Key{b, 100, 0.0}},
              static_cast<uint64_t>(100 + s));
        CachePlayer player(cacheDir, PlayerOptions{});
        auto e = blockEnergy(player.render({mid}).indirect);
        for (int k = 0; k < blocks; ++k) sum[k] += e[k], sum2[k] += e[k] * e[k];
        double et = std::accumulate(e.begin(), e.end(), 0.0);
        total += et, total2 += et * et;
        std::filesystem::remove_all(cacheDir);
        // The reference: no reuse at a key placed at the halfway point.
        std::string refDir = dir.file("mid-" + std::to_string(s));
        build(scenePath, refDir, {Key{mid, 100, 0.0}}, static_cast<uint64_t>(500 + s));
        CachePlayer refPlayer(refDir, PlayerOptions{});
        auto r = blockEnergy(refPlayer.renderNoReuse(0).indirect);
        for (int k = 0; k < blocks; ++k) ref[k] += r[k], ref2[k] += r[k] * r[k];
        double rt = std::accumulate(r.begin(), r.end(), 0.0);
        refTotal += rt, refTotal2 += rt * rt;
        std::filesystem::remove_all(refDir);
    }
    double worstSigmas = 0, meanRelativeSigma = 0;
    int counted = 0;
    for (int k = 0; k < blocks; ++k) {
        double m = sum[k] / seeds, v = (sum2[k] / seeds - m * m) / (seeds - 1);
        double mr = ref[k] / seeds, vr = (ref2[k] / seeds - mr * mr) / (seeds - 1);
        double sigma = std::sqrt(std::max(v, 0.0) + std::max(vr, 0.0));
        if (mr <= 0) continue;
        worstSigmas = std::max(worstSigmas, std::abs(m - mr) / sigma);
        meanRelativeSigma += sigma / mr, ++counted;
    }
    EXPECT_LT(worstSigmas, 4.0);
    // And the whole image's energy, where the noise is smaller still.
    double mt = total / seeds, vt = (total2 / seeds - mt * mt) / (seeds - 1);
    double mrt = refTotal / seeds, vrt = (refTotal2 / seeds - mrt * mrt) / (seeds - 1);
    double sigmaTotal = std::sqrt(std::max(vt, 0.0) + std::max(vrt, 0.0));
    EXPECT_LT(std::abs(mt - mrt), 4.0 * sigmaTotal) << mt << " vs " << mrt;
    RecordProperty("total_relative_difference", std::to_string(mt / mrt - 1.0));
    RecordProperty("total_relative_sigma", std::to_string(sigmaTotal / mrt));
    // The test's power: a bias larger than ~4 of these would fail it.
    RecordProperty("mean_block_relative_sigma", std::to_string(meanRelativeSigma / counted));
    RecordProperty("worst_block_sigmas", std::to_string(worstSigmas));
}

// A chunk edited to the largest RGBE values (every byte 0xFF: ~1.7e38) with
// chunk checksums not verified: the weighted combine overflows, and the player
// says so, naming the cache and the tile, instead of writing Inf pixels.
TEST_F(PlayerTest, AFrameThatWouldHoldInfinitePixelsIsAnError) {
    const std::string segment = cacheDir_ + "/segment-000000.rlb";
    {
        std::fstream f(segment, std::ios::in | std::ios::out | std::ios::binary);
        ASSERT_TRUE(f);
        f.seekp(static_cast<std::streamoff>(cache::kSegmentHeaderBytes));
        const std::vector<char> ones(cache::kChunkBytes, static_cast<char>(0xFF));
        f.write(ones.data(), static_cast<std::streamsize>(ones.size()));
    }
    PlayerOptions o;
    o.verifyChecksums = false;
    CachePlayer player(cacheDir_, o);
    int errors = 0;
    for (PunctualLight light : player.keyLights()) {
        light.intensityWattsPerSr = glm::vec3(1e9f);
        try {
            Frame f = player.render({light});
            for (const glm::vec3& p : f.indirect.pixels)
                ASSERT_TRUE(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z));
        } catch (const FileError& e) {
            EXPECT_NE(std::string(e.what()).find("not finite"), std::string::npos) << e.what();
            EXPECT_NE(std::string(e.what()).find(cacheDir_ + ": tile "), std::string::npos)
                << e.what();
            ++errors;
        }
    }
    EXPECT_GT(errors, 0);  // the edited chunk's tree is weighted by some key
}

TEST_F(PlayerTest, ALightOutsideTheCoveredRegionIsReported) {
    CachePlayer player(cacheDir_, PlayerOptions{});
    EXPECT_GT(player.coverage(player.keyLights()[0]), 0.99);
    // Under the tall block's top, where no key sees: its light cannot be reused.
    PunctualLight hidden = parseLightSpec("pos=1.32,1.1,1.35");
    EXPECT_LT(player.coverage(hidden), 0.5);
}

TEST_F(PlayerTest, ACorruptedChunkIsAnErrorNamingItsTileAndTree) {
    namespace fs = std::filesystem;
    std::string broken = dir_.file("broken");
    fs::copy(cacheDir_, broken);
    std::string segment;
    for (const auto& e : fs::directory_iterator(broken))
        if (e.path().filename().string().rfind("segment-", 0) == 0) segment = e.path().string();
    ASSERT_FALSE(segment.empty());
    {
        std::fstream f(segment, std::ios::in | std::ios::out | std::ios::binary);
        f.seekp(4096 + 4096 + 100);  // inside the second chunk of the segment
        char byte;
        f.read(&byte, 1);
        f.seekp(4096 + 4096 + 100);
        byte = static_cast<char>(byte ^ 0x40);
        f.write(&byte, 1);
    }
    CachePlayer player(broken, PlayerOptions{});
    try {
        player.render({player.keyLights()[0]});
        FAIL() << "no error for a corrupted chunk";
    } catch (const cache::CorruptCacheError& e) {
        std::string what = e.what();
        EXPECT_NE(what.find("tile"), std::string::npos) << what;
        EXPECT_NE(what.find("tree"), std::string::npos) << what;
        EXPECT_NE(what.find(segment.substr(segment.rfind('/') + 1)), std::string::npos) << what;
    }
}

TEST_F(PlayerTest, ACacheBuiltForAnotherSceneIsRefused) {
    std::string other = dir_.file("other.gltf");
    defaultCornellScene(6, 20.0f).write(other);  // same box, different light: geometry equal
    EXPECT_NO_THROW(CachePlayer(cacheDir_, PlayerOptions{other, 0, true, 16, false}));
    std::string moved = dir_.file("moved.gltf");
    GltfBuilder b = defaultCornellScene(6);
    b.json()["nodes"][0]["translation"] = {0.0, 0.01, 0.0};  // the floor moved by 1 cm
    b.write(moved);
    try {
        CachePlayer(cacheDir_, PlayerOptions{moved, 0, true, 16, false});
        FAIL() << "a cache of another scene was accepted";
    } catch (const SceneError& e) {
        EXPECT_NE(std::string(e.what()).find("built for another scene"), std::string::npos)
            << e.what();
    }
}

// What the player checks against the scene when it opens a cache
// (kSceneCheck*): each edit passes the reader (checksums resealed, values in
// range) and is refused with one line naming the manifest, the record and
// the value; the unedited cache opens.
TEST_F(PlayerTest, RecordsThatDisagreeWithTheSceneAreRefused) {
    namespace fs = std::filesystem;
    std::vector<uint8_t> manifest;
    {
        std::ifstream in(cacheDir_ + "/manifest.rlm", std::ios::binary);
        manifest.assign(std::istreambuf_iterator<char>(in), {});
    }
    const cache::ManifestView view =
        cache::parseManifest(manifest.data(), manifest.size(), "manifest.rlm");
    auto at = [&](const void* p) {
        return static_cast<size_t>(static_cast<const uint8_t*>(p) - manifest.data());
    };
    size_t tree = 0;
    while (tree < view.trees.size() && !(view.trees[tree].denominator > 0)) ++tree;
    ASSERT_LT(tree, view.trees.size());
    const size_t treeAt = at(&view.trees[tree]);
    int copies = 0;
    auto refusal = [&](const std::function<void(std::vector<uint8_t>&)>& edit) {
        const std::string copy = dir_.file("edited-" + std::to_string(copies++));
        fs::copy(cacheDir_, copy);
        std::vector<uint8_t> bytes = manifest;
        edit(bytes);
        cache::resealManifest(bytes);
        std::ofstream(copy + "/manifest.rlm", std::ios::binary | std::ios::trunc)
            .write(reinterpret_cast<const char*>(bytes.data()),
                   static_cast<std::streamsize>(bytes.size()));
        try {
            CachePlayer player(copy, PlayerOptions{});
            return std::string();
        } catch (const cache::CorruptCacheError& e) {
            EXPECT_EQ(e.file(), copy + "/manifest.rlm");
            return std::string(e.what());
        }
    };
    auto expectIn = [](const std::string& what, const std::vector<std::string>& parts) {
        EXPECT_EQ(what.find('\n'), std::string::npos) << what;
        for (const std::string& part : parts)
            EXPECT_NE(what.find(part), std::string::npos) << "'" << part << "' in: " << what;
    };
    EXPECT_EQ(refusal([](std::vector<uint8_t>&) {}), "");
    // x1 lifted 5 cm off its surface along n1: D recomputed would differ too,
    // but the surface is checked first.
    expectIn(refusal([&](std::vector<uint8_t>& b) {
                 cache::TreeRecord r;
                 std::memcpy(&r, &b[treeAt], sizeof r);
                 for (int c = 0; c < 3; ++c) r.x1World[c] += 0.05f * r.n1World[c];
                 std::memcpy(&b[treeAt], &r, sizeof r);
             }),
             {"tree " + std::to_string(tree), "lies on no surface", "x1 ("});
    expectIn(refusal([&](std::vector<uint8_t>& b) {
                 const double d = view.trees[tree].denominator * 1.01;
                 std::memcpy(&b[treeAt + offsetof(cache::TreeRecord, denominator)], &d, 8);
             }),
             {"tree " + std::to_string(tree), "D is", "keys give", "tolerance 0.0001"});
    // Every G-buffer sample that hit moved 25 cm along x: out of its pixel.
    expectIn(refusal([&](std::vector<uint8_t>& b) {
                 for (const cache::GBufferSample& g : view.gbuffer) {
                     if (!(g.flags & cache::kGBufferFlagHit)) continue;
                     float x = g.positionWorld[0] + 0.25f;
                     std::memcpy(&b[at(&g.positionWorld[0])], &x, 4);
                 }
             }),
             {"G-buffer sample ", "position (", "not in its own pixel"});
}

// The command line end to end, in-process: a frame lit by two lights through
// relume-player's main, with the lights and their coverage in the EXR header.
TEST_F(PlayerTest, CommandLineWritesLayersAndCoverageIntoTheExrHeader) {
    std::string out = dir_.file("cli/frame.exr");
    std::string cacheArg = cacheDir_, sceneArg = scenePath_;
    const char* argv[] = {
        "relume-player", cacheArg.c_str(),  "-o",      out.c_str(),
        "--scene",       sceneArg.c_str(),  "--light", "pos=0.8,1.5,1 color=1,0.8,0.6 intensity=2",
        "--light",       "pos=1.2,1.5,1.2", "--png",   "--quiet"};
    ASSERT_EQ(playerMain(12, argv), 0);
    std::map<std::string, std::string> attributes;
    auto layers = readExr(out, &attributes);
    EXPECT_EQ(layers.count(""), 1u);
    EXPECT_EQ(layers.count("direct"), 1u);
    EXPECT_EQ(layers.count("indirect"), 1u);
    // The lights as trajectory JSON light objects: they play the frame again.
    const nlohmann::json recorded = nlohmann::json::parse(attributes["relume:lights"]);
    ASSERT_EQ(recorded.size(), 2u) << attributes["relume:lights"];
    EXPECT_NEAR(recorded[0]["pos"][0].get<double>(), 0.8, 1e-6);
    EXPECT_NEAR(recorded[1]["pos"][2].get<double>(), 1.2, 1e-6);
    EXPECT_NE(attributes["relume:coverage"].find("%,"), std::string::npos)
        << attributes["relume:coverage"];
    EXPECT_TRUE(std::filesystem::exists(dir_.file("cli/frame.png")));
    // Combined = direct + indirect.
    const ImageRGB& c = layers[""];
    for (size_t i = 0; i < c.pixels.size(); i += 97)
        EXPECT_NEAR(c.pixels[i].x, layers["direct"].pixels[i].x + layers["indirect"].pixels[i].x,
                    1e-5f * (1 + c.pixels[i].x));
}

namespace {

std::string fileBytes(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

int runPlayer(std::vector<std::string> args) {
    args.insert(args.begin(), "relume-player");
    std::vector<const char*> argv;
    for (const auto& a : args) argv.push_back(a.c_str());
    return playerMain(static_cast<int>(argv.size()), argv.data());
}

}  // namespace

// Frames written on the queue's thread beside rendering, with OpenEXR's
// threads, are byte for byte the frames written one after another.
TEST_F(PlayerTest, QueuedWritingGivesTheBytesOfSequentialWriting) {
    ASSERT_GE(keys_.size(), 4u);
    const std::vector<std::pair<std::vector<std::string>, std::vector<std::string>>> pairs = {
        {{}, {"--write-queue", "2"}},  // the default for none is 0, sequential
        {{"--write-queue", "0", "--half"}, {"--write-queue", "1", "--half", "--exr-threads", "3"}},
        {{"--write-queue", "0", "--exr-compression", "piz"},
         {"--write-queue", "4", "--exr-compression", "piz", "--exr-threads", "2", "--png"}},
    };
    int run = 0;
    for (const auto& [sequential, queued] : pairs) {
        std::vector<std::string> dirs;
        for (const auto* extra : {&sequential, &queued}) {
            dirs.push_back(dir_.file("run" + std::to_string(run++)));
            std::vector<std::string> args = {cacheDir_, "-o",       dirs.back() + "/f_%04d.exr",
                                             "--scene", scenePath_, "--quiet"};
            args.insert(args.end(), extra->begin(), extra->end());
            ASSERT_EQ(runPlayer(args), 0);
        }
        for (size_t f = 1; f <= keys_.size(); ++f) {
            char name[32];
            std::snprintf(name, sizeof name, "/f_%04zu.exr", f);
            std::string a = fileBytes(dirs[0] + name), b = fileBytes(dirs[1] + name);
            ASSERT_FALSE(a.empty()) << dirs[0] + name;
            EXPECT_TRUE(a == b) << dirs[0] + name << " differs from " << dirs[1] + name;
        }
    }
}

// --half: the player's frames read back as the float frames rounded to half.
TEST_F(PlayerTest, HalfFramesAreTheFloatFramesRoundedToHalf) {
    std::string f32 = dir_.file("f32.exr"), f16 = dir_.file("f16.exr");
    ASSERT_EQ(
        runPlayer({cacheDir_, "-o", f32, "--scene", scenePath_, "--frames", "2:2", "--quiet"}), 0);
    ASSERT_EQ(runPlayer({cacheDir_, "-o", f16, "--scene", scenePath_, "--frames", "2:2", "--quiet",
                         "--half"}),
              0);
    auto a = readExr(f32), b = readExr(f16);
    ASSERT_EQ(a.size(), 3u);
    ASSERT_EQ(b.size(), 3u);
    size_t nonzero = 0;
    for (const auto& [name, img] : a)
        for (size_t i = 0; i < img.pixels.size(); ++i)
            for (int c = 0; c < 3; ++c) {
                const float v = img.pixels[i][c], h = b[name].pixels[i][c];
                nonzero += v != 0.0f;
                // Half has an 11-bit significand: relative error ≤ 2^-11 (normal range).
                EXPECT_NEAR(h, v, std::ldexp(std::fabs(v), -11) + 6e-8f) << name << " " << i;
            }
    EXPECT_GT(nonzero, 0u);
    EXPECT_LT(std::filesystem::file_size(f16), std::filesystem::file_size(f32));
}

// A frame that cannot be written (here its path is a directory) stops the
// playback with the one-line error naming the file and a non-zero exit, and
// leaves no temporary behind, whether it was written on the queue or not.
TEST_F(PlayerTest, AWriteErrorOnTheWriterThreadIsTheUsualOneLineError) {
    ASSERT_GE(keys_.size(), 4u);
    for (const char* depth : {"0", "2"}) {
        std::string out = dir_.file(std::string("err") + depth);
        std::filesystem::create_directories(out + "/f_0002.exr");
        testing::internal::CaptureStderr();
        int rc = runPlayer(
            {cacheDir_, "-o", out + "/f_%04d.exr", "--scene", scenePath_, "--write-queue", depth});
        std::string err = testing::internal::GetCapturedStderr();
        EXPECT_EQ(rc, 1) << depth;
        std::string last = err.substr(err.rfind('\n', err.size() - 2) + 1);
        EXPECT_EQ(last.rfind("relume-player: error: " + out + "/f_0002.exr: ", 0), 0u)
            << depth << ": " << err;
        EXPECT_EQ(err.find("error:"), err.rfind("error:")) << err;  // one error line
        EXPECT_TRUE(std::filesystem::exists(out + "/f_0001.exr"));
        EXPECT_FALSE(std::filesystem::exists(out + "/f_0003.exr"));  // nothing written after it
        for (const auto& e : std::filesystem::directory_iterator(out))  // no temporary left
            EXPECT_NE(e.path().extension(), ".tmp") << e.path();
    }
}

// The frame writer (writeExr, and the PNG beside it): ln -s VICTIM at the
// frame's final names and at the names its temporaries will try. Each frame
// is written to a temporary created exclusively beside them, never through a
// link, and renamed over the link at its name. The victim keeps its bytes.
TEST_F(PlayerTest, FramesAreNeverWrittenThroughALinkInTheOutputDirectory) {
    test::TempDir elsewhere;
    const std::string victim = elsewhere.file("victim"), missing = elsewhere.file("missing");
    const std::string bytes = "the victim's own bytes\n";
    std::ofstream(victim, std::ios::binary) << bytes;
    const std::string out = dir_.file("hostile");
    std::filesystem::create_directories(out);
    const std::string exr = out + "/f_0001.exr", png = out + "/f_0001.png";
    for (const std::string& name : {exr, png, exr + ".tmp"})
        std::filesystem::create_symlink(victim, name);
    // The names the next temporaries try (the frame's, then its PNG's;
    // whichever of these the player's temporaries take, each is refused).
    for (uint64_t k = 0; k < 3; ++k) {
        std::filesystem::create_symlink(victim, detail::nextTemporaryPath(exr, k));
        std::filesystem::create_symlink(missing, detail::nextTemporaryPath(png, k));
    }
    ASSERT_EQ(runPlayer({cacheDir_, "-o", out + "/f_%04d.exr", "--scene", scenePath_, "--frames",
                         "1:1", "--png", "--quiet"}),
              0);
    EXPECT_EQ(fileBytes(victim), bytes);
    EXPECT_FALSE(std::filesystem::exists(missing));
    for (const std::string& name : {exr, png})
        EXPECT_EQ(std::filesystem::symlink_status(name).type(), std::filesystem::file_type::regular)
            << name;
    auto layers = readExr(exr);
    EXPECT_EQ(layers.size(), 3u);
    EXPECT_EQ(layers[""].width, 40);
    for (const auto& e : std::filesystem::directory_iterator(out))
        if (e.path().extension() == ".tmp") {
            EXPECT_TRUE(e.is_symlink()) << e.path();  // planted
        }
}
