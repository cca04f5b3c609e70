// Command-line parsing (cli::Args, parse::), and the sRGB curve.
#include <gtest/gtest.h>

#include "relume/core/cli.h"
#include "relume/core/color.h"
#include "relume/core/error.h"
#include "relume/core/parse.h"

using namespace relume;

TEST(Args, UnknownRepeatedAndMissingValuesAreErrors) {
    auto make = [] {
        cli::Args a("prog", "test");
        a.positional("IN", "input");
        a.value("--spp", "N", "samples");
        a.value("--light", "SPEC", "light", true);
        a.flag("--png", "png");
        return a;
    };
    {
        cli::Args a = make();
        const char* argv[] = {"prog",      "in.gltf",           "--spp", "4", "--light",
                              "pos=0,0,0", "--light=pos=1,1,1", "--png"};
        ASSERT_TRUE(a.parse(8, argv));
        EXPECT_EQ(a.integer("--spp", 1, 1, 100), 4);
        EXPECT_EQ(a.all("--light").size(), 2u);
        EXPECT_TRUE(a.has("--png"));
    }
    {
        cli::Args a = make();
        const char* argv[] = {"prog", "in.gltf", "--sp", "4"};
        EXPECT_THROW(a.parse(4, argv), UsageError);
    }
    {
        cli::Args a = make();
        const char* argv[] = {"prog", "in.gltf", "--spp", "4", "--spp", "5"};
        EXPECT_THROW(a.parse(6, argv), UsageError);
    }
    {
        cli::Args a = make();
        const char* argv[] = {"prog", "in.gltf", "--spp"};
        EXPECT_THROW(a.parse(3, argv), UsageError);
    }
    {
        cli::Args a = make();
        const char* argv[] = {"prog"};
        EXPECT_THROW(a.parse(1, argv), UsageError);
    }
    {
        cli::Args a = make();
        const char* argv[] = {"prog", "in.gltf", "--spp", "0"};
        ASSERT_TRUE(a.parse(4, argv));
        EXPECT_THROW(a.integer("--spp", 1, 1, 100), UsageError);
    }
}

// Numbers are decimal, the whole text, finite: strtod's hexadecimal, "inf",
// "nan" and leading white space are refused.
TEST(Parse, NumbersAreStrictlyDecimal) {
    EXPECT_EQ(parse::number("1.5e3", "--x"), 1500.0);
    EXPECT_EQ(parse::number("-.25", "--x"), -0.25);
    EXPECT_EQ(parse::number("+5", "--x"), 5.0);
    for (const char* bad : {"0x10", "0X1p3", " 5", "5 ", "inf", "nan", "1e999", "", "1,5", "five"})
        EXPECT_THROW(parse::number(bad, "--x"), UsageError) << "'" << bad << "'";
    EXPECT_EQ(parse::integer("42", "--n", 0, 100), 42);
    EXPECT_EQ(parse::integer("+7", "--n", 0, 100), 7);
    for (const char* bad : {"0x10", " 5", "5 ", "1e3", "1.0", "", "99999999999999999999"})
        EXPECT_THROW(parse::integer(bad, "--n", 0, 100), UsageError) << "'" << bad << "'";
}

TEST(Srgb, CurveAndInverse) {
    EXPECT_FLOAT_EQ(srgbToLinear(0.0f), 0.0f);
    EXPECT_FLOAT_EQ(srgbToLinear(1.0f), 1.0f);
    EXPECT_NEAR(srgbToLinear(0.5f), 0.214041f, 1e-6f);
    for (float x = 0.0f; x <= 1.0f; x += 0.01f)
        EXPECT_NEAR(linearToSrgb(srgbToLinear(x)), x, 1e-5f);
}
