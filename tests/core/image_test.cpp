// EXR round trips with layers and attributes; PNG previews; frame patterns.
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>

#include <gtest/gtest.h>

#include "relume/core/error.h"
#include "relume/core/file.h"
#include "relume/core/frame_path.h"
#include "relume/core/image.h"
#include "test_support.h"

using namespace relume;

namespace {

// The names in `dir` ending in .tmp that are plain files (temporaries of ours
// left behind; links planted by a test are not counted).
std::vector<std::string> temporariesIn(const std::string& dir) {
    std::vector<std::string> found;
    for (const auto& e : std::filesystem::directory_iterator(dir)) {
        const std::string name = e.path().filename().string();
        if (name.size() > 4 && name.compare(name.size() - 4, 4, ".tmp") == 0 && !e.is_symlink())
            found.push_back(name);
    }
    return found;
}

}  // namespace

TEST(Exr, LayersAndAttributesRoundTripBitExactly) {
    test::TempDir dir;
    ImageRGB a(5, 3), b(5, 3);
    for (int y = 0; y < 3; ++y)
        for (int x = 0; x < 5; ++x) {
            a.at(x, y) = {x * 0.1f, y * 1e-7f, 1e6f};
            b.at(x, y) = {-1.0f, static_cast<float>(x + 10 * y), 3.0e-38f};
        }
    writeExr(dir.file("x.exr"), {{"", &a}, {"indirect", &b}}, {{"relume:frame", "7"}});
    std::map<std::string, std::string> attributes;
    auto layers = readExr(dir.file("x.exr"), &attributes);
    ASSERT_EQ(layers.size(), 2u);
    EXPECT_EQ(layers[""].pixels, a.pixels);
    EXPECT_EQ(layers["indirect"].pixels, b.pixels);
    EXPECT_EQ(attributes["relume:frame"], "7");
    EXPECT_TRUE(temporariesIn(dir.file("")).empty());
}

TEST(Exr, UnwritableAndUnreadablePathsAreIoErrors) {
    ImageRGB a(2, 2);
    EXPECT_THROW(writeExr("/nonexistent/dir/x.exr", {{"", &a}}), IoError);
    EXPECT_THROW(readExr("/nonexistent/dir/x.exr"), IoError);
}

namespace {

std::string fileBytes(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

// A smooth image with noise, like a rendered frame, 70×45 (blocks of 16 and
// 32 scanlines and a partial last block).
ImageRGB testImage(uint32_t seed) {
    ImageRGB img(70, 45);
    uint32_t state = seed;
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x) {
            state = state * 1664525u + 1013904223u;
            float noise = static_cast<float>(state >> 8) / 16777216.0f;
            img.at(x, y) = {0.1f * x + noise, 0.01f * y * y, noise * noise * 3.0f};
        }
    return img;
}

}  // namespace

