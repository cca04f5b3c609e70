// relume-compare's metrics on inputs with known answers.
#include <cmath>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "relume/core/error.h"
#include "relume/core/frame_path.h"
#include "relume/core/image.h"
#include "relume/tools/compare.h"
#include "run_main.h"
#include "test_support.h"

using namespace relume;

namespace {

ImageRGB constant(int w, int h, glm::vec3 v) {
    ImageRGB image(w, h);
    for (auto& p : image.pixels) p = v;
    return image;
}

std::pair<int, std::string> runCompare(std::vector<std::string> args) {
    return test::runMain(compareMain, "relume-compare", std::move(args));
}

}  // namespace

TEST(CompareMetrics, ConstantImagesDifferingByAKnownAmount) {
    ImageRGB a = constant(7, 5, glm::vec3(0.3f)), b = constant(7, 5, glm::vec3(0.2f));
    ImageMetrics m = compareImages(a, b);
    const double d = 0.3f - 0.2f, ref = 0.2f;  // the float values the images hold
    EXPECT_NEAR(m.rmse, d, 1e-12);
    EXPECT_NEAR(m.relativeMse, d * d / (ref * ref + 1e-4), 1e-12);
    EXPECT_NEAR(m.maxError, d, 1e-12);
    EXPECT_NEAR(compareImages(a, b, 0.5).relativeMse, d * d / (ref * ref + 0.5), 1e-12);
    ImageMetrics same = compareImages(a, a);
    EXPECT_EQ(same.rmse, 0.0);
    EXPECT_EQ(same.relativeMse, 0.0);
    EXPECT_EQ(same.maxError, 0.0);
}

TEST(CompareMetrics, OneDifferentChannelOfOnePixel) {
    const int w = 10, h = 4;
    ImageRGB b = constant(w, h, glm::vec3(1.0f)), a = b;
    a.at(3, 2).y += 0.5f;
    ImageMetrics m = compareImages(a, b);
    const double n = 3.0 * w * h;
    EXPECT_NEAR(m.rmse, std::sqrt(0.25 / n), 1e-12);
    EXPECT_NEAR(m.relativeMse, 0.25 / (1.0 + 1e-4) / n, 1e-12);
    EXPECT_NEAR(m.maxError, 0.5, 1e-12);
    EXPECT_EQ(m.maxX, 3);
    EXPECT_EQ(m.maxY, 2);
}

TEST(CompareMetrics, SizeMismatchThrows) {
    EXPECT_THROW(compareImages(ImageRGB(4, 4), ImageRGB(4, 5)), std::invalid_argument);
}

TEST(CompareMetrics, FlickerOfKnownErrorSequences) {
    const int w = 6, h = 3, frames = 5;
    const float d = 0.25f;
    const double dd = d;
    ImageRGB ref = constant(w, h, glm::vec3(1.0f));
    std::vector<ImageRGB> constantError, alternating, ramp;
    for (int f = 0; f < frames; ++f) {
        constantError.push_back(constant(w, h, glm::vec3(1.0f + d)));  // biased, steady: no flicker
        alternating.push_back(constant(w, h, glm::vec3(1.0f + (f % 2 ? d : -d))));    // |Δe| = 2d
        ramp.push_back(constant(w, h, glm::vec3(1.0f + d * static_cast<float>(f))));  // |Δe| = d
    }
    auto pointers = [](const std::vector<ImageRGB>& v) {
        std::vector<const ImageRGB*> p;
        for (const auto& i : v) p.push_back(&i);
        return p;
    };
    std::vector<const ImageRGB*> refs(frames, &ref);
    EXPECT_NEAR(temporalFlicker(pointers(constantError), refs), 0.0, 1e-12);
    EXPECT_NEAR(temporalFlicker(pointers(alternating), refs), 2.0 * dd, 1e-6);
    EXPECT_NEAR(temporalFlicker(pointers(ramp), refs), dd, 1e-6);
    // The reference moving with the image leaves no error, hence no flicker.
    EXPECT_NEAR(temporalFlicker(pointers(ramp), pointers(ramp)), 0.0, 1e-12);
    // Only one channel of one pixel alternating: 2d over 3 · w · h values.
    std::vector<ImageRGB> one(frames, ref);
    for (int f = 0; f < frames; ++f) one[f].at(1, 1).z += f % 2 ? d : 0.0f;
    EXPECT_NEAR(temporalFlicker(pointers(one), refs), dd / (3.0 * w * h), 1e-7);
    EXPECT_EQ(temporalFlicker({&ref}, {&ref}), 0.0);
}

