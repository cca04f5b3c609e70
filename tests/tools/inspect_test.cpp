// relume-inspect on a cache built in-process: verify on good and corrupted
// caches, per-tree statistics, the VDB files read back through OpenVDB, the
// labelled contact sheet.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "relume/cache_format/reader.h"
#include "relume/cache_format/rgbe.h"
#include "relume/cache_format/verify.h"
#include "relume/core/file.h"
#include "relume/precompute/precompute.h"
#include "relume/scene/gltf_writer.h"
#include "relume/scene/scene.h"
#include "relume/tools/inspect.h"
#include "relume/tools/vdb_io.h"
#include "run_main.h"
#include "test_support.h"

using namespace relume;
namespace fs = std::filesystem;

namespace {

std::pair<int, std::string> inspect(std::vector<std::string> args) {
    return test::runMain(inspectMain, "relume-inspect", std::move(args));
}

std::string readText(const std::string& file) {
    std::ifstream in(file, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void flipByte(const std::string& file, uint64_t offset) {
    std::fstream f(file, std::ios::in | std::ios::out | std::ios::binary);
    ASSERT_TRUE(f) << file;
    char byte = 0;
    f.seekg(static_cast<std::streamoff>(offset));
    f.read(&byte, 1);
    byte = static_cast<char>(byte ^ 0x40);
    f.seekp(static_cast<std::streamoff>(offset));
    f.write(&byte, 1);
}

// A cache of the bundled Cornell box with 4 keys, shared by the tests of this file.
class InspectTest : public ::testing::Test {
  protected:
    static void SetUpTestSuite() {
        dir_ = new test::TempDir;
        scenePath_ = dir_->file("box.gltf");
        defaultCornellScene(4).write(scenePath_);
        Scene scene = loadGltf(scenePath_);
        std::vector<Key> keys = keysFromAnimation(scene.light(), scene.light().frameTimes(), 4);
        cacheDir_ = dir_->file("cache");
        PrecomputeSettings s;
        s.width = 48;
        s.height = 40;
        s.quiet = true;
        s.syncToDisk = false;
        s.clampDistance = defaultClampDistance(scene);
        runPrecompute(scene, scene.camera(), keys, s, cacheDir_,
                      recordedSettings(s, keys, scenePath_), false);
    }
    static void TearDownTestSuite() {
        delete dir_;
        dir_ = nullptr;
    }
    static std::string copyCache(const std::string& name) {
        std::string copy = dir_->file(name);
        fs::remove_all(copy);
        fs::copy(cacheDir_, copy);
        return copy;
    }
    static test::TempDir* dir_;
    static std::string scenePath_, cacheDir_;
};
test::TempDir* InspectTest::dir_ = nullptr;
std::string InspectTest::scenePath_, InspectTest::cacheDir_;

}  // namespace

TEST_F(InspectTest, VerifyAcceptsAnIntactCache) {
    const cache::VerifyReport v = cache::verify(cacheDir_);
    EXPECT_TRUE(v.intact()) << (v.problems.empty() ? "" : v.problems[0]);
    EXPECT_TRUE(v.complete);
    cache::CacheReader reader(cacheDir_);
    uint64_t chunks = 0;
    for (uint32_t t = 0; t < reader.tileCount(); ++t) chunks += reader.tile(t).chunkCount();
    EXPECT_GT(chunks, 0u);
    EXPECT_EQ(v.chunksChecked, chunks);
    EXPECT_EQ(inspect({cacheDir_, "verify"}).first, 0);
}

TEST_F(InspectTest, VerifyFailsOnACorruptedChunkAndNamesIt) {
    const std::string broken = copyCache("broken-chunk");
    const std::string segment = (fs::path(broken) / "segment-000000.rlb").string();
    ASSERT_TRUE(fs::exists(segment));
    flipByte(segment, 4096 + 4096 + 100);  // inside the second chunk of the data area
    const cache::VerifyReport v = cache::verify(broken);
    ASSERT_EQ(v.problems.size(), 1u);
    const std::string& p = v.problems[0];
    EXPECT_NE(p.find("segment-000000.rlb"), std::string::npos) << p;
    EXPECT_NE(p.find("tile "), std::string::npos) << p;
    EXPECT_NE(p.find(" tree "), std::string::npos) << p;
    EXPECT_NE(p.find("checksum mismatch"), std::string::npos) << p;
    EXPECT_NE(p.find("8192"), std::string::npos) << p;  // the chunk's byte offset
    testing::internal::CaptureStderr();
    EXPECT_EQ(inspect({broken, "verify"}).first, 1);
    EXPECT_NE(testing::internal::GetCapturedStderr().find("chunk checksum mismatch"),
              std::string::npos);
}

TEST_F(InspectTest, VerifyFailsOnACorruptedManifestAndNamesTheSection) {
    const std::string broken = copyCache("broken-manifest");
    const std::string manifest = (fs::path(broken) / "manifest.rlm").string();
    // A byte of tree 1's record: the TREE section's checksum no longer matches.
    std::ifstream in(manifest, std::ios::binary);
    std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    cache::ManifestHeader header;
    std::memcpy(&header, bytes.data(), sizeof header);
    uint64_t treeOffset = 0;
    for (uint32_t s = 0; s < header.sectionCount; ++s) {
        cache::SectionEntry e;
        std::memcpy(&e, bytes.data() + header.headerSize + s * sizeof e, sizeof e);
        if (e.type == cache::kSectionTrees) treeOffset = e.offset;
    }
    ASSERT_GT(treeOffset, 0u);
    in.close();
    flipByte(manifest, treeOffset + 64 + 8);  // tree 1, x1
    const cache::VerifyReport v = cache::verify(broken);
    ASSERT_EQ(v.problems.size(), 1u);
    EXPECT_NE(v.problems[0].find("manifest.rlm"), std::string::npos) << v.problems[0];
    EXPECT_NE(v.problems[0].find("TREE"), std::string::npos) << v.problems[0];
}

TEST_F(InspectTest, VerifyChecksInvariantsBeyondTheFormat) {
    // A stray segment and a temporary file are notes, not damage.
    const std::string copy = copyCache("leftovers");
    std::ofstream(fs::path(copy) / "segment-000009.rlb") << "x";
    std::ofstream(fs::path(copy) / "manifest.rlm.tmp") << "x";
    // Not noted: a writer's (stale) lock, and files that are not relume's.
    std::ofstream(fs::path(copy) / ".lock") << "123\n";
    std::ofstream(fs::path(copy) / "notes.tmp") << "x";
    const cache::VerifyReport v = cache::verify(copy);
    EXPECT_TRUE(v.intact());
    EXPECT_EQ(v.notes.size(), 2u);
}

TEST_F(InspectTest, TreeStatsCountChunksAndEnergy) {
    cache::CacheReader reader(cacheDir_);
    std::vector<TreeStats> stats = treeStats(reader);
    ASSERT_EQ(stats.size(), reader.trees().size());
    // Independently: per-pixel scalar decode, in double.
    std::vector<TreeStats> expected(stats.size());
    for (uint32_t t = 0; t < reader.tileCount(); ++t)
        for (const cache::TileRun& run : reader.tile(t))
            for (uint32_t c = 0; c < run.chunkCount; ++c) {
                expected[run.treeIndices[c]].chunks++;
                for (uint32_t p = 0; p < cache::kPixelsPerTile; ++p) {
                    const uint8_t* px = run.chunk(c) + 4 * p;
                    const double scale = px[3] ? std::ldexp(1.0, px[3] - 136) : 0.0;
                    expected[run.treeIndices[c]].energy +=
                        (px[0] + px[1] + px[2] + 1.5) * scale / 3.0;
                }
            }
    for (size_t i = 0; i < stats.size(); ++i) {
        EXPECT_EQ(stats[i].chunks, expected[i].chunks) << "tree " << i;
        EXPECT_NEAR(stats[i].energy, expected[i].energy, 1e-9 * (1.0 + expected[i].energy))
            << "tree " << i;
        if (reader.trees()[i].flags & cache::kTreeFlagMissed) {
            EXPECT_EQ(stats[i].chunks, 0u);
        }
    }
}

TEST_F(InspectTest, InfoJsonDescribesTheCache) {
    auto [rc, out] = inspect({cacheDir_, "info", "--json"});
    ASSERT_EQ(rc, 0);
    nlohmann::json j = nlohmann::json::parse(out);
    cache::CacheReader reader(cacheDir_);
    EXPECT_EQ(j["keys"]["count"].get<size_t>(), reader.keys().size());
    EXPECT_EQ(j["trees"]["count"].get<size_t>(), reader.trees().size());
    EXPECT_EQ(j["resolution"][0].get<int>(), 48);
    EXPECT_EQ(j["tiles"]["total"].get<uint32_t>(), reader.tileCount());
    EXPECT_TRUE(j["complete"].get<bool>());
    EXPECT_EQ(j["sceneHash"].get<std::string>(), fmt::format("{:016x}", reader.info().sceneHash));
    EXPECT_EQ(j["layers"][0]["settings"]["scene"].get<std::string>(), scenePath_);
    EXPECT_EQ(j["bytesOnDisk"].get<uint64_t>(),
              reader.segmentFileBytes() + fs::file_size(fs::path(cacheDir_) / "manifest.rlm"));
}

TEST_F(InspectTest, TreesSortByDAndEnergy) {
    auto [rc, out] = inspect({cacheDir_, "trees", "--sort", "D", "--json"});
    ASSERT_EQ(rc, 0);
    auto rows = nlohmann::json::parse(out)["trees"];
    double previous = -1;
    bool missedSeen = false;
    for (const auto& r : rows) {
        if (!r["hit"].get<bool>()) {
            missedSeen = true;
            continue;
        }
        EXPECT_FALSE(missedSeen) << "missed trees come last";
        EXPECT_GE(r["D"].get<double>(), previous);
        previous = r["D"].get<double>();
    }
    auto [rc2, out2] = inspect({cacheDir_, "trees", "--sort", "energy", "--limit", "3", "--json"});
    ASSERT_EQ(rc2, 0);
    auto top = nlohmann::json::parse(out2)["trees"];
    ASSERT_EQ(top.size(), 3u);
    EXPECT_GE(top[0]["energy"].get<double>(), top[1]["energy"].get<double>());
    EXPECT_GE(top[1]["energy"].get<double>(), top[2]["energy"].get<double>());
}

TEST_F(InspectTest, CoverageGridReadsBackThroughOpenVdb) {
    const std::string vdbPath = dir_->file("coverage.vdb");
    auto [rc, out] = inspect(
        {cacheDir_, "coverage", "--grid", "-o", vdbPath, "--voxels", "8", "--probes", "64"});
    ASSERT_EQ(rc, 0) << out;
    std::vector<vdb::GridSummary> grids = vdb::readSummary(vdbPath);
    ASSERT_EQ(grids.size(), 1u);
    EXPECT_EQ(grids[0].name, "coverage");
    EXPECT_EQ(grids[0].valueType, "float");
    EXPECT_GE(grids[0].minValue, 0.0f);
    EXPECT_LE(grids[0].maxValue, 1.0f);
    EXPECT_GE(grids[0].activeVoxels, 8u * 3u);
    EXPECT_EQ(grids[0].metadata.at("relume:probes"), "64");
    // At (the voxel nearest) each key, the light is covered.
    cache::CacheReader reader(cacheDir_);
    for (const cache::KeyRecord& k : reader.keys()) {
        const glm::dvec3 z(k.positionWorld[0], k.positionWorld[1], k.positionWorld[2]);
        EXPECT_GT(vdb::sampleFloatGrid(vdbPath, "coverage", z), 0.9f);
    }
    auto [rcAt, at] =
        inspect({cacheDir_, "coverage", "--at", "1,1.4,1", "--json", "--probes", "64"});
    ASSERT_EQ(rcAt, 0);
    EXPECT_GT(nlohmann::json::parse(at)["coverage"].get<double>(), 0.9);
}

TEST_F(InspectTest, FirstHitsReadBackThroughOpenVdb) {
    const std::string vdbPath = dir_->file("firsthits.vdb");
    ASSERT_EQ(inspect({cacheDir_, "export-vdb", "-o", vdbPath}).first, 0);
    cache::CacheReader reader(cacheDir_);
    uint64_t hit = 0;
    for (const auto& t : reader.trees()) hit += !(t.flags & cache::kTreeFlagMissed);
    std::vector<vdb::GridSummary> grids = vdb::readSummary(vdbPath);
    ASSERT_EQ(grids.size(), 2u);
    EXPECT_EQ(grids[0].name, "firsthits");
    EXPECT_EQ(grids[0].pointCount, hit);
    EXPECT_EQ(grids[1].name, "firsthits_count");
    EXPECT_EQ(grids[1].valueType, "float");
    EXPECT_GE(grids[1].minValue, 1.0f);
    for (const char* attr : {"P", "key", "D"})
        EXPECT_NE(std::find(grids[0].attributes.begin(), grids[0].attributes.end(), attr),
                  grids[0].attributes.end())
            << attr;
    vdb::PointSet points = vdb::readPoints(vdbPath, "firsthits");
    ASSERT_EQ(points.positionsWorld.size(), hit);
    for (size_t i = 0; i < points.tree.size(); ++i) {
        const cache::TreeRecord& t = reader.trees()[static_cast<size_t>(points.tree[i])];
        EXPECT_EQ(points.key[i], static_cast<int32_t>(t.keyIndex));
        EXPECT_FLOAT_EQ(points.denominator[i], static_cast<float>(t.denominator));
        EXPECT_NEAR(glm::length(points.positionsWorld[i] -
                                glm::vec3(t.x1World[0], t.x1World[1], t.x1World[2])),
                    0.0f, 1e-4f);
    }
}

TEST_F(InspectTest, ThumbsWriteALabelledSheet) {
    const std::string png = dir_->file("sheet.png");
    auto [rc, out] = inspect({cacheDir_, "thumbs", "-o", png, "--size", "24", "--trees", "0:5"});
    ASSERT_EQ(rc, 0) << out;
    EXPECT_GT(fs::file_size(png), 100u);
    EXPECT_NE(out.find("6 trees (0..5)"), std::string::npos) << out;
    // The labels are text in an SVG beside the PNG, which it shows.
    const std::string svg = readText(dir_->file("sheet.svg"));
    EXPECT_NE(svg.find("href=\"sheet.png\""), std::string::npos) << svg;
    EXPECT_NE(svg.find(">T0 K0</text>"), std::string::npos) << svg;
    EXPECT_NE(svg.find(">T5 K"), std::string::npos) << svg;
    size_t texts = 0;
    for (size_t at = svg.find("<text"); at != std::string::npos; at = svg.find("<text", at + 1))
        ++texts;
    EXPECT_EQ(texts, 12u);  // two lines per tree
    EXPECT_EQ(inspect({cacheDir_, "thumbs", "-o", dir_->file("sheet.svg")}).first, 2);
}

// ln -s VICTIM at a VDB file's final name and at the names its temporary
// will try (and a dangling link): the file is written through a stream over
// a temporary created exclusively beside them, never through a link, and the
// rename replaces the link at the final name. The victim keeps its bytes.
TEST(VdbFiles, ALinkAtTheTemporaryOrTheFinalNameIsNeverFollowed) {
    test::TempDir dir, elsewhere;
    const std::string victim = elsewhere.file("victim"), missing = elsewhere.file("missing");
    const std::string bytes = "the victim's own bytes\n";
    std::ofstream(victim, std::ios::binary) << bytes;
    const std::string path = dir.file("grid.vdb");
    fs::create_symlink(victim, path);
    fs::create_symlink(victim, path + ".tmp");  // the name it once used
    for (uint64_t k = 0; k < 2; ++k) fs::create_symlink(victim, detail::nextTemporaryPath(path, k));
    fs::create_symlink(missing, detail::nextTemporaryPath(path, 2));
    vdb::DenseFloatGrid grid;
    grid.name = "coverage";
    grid.nx = 3, grid.ny = 2, grid.nz = 2;
    grid.values = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};
    grid.metadata["relume:test"] = "yes";
    vdb::writeFloatGrid(path, grid);
    EXPECT_EQ(readText(victim), bytes);
    EXPECT_FALSE(fs::exists(missing));
    ASSERT_EQ(fs::symlink_status(path).type(), fs::file_type::regular);
    const std::vector<vdb::GridSummary> grids = vdb::readSummary(path);
    ASSERT_EQ(grids.size(), 1u);
    EXPECT_EQ(grids[0].name, "coverage");
    EXPECT_EQ(grids[0].activeVoxels, 12u);
    EXPECT_EQ(grids[0].minValue, 1.0f);
    EXPECT_EQ(grids[0].maxValue, 12.0f);
    EXPECT_EQ(grids[0].metadata.at("relume:test"), "yes");
    EXPECT_EQ(vdb::sampleFloatGrid(path, "coverage", glm::dvec3(2, 1, 1)), 12.0f);
    for (const auto& e : fs::directory_iterator(dir.file("")))
        if (e.path().extension() == ".tmp") {
            EXPECT_TRUE(e.is_symlink()) << e.path();  // planted
        }
}