// --half: every value is the nearest half (ties to even), finite values beyond
// the half range clamp to ±65504 (and are counted), infinities and NaN stay.
TEST(Exr, HalfOutputIsRoundedToHalfAndClampsBeyondItsRange) {
    test::TempDir dir;
    const float inf = std::numeric_limits<float>::infinity();
    const std::vector<float> in = {1.0f / 3.0f,
                                   1.0f + 1.0f / 1024.0f,
                                   1.0f + 1.0f / 2048.0f,
                                   1.0f + 3.0f / 2048.0f,
                                   65504.0f,
                                   65519.0f,
                                   70000.0f,
                                   -1e30f,
                                   3.0e38f,
                                   6.0e-8f,
                                   2.0e-8f,
                                   -0.5f,
                                   inf,
                                   -inf,
                                   0.0f,
                                   std::nanf("")};
    const std::vector<float> expected = {0.333251953125f,
                                         1.0f + 1.0f / 1024.0f,
                                         1.0f,
                                         1.0f + 2.0f / 1024.0f,  // ties to even
                                         65504.0f,
                                         65504.0f,
                                         65504.0f,
                                         -65504.0f,  // clamped, never inf
                                         65504.0f,
                                         std::ldexp(1.0f, -24),
                                         0.0f,
                                         -0.5f,  // subnormal, zero
                                         inf,
                                         -inf,
                                         0.0f,
                                         0.0f};
    ImageRGB a(static_cast<int>(in.size()), 1);
    for (size_t i = 0; i < in.size(); ++i) a.pixels[i] = glm::vec3(in[i], in[i] * 0.0f, -in[i]);
    a.pixels.back() = glm::vec3(std::nanf(""), 1.0f, 2.0f);
    ExrWriteOptions o;
    o.half = true;
    ExrWriteStats stats = writeExr(dir.file("h.exr"), {{"", &a}, {"direct", &a}}, {}, o);
    // 65519, 70000, −1e30, 3e38 in R and in B (negated), in both layers.
    EXPECT_EQ(stats.clampedToHalfMax, 2u * 2u * 4u);
    auto layers = readExr(dir.file("h.exr"));
    ASSERT_EQ(layers.size(), 2u);
    for (const auto& [name, img] : layers)
        for (size_t i = 0; i + 1 < in.size(); ++i) {
            EXPECT_EQ(img.pixels[i].x, expected[i]) << name << " " << in[i];
            EXPECT_EQ(img.pixels[i].z, -expected[i]) << name << " " << in[i];
        }
    EXPECT_TRUE(std::isnan(layers[""].pixels.back().x));
    EXPECT_EQ(layers[""].pixels.back().y, 1.0f);
    // Half channels: the file holds 2 bytes per value, not 4.
    ImageRGB big = testImage(1);
    writeExr(dir.file("f.exr"), {{"", &big}}, {}, {ExrCompression::None, false});
    writeExr(dir.file("g.exr"), {{"", &big}}, {}, {ExrCompression::None, true});
    EXPECT_LT(std::filesystem::file_size(dir.file("g.exr")),
              std::filesystem::file_size(dir.file("f.exr")) * 6 / 10);
}

// The F16C conversion and Imath's scalar one agree bit for bit, clamped
// counts included, on every float class: normal, subnormal in half, ties,
// beyond the range, infinities, zeros (NaN: both give a NaN).
TEST(Exr, HalfConversionWithF16cEqualsTheScalarOne) {
    std::vector<float> in;
    uint32_t state = 9;
    for (int i = 0; i < 200003; ++i) {
        state = state * 1664525u + 1013904223u;
        float v;
        std::memcpy(&v, &state, sizeof v);  // every bit pattern
        if (i % 3 == 0)
            v = std::ldexp(static_cast<float>(state >> 8), -static_cast<int>(state % 60));
        if (std::isnan(v)) v = 1.0f;
        in.push_back(v);
    }
    for (float v : {65504.0f, 65519.0f, 65520.0f, 1.0f + 1.0f / 2048.0f, 6.0e-8f, 2.98e-8f,
                    std::numeric_limits<float>::infinity(), -0.0f, 0.0f})
        in.push_back(v), in.push_back(-v);
    std::vector<uint16_t> scalar(in.size()), simd(in.size());
    uint64_t clampedScalar = 0, clampedSimd = 0;
    detail::floatsToHalf(in.data(), scalar.data(), in.size(), clampedScalar, false);
    detail::floatsToHalf(in.data(), simd.data(), in.size(), clampedSimd, true);
    EXPECT_EQ(clampedScalar, clampedSimd);
    EXPECT_GT(clampedScalar, 1000u);
    size_t differ = 0;
    for (size_t i = 0; i < in.size(); ++i) differ += scalar[i] != simd[i];
    EXPECT_EQ(differ, 0u);
}

