// EXR round trips with layers and attributes; PNG previews; frame patterns.
#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include "relume/core/error.h"
#include "relume/core/frame_path.h"
#include "relume/core/image.h"
#include "test_support.h"

using namespace relume;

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
    EXPECT_FALSE(std::filesystem::exists(dir.file("x.exr.tmp")));
}

TEST(Exr, UnwritableAndUnreadablePathsAreIoErrors) {
    ImageRGB a(2, 2);
    EXPECT_THROW(writeExr("/nonexistent/dir/x.exr", {{"", &a}}), IoError);
    EXPECT_THROW(readExr("/nonexistent/dir/x.exr"), IoError);
}

TEST(Png, PreviewIsSrgbEncoded) {
    test::TempDir dir;
    ImageRGB a(2, 1);
    a.at(0, 0) = glm::vec3(0.5f);
    a.at(1, 0) = glm::vec3(4.0f);                  // clamps to white
    writePngPreview(dir.file("p.png"), a, -1.0f);  // exposure −1: 0.5 → 0.25, 4 → 2
    auto in = OIIO::ImageInput::open(dir.file("p.png"));
    ASSERT_TRUE(in);
    unsigned char px[6];
    ASSERT_TRUE(in->read_image(0, 0, 0, 3, OIIO::TypeDesc::UINT8, px));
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
    auto in = OIIO::ImageInput::open(dir.file("l.png"));
    ASSERT_TRUE(in);
    std::vector<unsigned char> px(64 * 24 * 3);
    ASSERT_TRUE(in->read_image(0, 0, 0, 3, OIIO::TypeDesc::UINT8, px.data()));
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
