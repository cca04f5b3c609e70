// relume/player/playback.h: the frame file (combined image, layers, header)
// and the playback loop, frames to files.
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "box_cache.h"
#include "relume/core/error.h"
#include "relume/core/image.h"
#include "relume/player/playback.h"
#include "relume/player/player.h"
#include "relume/player/trajectory.h"
#include "relume/scene/light_json.h"
#include "test_support.h"

namespace relume {
namespace {

class PlaybackTest : public ::testing::Test {
  protected:
    static void SetUpTestSuite() {
        dir_ = new test::TempDir();
        cacheDir_ = test::buildBoxCache(*dir_, 24, 20, 3);
        player_ = new CachePlayer(cacheDir_, PlayerOptions{});
    }
    static void TearDownTestSuite() {
        delete player_;
        delete dir_;
        player_ = nullptr;
        dir_ = nullptr;
    }
    static test::TempDir* dir_;
    static std::string cacheDir_;
    static CachePlayer* player_;
};
test::TempDir* PlaybackTest::dir_ = nullptr;
std::string PlaybackTest::cacheDir_;
CachePlayer* PlaybackTest::player_ = nullptr;

TEST_F(PlaybackTest, TheCombinedImageIsTheSumOfTheLayersAskedFor) {
    const Frame frame = player_->render({parseLightSpec("pos=0.9,1.5,1")});
    const ImageRGB both = combinedImage(frame);
    const ImageRGB direct = combinedImage(frame, true, false);
    const ImageRGB indirect = combinedImage(frame, false, true);
    ASSERT_EQ(both.pixels.size(), frame.direct.pixels.size());
    for (size_t i = 0; i < both.pixels.size(); ++i) {
        EXPECT_EQ(both.pixels[i], frame.direct.pixels[i] + frame.indirect.pixels[i]);
        EXPECT_EQ(direct.pixels[i], frame.direct.pixels[i]);
        EXPECT_EQ(indirect.pixels[i], frame.indirect.pixels[i]);
    }
    Frame copy = frame;
    const FrameImages images = frameImages(std::move(copy), true, false);
    const std::vector<ExrLayer> layers = frameLayers(images);
    ASSERT_EQ(layers.size(), 2u);
    EXPECT_EQ(layers[0].name, "");
    EXPECT_EQ(layers[1].name, "direct");
    EXPECT_EQ(images.combined.pixels, direct.pixels);
}

// relume:lights holds trajectory light objects: read back, they are the lights.
TEST_F(PlaybackTest, TheLightsAttributeReadsBackAsTheLights) {
    const std::vector<PunctualLight> lights = {
        parseLightSpec("pos=0.8,1.5,1 color=1,0.8,0.6 intensity=2"),
        parseLightSpec("pos=1.3,1.5,1.2 intensity=1 spot=0,-1,0,25,60")};
    const auto attributes = frameAttributes("test", cacheDir_, lights);
    EXPECT_EQ(attributes.at("relume:renderer"), "test");
    EXPECT_EQ(attributes.at("relume:cache"), cacheDir_);
    const nlohmann::json set = nlohmann::json::parse(attributes.at("relume:lights"));
    ASSERT_EQ(set.size(), 2u);
    for (size_t i = 0; i < lights.size(); ++i) {
        const PunctualLight back = lightFromJson(set[i], "relume:lights", "light");
        EXPECT_NEAR(glm::distance(back.positionWorld, lights[i].positionWorld), 0.0f, 1e-6f);
        EXPECT_NEAR(glm::distance(back.intensityWattsPerSr, lights[i].intensityWattsPerSr), 0.0f,
                    1e-5f);
        EXPECT_EQ(back.type, lights[i].type);
    }
}

// The keys' frames 2..3 into a pattern: two files, each the frame render()
// gives, with its frame number, coverage and lights in the header; one file
// for several frames is refused before anything is written.
TEST_F(PlaybackTest, PlaysTheFramesAskedForIntoFiles) {
    const auto frames = framesToPlay(*player_, {}, "", cacheDir_);
    ASSERT_EQ(frames.size(), player_->keyLights().size());
    PlaybackOptions o;
    o.cacheDir = cacheDir_;
    o.output = dir_->file("out/f_%02d.exr");
    o.first = 2;
    o.last = 3;
    o.quiet = true;
    const PlaybackReport report = playFrames([&]() -> CachePlayer& { return *player_; }, frames, o);
    EXPECT_EQ(report.frames, 2u);
    EXPECT_EQ(report.firstPath, dir_->file("out/f_02.exr"));
    EXPECT_EQ(report.lastPath, dir_->file("out/f_03.exr"));
    EXPECT_FALSE(std::filesystem::exists(dir_->file("out/f_01.exr")));
    std::map<std::string, std::string> attributes;
    auto layers = readExr(report.lastPath, &attributes);
    const Frame expected = player_->render(frames[2]);
    EXPECT_EQ(layers[""].pixels, combinedImage(expected).pixels);
    EXPECT_EQ(layers["indirect"].pixels, expected.indirect.pixels);
    EXPECT_EQ(attributes["relume:frame"], "3");
    EXPECT_EQ(attributes["relume:renderer"], "relume-player");
    EXPECT_EQ(attributes["relume:lights"], lightsAttribute(frames[2]));
    EXPECT_FALSE(attributes["relume:coverage"].empty());

    o.output = dir_->file("one.exr");
    EXPECT_THROW(playFrames([&]() -> CachePlayer& { return *player_; }, frames, o), UsageError);
    EXPECT_FALSE(std::filesystem::exists(dir_->file("one.exr")));
}

TEST_F(PlaybackTest, FramesToPlayChecksEveryLight) {
    EXPECT_EQ(framesToPlay(*player_, {"pos=1,1.5,1", "pos=0.9,1.5,1"}, "", cacheDir_).size(), 1u);
    EXPECT_THROW(framesToPlay(*player_, {"pos=1e9,1,1"}, "", cacheDir_), UsageError);
}

}  // namespace
}  // namespace relume