TEST(Exr, EveryLosslessCompressionRoundTripsBitExactly) {
    test::TempDir dir;
    ImageRGB a = testImage(7), b = testImage(8);
    for (const char* name : {"none", "rle", "zips", "zip", "piz"}) {
        ExrWriteOptions o;
        o.compression = parseExrCompression(name, "--exr-compression");
        EXPECT_TRUE(exrCompressionIsLossless(o.compression));
        EXPECT_EQ(std::string(exrCompressionName(o.compression)), name);
        writeExr(dir.file("x.exr"), {{"", &a}, {"indirect", &b}}, {}, o);
        auto layers = readExr(dir.file("x.exr"));
        EXPECT_EQ(layers[""].pixels, a.pixels) << name;
        EXPECT_EQ(layers["indirect"].pixels, b.pixels) << name;
    }
    for (const char* name : {"pxr24", "b44", "b44a", "dwaa", "dwab"}) {
        ExrCompression c = parseExrCompression(name, "--exr-compression");
        EXPECT_FALSE(exrCompressionIsLossless(c)) << name;
        writeExr(dir.file("y.exr"), {{"", &a}}, {}, {c, false});
        auto layers = readExr(dir.file("y.exr"));
        double mean = 0, meanRead = 0;
        for (size_t i = 0; i < a.pixels.size(); ++i) {
            ASSERT_TRUE(std::isfinite(layers[""].pixels[i].x)) << name;
            mean += static_cast<double>(a.pixels[i].x),
                meanRead += static_cast<double>(layers[""].pixels[i].x);
        }
        EXPECT_NEAR(meanRead, mean, 0.01 * mean) << name;
    }
    try {
        parseExrCompression("lzw", "--exr-compression");
        ADD_FAILURE() << "lzw was accepted";
    } catch (const UsageError& e) {
        EXPECT_EQ(std::string(e.what()).rfind("--exr-compression: unknown compression 'lzw'", 0),
                  0u)
            << e.what();
    }
}

// OpenEXR's thread pool compresses blocks in parallel but writes them in
// order: the same bytes whatever the thread count.
TEST(Exr, ThreadCountDoesNotChangeTheBytes) {
    test::TempDir dir;
    ImageRGB a = testImage(3);
    for (ExrCompression c : {ExrCompression::Zips, ExrCompression::Zip, ExrCompression::Piz})
        for (bool half : {false, true}) {
            setExrThreads(0);
            writeExr(dir.file("t0.exr"), {{"", &a}, {"direct", &a}}, {{"k", "v"}}, {c, half});
            setExrThreads(3);
            writeExr(dir.file("t3.exr"), {{"", &a}, {"direct", &a}}, {{"k", "v"}}, {c, half});
            setExrThreads(0);
            EXPECT_EQ(fileBytes(dir.file("t0.exr")), fileBytes(dir.file("t3.exr")))
                << exrCompressionName(c) << (half ? " half" : " float");
        }
}

// A failed write leaves neither the file nor its temporary.
TEST(Exr, AFailedWriteLeavesNoFileBehind) {
    test::TempDir dir;
    ImageRGB a = testImage(4);
    std::filesystem::create_directories(dir.file("taken.exr"));  // rename onto a directory fails
    try {
        writeExr(dir.file("taken.exr"), {{"", &a}});
        ADD_FAILURE() << "writing over a directory succeeded";
    } catch (const IoError& e) {
        EXPECT_EQ(e.file(), dir.file("taken.exr"));
        // The rename's own error, not that of removing the temporary.
        EXPECT_EQ(std::string(e.what()).find("Success"), std::string::npos) << e.what();
        EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << e.what();
    }
    EXPECT_TRUE(temporariesIn(dir.file("")).empty());
    EXPECT_TRUE(std::filesystem::is_directory(dir.file("taken.exr")));
}

TEST(Png, PreviewIsSrgbEncoded) {
    test::TempDir dir;
    ImageRGB a(2, 1);
    a.at(0, 0) = glm::vec3(0.5f);
    a.at(1, 0) = glm::vec3(4.0f);                  // clamps to white
    writePngPreview(dir.file("p.png"), a, -1.0f);  // exposure −1: 0.5 → 0.25, 4 → 2
    int w = 0, h = 0;
    const std::vector<unsigned char> px = test::readPngRgb8(dir.file("p.png"), &w, &h);
    ASSERT_EQ(px.size(), 6u);
    EXPECT_EQ(px[0], 137);  // sRGB(0.25) = 0.5371 → 137
    EXPECT_EQ(px[3], 255);
}

