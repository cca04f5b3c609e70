// The bake's library functions behind relume-precompute's flags: the output
// directory's life, the append contract (what an append takes from its
// cache), the dry-run model and the quality presets.
#include <cstring>
#include <filesystem>
#include <fstream>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "relume/core/cli.h"
#include "relume/core/error.h"
#include "relume/estimator/records.h"
#include "relume/precompute/append_settings.h"
#include "relume/precompute/dry_run.h"
#include "relume/precompute/options.h"
#include "relume/precompute/output_directory.h"
#include "relume/precompute/precompute.h"
#include "relume/scene/gltf_writer.h"
#include "relume/scene/scene.h"
#include "relume/transport/keys.h"
#include "test_support.h"

using namespace relume;
namespace fs = std::filesystem;

namespace {

const char* const kCamera = "eye=1.1,1.0,3.6 target=1.0,0.9,1.0 fov=45";

// A small cache of the Cornell box seen through kCamera, every surface's
// albedo replaced by (0.6, 0.5, 0.4).
class Bake : public ::testing::Test {
  protected:
    void SetUp() override {
        defaultCornellScene(4).write(dir_.file("box.gltf"));
        LoadOptions load;
        load.albedoOverride = glm::vec3(0.6f, 0.5f, 0.4f);
        scene_ = loadGltf(dir_.file("box.gltf"), load);
        camera_ = parseCameraSpec(kCamera);
        keys_ = keysFromAnimation(scene_.light(), scene_.light().frameTimes(), 2);
        settings_.width = 64, settings_.height = 32;
        settings_.seed = 7;
        settings_.clampDistance = defaultClampDistance(scene_);
        settings_.quiet = true, settings_.syncToDisk = false;
    }
    std::string build(const std::string& name) {
        const std::string dir = dir_.file(name);
        BuildSettings recorded = recordedSettings(settings_, keys_, dir_.file("box.gltf"));
        recorded.albedoOverride = glm::vec3(0.6f, 0.5f, 0.4f);
        runPrecompute(scene_, camera_, keys_, settings_, dir, recorded, false);
        return dir;
    }
    // The flags as relume-precompute parses them.
    static cli::Args parsed(std::vector<const char*> argv) {
        cli::Args args("relume-precompute", "");
        declarePrecomputeOptions(args);
        argv.insert(argv.begin(), {"relume-precompute", "box.gltf"});
        EXPECT_TRUE(args.parse(static_cast<int>(argv.size()), argv.data()));
        return args;
    }
    test::TempDir dir_;
    Scene scene_;
    Camera camera_;
    std::vector<Key> keys_;
    PrecomputeSettings settings_;
};

template <class E, class F>
std::string errorOf(F&& f) {
    try {
        f();
    } catch (const E& e) {
        return e.what();
    }
    return "";
}

}  // namespace

TEST_F(Bake, OutputDirectoryIsFreshResumedOrRefused) {
    const BuildSettings recorded = recordedSettings(settings_, keys_, dir_.file("box.gltf"));
    OutputRequest plain, resume, force;
    resume.resume = true;
    force.force = true;
    EXPECT_EQ(prepareOutputDirectory(dir_.file("absent"), plain, recorded), OutputState::Fresh);
    EXPECT_EQ(
        errorOf<IoError>([&] { prepareOutputDirectory(dir_.file("absent"), resume, recorded); }),
        dir_.file("absent") + ": --resume: there is no cache to resume");
    fs::create_directory(dir_.file("empty"));
    EXPECT_EQ(prepareOutputDirectory(dir_.file("empty"), resume, recorded), OutputState::Fresh);
    // Somebody else's files are never deleted, not even with --force.
    fs::create_directory(dir_.file("other"));
    std::ofstream(dir_.file("other") + "/notes.txt") << "mine";
    EXPECT_EQ(
        errorOf<IoError>([&] { prepareOutputDirectory(dir_.file("other"), plain, recorded); }),
        dir_.file("other") + ": exists and is not a relume cache; refusing to overwrite");
    EXPECT_NE(errorOf<IoError>([&] {
                  prepareOutputDirectory(dir_.file("other"), force, recorded);
              }).find("refusing to delete it even with --force"),
              std::string::npos);
    EXPECT_TRUE(fs::exists(dir_.file("other") + "/notes.txt"));
    // A complete cache needs --force, which empties it and keeps the directory.
    const std::string cache = build("complete");
    EXPECT_EQ(errorOf<IoError>([&] { prepareOutputDirectory(cache, plain, recorded); }),
              cache + ": a complete cache already exists; use --force to rebuild it");
    EXPECT_EQ(prepareOutputDirectory(cache, force, recorded), OutputState::Fresh);
    EXPECT_TRUE(fs::is_directory(cache));
    EXPECT_FALSE(fs::exists(fs::path(cache) / "manifest.rlm"));
}