TEST(CompareMetrics, FlickerPerFrameAndItsMean) {
    const int w = 5, h = 4;
    const float d = 0.25f;
    ImageRGB ref = constant(w, h, glm::vec3(1.0f));
    // Errors 0, d, 3d, 3d, 2d: changes d, 2d, 0, d into frames 2..5.
    std::vector<ImageRGB> a;
    for (float e : {0.0f, d, 3 * d, 3 * d, 2 * d}) a.push_back(constant(w, h, glm::vec3(1.0f + e)));
    std::vector<const ImageRGB*> pa, refs(a.size(), &ref);
    for (const auto& i : a) pa.push_back(&i);
    FlickerSeries f = flickerPerFrame(pa, refs);
    ASSERT_EQ(f.perFrame.size(), a.size() - 1);
    const double dd = d;
    const std::vector<double> expected = {dd, 2 * dd, 0.0, dd};
    for (size_t i = 0; i < expected.size(); ++i) EXPECT_NEAR(f.perFrame[i], expected[i], 1e-6) << i;
    EXPECT_NEAR(f.mean, dd, 1e-6);
    EXPECT_EQ(f.mean, temporalFlicker(pa, refs));  // one implementation: bit for bit
    // The accumulator gives the same, frame by frame.
    FlickerAccumulator acc;
    EXPECT_EQ(acc.mean(), 0.0);
    for (size_t i = 0; i < a.size(); ++i) acc.add(a[i], ref);
    EXPECT_EQ(acc.frames(), a.size());
    EXPECT_EQ(acc.perFrame(), f.perFrame);
    EXPECT_EQ(acc.mean(), f.mean);
    EXPECT_THROW(acc.add(ImageRGB(w + 1, h), ImageRGB(w + 1, h)), std::invalid_argument);
    EXPECT_THROW(flickerPerFrame(pa, {&ref}), std::invalid_argument);
    EXPECT_TRUE(flickerPerFrame({&ref}, {&ref}).perFrame.empty());
}

TEST(CompareFrames, FindsTheFramesOfAPattern) {
    test::TempDir dir;
    ImageRGB image = constant(2, 2, glm::vec3(0.5f));
    for (int f : {1, 2, 10}) writeExr(formatFramePath(dir.file("f_%04d.exr"), f), {{"", &image}});
    writeExr(dir.file("f_abcd.exr"), {{"", &image}});
    writeExr(dir.file("g_0003.exr"), {{"", &image}});
    writeExr(dir.file("f_3.exr"), {{"", &image}});  // not what %04d writes
    EXPECT_EQ(framesOnDisk(dir.file("f_%04d.exr")), (std::vector<int>{1, 2, 10}));
    EXPECT_EQ(framesOnDisk(dir.file("f_%d.exr")), (std::vector<int>{3}));  // only what %d writes
    EXPECT_THROW(framesOnDisk(dir.file("none_%04d.exr")), IoError);
    EXPECT_THROW(framesOnDisk(dir.file("f_0001.exr")), UsageError);
}

TEST(CompareCli, SequencesPerLayerWithMeansAndFlicker) {
    test::TempDir dir;
    const float d = 0.125f;
    ImageRGB ref = constant(4, 4, glm::vec3(0.5f)), direct = constant(4, 4, glm::vec3(0.25f));
    for (int f = 1; f <= 3; ++f) {
        ImageRGB a = constant(4, 4, glm::vec3(0.5f + (f % 2 ? d : -d)));
        writeExr(formatFramePath(dir.file("a_%04d.exr"), f), {{"", &a}, {"direct", &direct}});
        writeExr(formatFramePath(dir.file("b_%04d.exr"), f),
                 {{"", &ref}, {"direct", &direct}, {"indirect", &ref}});
    }
    auto [rc, out] = runCompare({dir.file("a_%04d.exr"), dir.file("b_%04d.exr"), "--json"});
    ASSERT_EQ(rc, 0) << out;
    nlohmann::json j = nlohmann::json::parse(out);
    ASSERT_EQ(j["frames"].size(), 3u);
    EXPECT_NEAR(j["frames"][1]["layers"]["combined"]["rmse"].get<double>(), d, 1e-7);
    EXPECT_NEAR(j["summary"]["combined"]["meanRmse"].get<double>(), d, 1e-7);
    EXPECT_NEAR(j["summary"]["combined"]["flicker"].get<double>(), 2 * d, 1e-7);
    EXPECT_EQ(j["summary"]["direct"]["flicker"].get<double>(), 0.0);
    EXPECT_FALSE(j["summary"].contains("indirect"));  // not in A

    auto [rc2, table] =
        runCompare({formatFramePath(dir.file("a_%04d.exr"), 1),
                    formatFramePath(dir.file("b_%04d.exr"), 1), "--layers", "combined"});
    ASSERT_EQ(rc2, 0) << table;
    EXPECT_NE(table.find("| combined | 1.250000e-01 |"), std::string::npos) << table;
    EXPECT_EQ(table.find("direct"), std::string::npos) << table;
}

TEST(CompareCli, ErrorsNameTheFile) {
    test::TempDir dir;
    ImageRGB small = constant(4, 4, glm::vec3(1.0f)), big = constant(5, 4, glm::vec3(1.0f));
    writeExr(dir.file("small.exr"), {{"", &small}});
    writeExr(dir.file("big.exr"), {{"", &big}});
    EXPECT_EQ(runCompare({dir.file("small.exr"), dir.file("big.exr")}).first, 1);
    EXPECT_EQ(runCompare({dir.file("small.exr"), dir.file("missing.exr")}).first, 1);
    EXPECT_EQ(runCompare({dir.file("x_%04d.exr"), dir.file("y_%04d.exr")}).first, 1);
    EXPECT_EQ(runCompare({dir.file("x_%04d.exr"), dir.file("small.exr")}).first, 2);
}