// Labels are drawn into the 8-bit image (OpenImageIO + FreeType, DejaVu Sans
// Mono from fonts-dejavu-core, which install-deps installs): pixels inside the
// text's box turn from black towards the text colour, pixels outside stay black.
TEST(Png, LabelsAreDrawnIntoThePixels) {
    ASSERT_NE(labelFontPath(), "") << "install fonts-dejavu-core (scripts/install-deps.sh)";
    test::TempDir dir;
    ImageRGB black(64, 24);
    ASSERT_TRUE(writePngPreview(dir.file("l.png"), black, 0.0f,
                                {{2, 14, "T12 K3", glm::vec3(1.0f, 0.0f, 0.0f), 12}}));
    int w = 0, h = 0;
    const std::vector<unsigned char> px = test::readPngRgb8(dir.file("l.png"), &w, &h);
    ASSERT_EQ(w, 64);
    ASSERT_EQ(h, 24);
    int redInside = 0, litOutside = 0;
    for (int y = 0; y < 24; ++y)
        for (int x = 0; x < 64; ++x) {
            const unsigned char* p = &px[3 * static_cast<size_t>(y * 64 + x)];
            const bool inside = y >= 2 && y <= 17 && x <= 60;
            if (inside && p[0] > 128 && p[1] == 0 && p[2] == 0) ++redInside;
            if (!inside && (p[0] | p[1] | p[2])) ++litOutside;
        }
    EXPECT_GT(redInside, 20);
    EXPECT_EQ(litOutside, 0);
}

namespace {

// A file outside the output directory that a hostile user points links at.
struct Victim {
    test::TempDir elsewhere;
    std::string path = elsewhere.file("victim");
    const std::string bytes = "the victim's own bytes\n";
    Victim() { std::ofstream(path, std::ios::binary) << bytes; }
    bool intact() const { return fileBytes(path) == bytes; }
};

void plantLink(const std::string& target, const std::string& at) {
    std::filesystem::create_symlink(target, at);
}

bool isRegularFile(const std::string& path) {
    return std::filesystem::symlink_status(path).type() == std::filesystem::file_type::regular;
}

}  // namespace

// ln -s VICTIM at the final name and at the names the temporary will try
// (and a dangling link, which O_EXCL refuses as well): every writer of
// image.h creates its temporary anew beside them, never opening a link, and
// the rename replaces the link at the final name instead of following it.
TEST(Exr, ALinkAtTheTemporaryOrTheFinalNameIsNeverFollowed) {
    test::TempDir dir;
    Victim victim;
    const std::string path = dir.file("x.exr"), missing = victim.elsewhere.file("missing");
    plantLink(victim.path, path);
    plantLink(victim.path, path + ".tmp");  // the name writers once used
    for (uint64_t k = 0; k < 3; ++k) plantLink(victim.path, detail::nextTemporaryPath(path, k));
    plantLink(missing, detail::nextTemporaryPath(path, 3));
    const ImageRGB a = testImage(3);
    writeExr(path, {{"", &a}, {"direct", &a}}, {{"k", "v"}});
    EXPECT_TRUE(victim.intact());
    EXPECT_FALSE(std::filesystem::exists(missing));
    ASSERT_TRUE(isRegularFile(path));
    std::map<std::string, std::string> attributes;
    auto layers = readExr(path, &attributes);
    EXPECT_EQ(layers[""].pixels, a.pixels);
    EXPECT_EQ(layers["direct"].pixels, a.pixels);
    EXPECT_EQ(attributes["k"], "v");
    EXPECT_TRUE(temporariesIn(dir.file("")).empty());

    // The PNG preview, written the same way.
    const std::string png = dir.file("x.png");
    plantLink(victim.path, png);
    plantLink(victim.path, detail::nextTemporaryPath(png));
    writePngPreview(png, a, 0.0f);
    EXPECT_TRUE(victim.intact());
    ASSERT_TRUE(isRegularFile(png));
    int w = 0, h = 0;
    test::readPngRgb8(png, &w, &h);
    EXPECT_EQ(w, a.width);
    EXPECT_TRUE(temporariesIn(dir.file("")).empty());
}

