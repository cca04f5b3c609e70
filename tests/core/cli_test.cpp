// Command-line parsing (cli::Args, parse::), text inputs sized before they are
// read, guardedMain, and the sRGB curve.
#include <filesystem>
#include <fstream>
#include <new>

#include <gtest/gtest.h>

#include "relume/core/cli.h"
#include "relume/core/color.h"
#include "relume/core/error.h"
#include "relume/core/memory.h"
#include "relume/core/parse.h"
#include "test_support.h"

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

// Text inputs (trajectories, key lists) are sized before they are read: one
// line naming the file and its size beyond kMaxTextFileBytes (a sparse file
// here, read not at all), or beyond the memory their parse would take.
TEST(TextFile, SizedBeforeItIsRead) {
    test::TempDir dir;
    const std::string small = dir.file("small.json");
    std::ofstream(small) << "{\"keys\": []}\n";
    EXPECT_EQ(readTextFile(small, kJsonBytesPerByte, "JSON"), "{\"keys\": []}\n");
    auto errorOf = [](const std::string& path, double perByte) -> std::string {
        try {
            readTextFile(path, perByte, "JSON");
        } catch (const FileError& e) {
            return e.what();
        }
        return "";
    };
    const std::string huge = dir.file("huge.json");
    { std::ofstream create(huge); }
    std::filesystem::resize_file(huge, kMaxTextFileBytes + (1 << 20));
    EXPECT_EQ(errorOf(huge, kJsonBytesPerByte),
              huge + ": file: 257.0 MiB of JSON, more than the 256.0 MiB a text input may have");
    // 13 bytes at 10^12 bytes per byte: beyond any machine's memory.
    const std::string need = errorOf(small, 1e12);
    EXPECT_EQ(need.rfind(small + ": file: 13.0 B of JSON would need up to 11.8 TiB once read "
                                 "(JSON takes up to 1e+12 × its size in memory); ",
                         0),
              0u)
        << need;
    EXPECT_EQ(errorOf(dir.file("missing.json"), 1.0),
              dir.file("missing.json") + ": file: cannot open");
}

// What still runs out of memory is one line, exit status 1.
TEST(GuardedMain, OutOfMemoryIsOneClearLine) {
    testing::internal::CaptureStderr();
    const int rc = cli::guardedMain("prog", []() -> int { throw std::bad_alloc(); });
    const std::string err = testing::internal::GetCapturedStderr();
    EXPECT_EQ(rc, 1);
    EXPECT_EQ(err.rfind("prog: error: out of memory: an allocation failed (std::bad_alloc)", 0), 0u)
        << err;
    EXPECT_EQ(err.find('\n'), err.size() - 1) << err;
}

TEST(Srgb, CurveAndInverse) {
    EXPECT_FLOAT_EQ(srgbToLinear(0.0f), 0.0f);
    EXPECT_FLOAT_EQ(srgbToLinear(1.0f), 1.0f);
    EXPECT_NEAR(srgbToLinear(0.5f), 0.214041f, 1e-6f);
    for (float x = 0.0f; x <= 1.0f; x += 0.01f)
        EXPECT_NEAR(linearToSrgb(srgbToLinear(x)), x, 1e-5f);
}
