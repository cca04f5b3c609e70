// The golden cache: the writer reproduces it byte for byte, the reader reads
// the values it holds, and the hex dump in docs/cache-format.md is its bytes.
// RELUME_UPDATE_GOLDEN=1 rewrites tests/cache_format/data/golden.relume.
#include <cstdlib>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "cache_test_support.h"
#include "relume/cache_format/reader.h"
#include "relume/cache_format/rgbe.h"

namespace relume::cache {
namespace {

using test::TempDir;

const char* const kGoldenFiles[] = {"manifest.rlm", "segment-000000.rlb", "compact.rlc"};

TEST(Golden, WriterReproducesTheGoldenFiles) {
    TempDir dir;
    test::writeGoldenCache(dir / "g");
    if (std::getenv("RELUME_UPDATE_GOLDEN")) {
        test::copyDirectory(dir / "g", test::goldenDirectory());
    }
    for (const char* name : kGoldenFiles) {
        EXPECT_EQ(test::readBytes(dir / (std::string("g/") + name)),
                  test::readBytes(test::goldenDirectory() + "/" + name))
            << name << " differs from the golden file: a format change needs a new version "
            << "(docs/cache-format.md, version history)";
    }
}

TEST(Golden, ReaderReadsTheGoldenValues) {
    const CacheReader reader(test::goldenDirectory());
    EXPECT_EQ(reader.info().width, 33u);
    EXPECT_EQ(reader.info().height, 1u);
    EXPECT_EQ(reader.info().tilesX, 2u);
    EXPECT_EQ(reader.info().sceneHash, 0x0123456789abcdefull);
    EXPECT_EQ(reader.generation(), 2u);
    ASSERT_EQ(reader.keys().size(), 1u);
    EXPECT_EQ(reader.keys()[0].treesShot, 2u);
    ASSERT_EQ(reader.trees().size(), 2u);
    EXPECT_EQ(reader.trees()[1].denominator, 0.25);
    EXPECT_EQ(reader.layers()[0].seed, 42u);
    EXPECT_EQ(reader.manifest().layerSettings(0), "{\"trees\":2}");
    EXPECT_EQ(reader.gbuffer()[32].albedo[0], 0.75f);
    EXPECT_TRUE(reader.isComplete());

    const TileView tile0 = reader.tile(0);
    ASSERT_EQ(tile0.runCount, 1u);
    ASSERT_EQ(tile0.runs[0].chunkCount, 1u);
    EXPECT_EQ(tile0.runs[0].treeIndices[0], 0u);
    std::vector<float> planar(3 * kPixelsPerTile);
    decodeRgbeChunk(tile0.runs[0].chunk(0), planar.data());
    EXPECT_EQ(planar[0], 128.5f / 128.0f);
    EXPECT_EQ(planar[kPixelsPerTile], 64.5f / 128.0f);
    EXPECT_EQ(planar[1], 0.0f);

    const TileView tile1 = reader.tile(1);
    ASSERT_EQ(tile1.chunkCount(), 2u);
    EXPECT_EQ(tile1.runs[0].treeIndices[1], 1u);
    EXPECT_EQ(tile1.runs[0].chunk(1)[3], 136);
}

// The writer lists the known sections in SectionId order, which is the order
// of the spec's table (§4.2) and of the golden dump.
TEST(Golden, SectionTableListsTheKnownSectionsInSpecOrder) {
    const std::vector<uint8_t> m = test::readBytes(test::goldenDirectory() + "/manifest.rlm");
    ASSERT_EQ(test::loadAt<uint32_t>(m, offsetof(ManifestHeader, sectionCount)),
              kKnownSectionCount);
    const char* const specOrder[] = {"INFO", "CAMR", "LAYR", "SEGS",
                                     "KEYS", "TREE", "SETT", "GBUF"};
    uint64_t previousOffset = 0;
    for (uint32_t i = 0; i < kKnownSectionCount; ++i) {
        SCOPED_TRACE("table entry " + std::to_string(i));
        const auto entry = test::loadAt<SectionEntry>(
            m, sizeof(ManifestHeader) + uint64_t{i} * sizeof(SectionEntry));
        EXPECT_EQ(sectionName(entry.type), specOrder[i]);
        EXPECT_EQ(sectionIndex(kKnownSections[i].id), i);
        EXPECT_EQ(entry.type, kKnownSections[i].type);
        EXPECT_EQ(entry.recordSize, kKnownSections[i].recordSize);
        if (kKnownSections[i].singleRecord) {
            EXPECT_EQ(entry.recordCount, 1u);
        }
        EXPECT_GT(entry.offset, previousOffset);
        previousOffset = entry.offset;
    }
}

// Parses `hexdump -C` output (with '*' for repeated lines) back into bytes.
std::vector<uint8_t> parseHexdump(const std::string& text) {
    std::vector<uint8_t> bytes;
    std::vector<uint8_t> previousLine;
    bool repeat = false;
    std::istringstream lines(text);
    std::string line;
    while (std::getline(lines, line)) {
        if (line == "*") {
            repeat = true;
            continue;
        }
        if (line.size() < 8) continue;
        const uint64_t offset = std::stoull(line.substr(0, 8), nullptr, 16);
        if (repeat) {
            while (bytes.size() < offset) {
                bytes.insert(bytes.end(), previousLine.begin(), previousLine.end());
            }
            repeat = false;
        }
        std::vector<uint8_t> current;
        const size_t bar = line.find('|');
        std::istringstream hex(
            line.substr(8, bar == std::string::npos ? std::string::npos : bar - 8));
        std::string byte;
        while (hex >> byte) current.push_back(static_cast<uint8_t>(std::stoul(byte, nullptr, 16)));
        bytes.insert(bytes.end(), current.begin(), current.end());
        if (!current.empty()) previousLine = current;
    }
    return bytes;
}

// The ```text block that follows the line "<!-- golden: NAME -->".
std::string hexdumpInSpec(const std::string& name) {
    std::ifstream in(std::string(RELUME_SOURCE_DIR) + "/docs/cache-format.md");
    std::stringstream spec;
    spec << in.rdbuf();
    const std::string text = spec.str();
    const std::string marker = "<!-- golden: " + name + " -->";
    const size_t at = text.find(marker);
    if (at == std::string::npos) return "";
    const size_t begin = text.find("```text\n", at);
    const size_t end = text.find("```\n", begin + 8);
    if (begin == std::string::npos || end == std::string::npos) return "";
    return text.substr(begin + 8, end - begin - 8);
}

TEST(Golden, SpecHexDumpIsTheGoldenFile) {
    for (const char* name : kGoldenFiles) {
        const std::string dump = hexdumpInSpec(name);
        ASSERT_FALSE(dump.empty()) << "no hex dump of " << name << " in docs/cache-format.md";
        EXPECT_EQ(parseHexdump(dump), test::readBytes(test::goldenDirectory() + "/" + name))
            << name << ": regenerate with `hexdump -C` (see docs/cache-format.md)";
    }
}

}  // namespace
}  // namespace relume::cache