// When every name tried is taken, the error says so, naming the temporary.
TEST(Exr, TakenTemporaryNamesAreAnErrorNotAFollowedLink) {
    test::TempDir dir;
    Victim victim;
    const std::string path = dir.file("y.exr");
    std::vector<std::string> planted;
    for (uint64_t k = 0; k < 16; ++k) {
        planted.push_back(detail::nextTemporaryPath(path, k));
        plantLink(victim.path, planted.back());
    }
    const ImageRGB a = testImage(4);
    try {
        writeExr(path, {{"", &a}});
        ADD_FAILURE() << "written with every temporary name taken";
    } catch (const IoError& e) {
        EXPECT_EQ(std::string(e.what()),
                  planted.back() +
                      ": cannot create the temporary file: File exists (a link or file is in "
                      "the way)");
    }
    EXPECT_TRUE(victim.intact());
    EXPECT_FALSE(std::filesystem::exists(std::filesystem::symlink_status(path)));
}

// writeExrNoReplace never replaces a file (nor a link) at its name: it says
// so and keeps the file byte for byte, leaving no temporary.
TEST(Exr, NoReplaceKeepsAnExistingFileByteForByte) {
    test::TempDir dir;
    const ImageRGB a = testImage(5), b = testImage(6);
    const std::string path = dir.file("view_0001.exr");
    ExrWriteStats stats;
    ASSERT_TRUE(writeExrNoReplace(path, {{"", &a}}, {{"session", "1"}}, {}, &stats));
    const std::string before = fileBytes(path);
    EXPECT_FALSE(writeExrNoReplace(path, {{"", &b}}, {{"session", "2"}}));
    EXPECT_EQ(fileBytes(path), before);
    EXPECT_EQ(readExr(path)[""].pixels, a.pixels);
    EXPECT_TRUE(temporariesIn(dir.file("")).empty());
    // A dangling link counts as a file: nothing is created where it points.
    Victim victim;
    const std::string dangling = dir.file("view_0002.exr"),
                      missing = victim.elsewhere.file("missing");
    plantLink(missing, dangling);
    EXPECT_FALSE(writeExrNoReplace(dangling, {{"", &b}}));
    EXPECT_FALSE(std::filesystem::exists(missing));
    // What relume-view's export does: one temporary, committed under the first
    // free name.
    TemporaryFile file(dir.file("view_0001.exr"));
    writeExrInto(file, {{"", &b}});
    int n = 1;
    while (!file.commitNoReplace(dir.file("view_000" + std::to_string(n) + ".exr"))) ++n;
    EXPECT_EQ(n, 3);
    EXPECT_EQ(readExr(dir.file("view_0003.exr"))[""].pixels, b.pixels);
    EXPECT_EQ(fileBytes(path), before);
    EXPECT_TRUE(temporariesIn(dir.file("")).empty());
}

// renameNoReplace, and its link() + unlink() fallback on its own (taken
// where the file system has no RENAME_NOREPLACE).
TEST(Exr, RenameNoReplaceAndItsLinkFallbackKeepTheExistingFile) {
    test::TempDir dir;
    const std::string from = dir.file("from"), to = dir.file("to");
    for (auto commit : {&renameNoReplace, &detail::linkNoReplace}) {
        std::ofstream(from) << "new";
        std::ofstream(to) << "old";
        EXPECT_FALSE(commit(from, to));
        EXPECT_EQ(fileBytes(to), "old");
        EXPECT_EQ(fileBytes(from), "new");
        std::filesystem::remove(to);
        EXPECT_TRUE(commit(from, to));
        EXPECT_EQ(fileBytes(to), "new");
        EXPECT_FALSE(std::filesystem::exists(from));
        std::filesystem::remove(to);
    }
    EXPECT_THROW(renameNoReplace(dir.file("absent"), to), IoError);
}