TEST_F(Bake, AnAppendTakesTheCachesCameraAlbedoAndParameters) {
    const std::string cache = build("cache");
    const AppendBase base = readAppendBase(cache, "--append");
    EXPECT_EQ(base.settings.width, 64);
    ASSERT_TRUE(base.settings.albedoOverride);
    // The flags' values (the defaults here) give way to the cache's.
    PrecomputeSettings s;
    LoadOptions load;
    int directSpp = 0;
    inheritAppendSettings(parsed({"-o", cache.c_str(), "--append"}), base, s, load, directSpp);
    EXPECT_TRUE(static_cast<const BuildParameters&>(s) == base.settings);
    EXPECT_EQ(s.seed, 7u);
    EXPECT_EQ(load.albedoOverride, base.settings.albedoOverride);
    // The cache's camera, exactly as stored: the scene hash of the append matches.
    const Camera camera = appendCamera(scene_, parsed({"--append"}), base);
    const cache::CameraRecord a = estimator::cameraRecord(camera),
                              b = estimator::cameraRecord(camera_);
    EXPECT_EQ(std::memcmp(&a, &b, sizeof a), 0);
    EXPECT_EQ(sceneHash(scene_, camera), sceneHash(scene_, camera_));
    // Flags that agree with the cache are accepted.
    s = {}, load = {};
    const cli::Args agreeing =
        parsed({"--append", "--albedo", "0.6,0.5,0.4", "--seed", "7", "--camera", kCamera});
    load.albedoOverride = glm::vec3(0.6f, 0.5f, 0.4f);
    s.seed = 7;
    inheritAppendSettings(agreeing, base, s, load, directSpp);
    appendCamera(scene_, agreeing, base);
}

TEST_F(Bake, AnAppendRefusesAFlagThatDisagreesWithTheCache) {
    const std::string cache = build("cache");
    const AppendBase base = readAppendBase(cache, "--append");
    auto refusal = [&](std::vector<const char*> flags, auto&& set) {
        PrecomputeSettings s;
        LoadOptions load;
        int directSpp = 0;
        set(s, load, directSpp);
        return errorOf<UsageError>(
            [&] { inheritAppendSettings(parsed(flags), base, s, load, directSpp); });
    };
    const std::string tail = "; --append keeps a cache's settings";
    EXPECT_EQ(refusal({"--spp", "2"},
                      [](PrecomputeSettings& s, LoadOptions&, int&) { s.samplesPerPixel = 2; }),
              "--spp: the cache " + cache + " was built with 1, not 2" + tail);
    EXPECT_EQ(
        refusal({"--albedo", "0.5,0.5,0.5"}, [](PrecomputeSettings&, LoadOptions& l,
                                                int&) { l.albedoOverride = glm::vec3(0.5f); }),
        "--albedo: the cache " + cache +
            " was built with --albedo 0.6,0.5,0.4, not --albedo 0.5,0.5,0.5" + tail);
    EXPECT_EQ(
        refusal({"--direct-spp", "4"}, [](PrecomputeSettings&, LoadOptions&, int& d) { d = 4; }),
        "--direct-spp: the cache " + cache + " was built with 0, not 4" + tail);
    EXPECT_EQ(refusal({"--clamp", "0.5"}, [](PrecomputeSettings&, LoadOptions&, int&) {}),
              fmt::format("--clamp: the cache {} was built with {:g}, not 0.5{}", cache,
                          base.settings.clampDistance, tail));
    const std::string camera = errorOf<UsageError>([&] {
        appendCamera(scene_, parsed({"--camera", "eye=1,1,4 target=1,1,0 fov=40"}), base);
    });
    EXPECT_EQ(camera, "--camera: the cache " + cache + " was built with " +
                          cameraSpecText(camera_) + ", not 'eye=1,1,4 target=1,1,0 fov=40'" + tail);
    EXPECT_EQ(errorOf<UsageError>([&] { readAppendBase(dir_.file("none"), "--append"); }),
              "--append: -o " + dir_.file("none") + " is not a relume cache to append to");
}

TEST_F(Bake, DryRunModelCountsTheBuild) {
    settings_.width = settings_.height = 96;  // 3×3 tiles; the scene's camera sees the lit box
    ASSERT_FALSE(scene_.cameras.empty());
    const DryRunModel m = modelDryRun(scene_, scene_.cameras.front(), keys_, settings_);
    EXPECT_EQ(m.keys, keys_.size());
    EXPECT_EQ(m.trees, 2 * keys_.size());
    EXPECT_EQ(m.samples, 96u * 96u);
    EXPECT_EQ(m.gbufferRays, m.samples);
    EXPECT_EQ(m.denominatorRays, m.treesHit * keys_.size());
    EXPECT_EQ(m.tiles, 9u);
    EXPECT_EQ(m.memory.total(), estimateMemory(settings_, m.trees).total());
    EXPECT_GT(m.gatherRays, 0.0);
    const std::string text = dryRunText(m);
    EXPECT_EQ(text.rfind("dry run (nothing written):\n", 0), 0u) << text;
    EXPECT_NE(text.find("  cache: 9 tiles x "), std::string::npos) << text;
}

TEST(QualityPresets, PreviewIsTheDefaultsAndFinalTheMeasuredChoice) {
    const QualityPreset* preview = qualityPreset("preview");
    ASSERT_TRUE(preview);
    EXPECT_EQ(preview->samplesPerPixel, 1);
    EXPECT_EQ(preview->treesPerKey, 1u);
    EXPECT_EQ(preview->compensationRays, 0u);
    const QualityPreset* final = qualityPreset("final");
    ASSERT_TRUE(final);
    EXPECT_EQ(final->samplesPerPixel, 4);
    EXPECT_EQ(final->treesPerKey, 32u);
    EXPECT_EQ(final->compensationRays, 16u);
    EXPECT_TRUE(final->stratified);
    EXPECT_EQ(qualityPreset("best"), nullptr);
}

TEST(PrecomputeOptions, ShardAndClampAreCheckedWhereTheyAreRead) {
    uint32_t i = 0, n = 0;
    parseShard("2/5", i, n);
    EXPECT_EQ(i, 2u);
    EXPECT_EQ(n, 5u);
    for (const char* bad : {"5/5", "1", "-1/4", "1/0", "a/b", "1/65537"})
        EXPECT_EQ(errorOf<UsageError>([&] { parseShard(bad, i, n); }),
                  std::string("--shard: expected I/N with 0 <= I < N <= 65536, got '") + bad + "'");
}