TEST(FramePattern, ExpandsPrintfFields) {
    EXPECT_EQ(formatFramePath("out/frame_%04d.exr", 7), "out/frame_0007.exr");
    EXPECT_EQ(formatFramePath("f%d.exr", 123), "f123.exr");
    EXPECT_EQ(formatFramePath("f%4d.exr", 7), "f   7.exr");        // space padded, as printf
    EXPECT_EQ(formatFramePath("f%02d.exr", 12345), "f12345.exr");  // wider than the field
    EXPECT_EQ(formatFramePath("f%0d.exr", 5), "f5.exr");
    EXPECT_FALSE(hasFrameField("plain.exr"));
    EXPECT_FALSE(hasFrameField("a%d_%d.exr"));
    EXPECT_THROW(formatFramePath("plain.exr", 1), UsageError);
    EXPECT_EQ(formatFramePath("f%016d.exr", 1), "f0000000000000001.exr");
    // A field of 99999999 digits was once honoured (890 MB); now a one-line error.
    try {
        formatFramePath("x_%99999999d.exr", 1);
        ADD_FAILURE() << "a 99999999-digit field was accepted";
    } catch (const UsageError& e) {
        EXPECT_EQ(std::string(e.what()),
                  "-o: 'x_%99999999d.exr': the frame number field %99999999d is wider than 16 "
                  "digits");
    }
    EXPECT_THROW(formatFramePath("f%17d.exr", 1), UsageError);
    EXPECT_EQ(withExtension("out/frame_0001.exr", ".png"), "out/frame_0001.png");
}

// The table search gives the formula's byte for every float: checked at a
// million floats spread over (0, 1.5] and on both sides of every code boundary
// (where a wrong threshold would show), plus the special values.
TEST(Srgb8, TableSearchEqualsTheFormulaForEveryFloat) {
    uint32_t lo = 1, hi = 0;
    const float top = 1.5f;
    std::memcpy(&hi, &top, sizeof top);
    size_t checked = 0, boundaries = 0;
    for (uint32_t bits = lo; bits <= hi; bits += 997) {
        float v = 0;
        std::memcpy(&v, &bits, sizeof v);
        ASSERT_EQ(linearToSrgb8(v), linearToSrgb8Reference(v)) << v;
        ++checked;
    }
    // Every place where the code steps, found by scanning codes upward.
    for (int k = 0; k < 255; ++k) {
        uint32_t a = 0, b = 0;
        const float one = 1.0f;
        std::memcpy(&b, &one, sizeof one);
        while (b - a > 1) {  // smallest bits with reference code > k
            const uint32_t m = a + (b - a) / 2;
            float v = 0;
            std::memcpy(&v, &m, sizeof v);
            (linearToSrgb8Reference(v) > k ? b : a) = m;
        }
        for (uint32_t bits : {a, b}) {
            float v = 0;
            std::memcpy(&v, &bits, sizeof v);
            ASSERT_EQ(linearToSrgb8(v), linearToSrgb8Reference(v)) << "code " << k << " at " << v;
            ++boundaries;
        }
    }
    EXPECT_GT(checked, 1000000u);
    EXPECT_EQ(boundaries, 510u);
    EXPECT_EQ(linearToSrgb8(0.0f), 0);
    EXPECT_EQ(linearToSrgb8(-1.0f), 0);
    EXPECT_EQ(linearToSrgb8(std::numeric_limits<float>::quiet_NaN()), 0);
    EXPECT_EQ(linearToSrgb8(std::numeric_limits<float>::infinity()), 255);
    EXPECT_EQ(linearToSrgb8(1.0f), 255);
    EXPECT_EQ(linearToSrgb8(0.5f), 188);  // 255 · (1.055 · 0.5^(1/2.4) − 0.055) = 187.5 → 188
}
