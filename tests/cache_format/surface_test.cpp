// A surface cache's sections (format.h, kFeatureSurfaceAtlas): the atlas
// round-trips through the writer, a reopened writer and a merge keep it, a
// screen cache has none, and every bad atlas record is refused naming it.
#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include "cache_test_support.h"
#include "relume/cache_format/errors.h"
#include "relume/cache_format/reader.h"
#include "relume/cache_format/writer.h"

namespace relume::cache {
namespace {

using test::Synthetic;
using test::TempDir;

// An atlas of 5 triangles in 2 charts, with distinct UVs.
SurfaceAtlasSetup syntheticAtlas() {
    SurfaceAtlasSetup a;
    a.atlas.triangleCount = 5;
    a.atlas.chartCount = 2;
    a.atlas.paddingTexels = 2;
    a.atlas.texelSizeWorld = 0.025f;
    a.triangles.resize(5);
    for (uint32_t t = 0; t < 5; ++t) {
        for (int v = 0; v < 3; ++v) {
            a.triangles[t].uv[v][0] = 0.1f * static_cast<float>(t) + 0.01f * static_cast<float>(v);
            a.triangles[t].uv[v][1] = 0.5f + 0.05f * static_cast<float>(v);
        }
        a.triangles[t].chart = t < 3 ? 0 : 1;
    }
    return a;
}

void buildSurface(const std::string& dir, const Synthetic& s) {
    CacheSetup setup = s.setup();
    setup.surface = syntheticAtlas();
    WriterOptions options;
    options.syncToDisk = false;
    CacheWriter writer = CacheWriter::create(dir, setup, s.gbuffer(), s.layer(0, 0, 0), options);
    for (uint32_t tile = 0; tile < writer.tileCount(); ++tile) s.writeTile(writer, tile, 0);
    writer.commit();
}

void expectSyntheticAtlas(const ManifestView& m) {
    const SurfaceAtlasSetup a = syntheticAtlas();
    ASSERT_TRUE(m.surface());
    EXPECT_NE(m.header.requiredFeatures & kFeatureSurfaceAtlas, 0u);
    EXPECT_EQ(std::memcmp(m.atlas, &a.atlas, sizeof a.atlas), 0);
    ASSERT_EQ(m.atlasTriangles.size(), a.triangles.size());
    EXPECT_EQ(std::memcmp(m.atlasTriangles.data(), a.triangles.data(),
                          a.triangles.size() * sizeof(AtlasTriangleRecord)),
              0);
}

TEST(SurfaceCache, TheAtlasRoundTripsAndSurvivesAReopenedWriter) {
    TempDir dir;
    const Synthetic s;
    buildSurface(dir / "c", s);
    expectSyntheticAtlas(CacheReader(dir / "c").manifest());
    {
        // A writer reopened on the complete cache (an append) keeps the atlas.
        WriterOptions options;
        options.syncToDisk = false;
        CacheWriter writer = CacheWriter::open(dir / "c", options);
        writer.beginLayer(s.layer(s.keyCount, s.treeCount, s.keyCount), {});
        for (uint32_t tile = 0; tile < writer.tileCount(); ++tile)
            s.writeTile(writer, tile, s.treeCount);
        writer.commit();
    }
    const CacheReader reader(dir / "c");
    expectSyntheticAtlas(reader.manifest());
    EXPECT_EQ(reader.layers().size(), 2u);
    // The atlas is part of the cache's identity: the same build as a screen
    // cache has another id, no surface sections and no surface bit.
    buildSurface(dir / "d", s);
    EXPECT_EQ(CacheReader(dir / "d").info().cacheId, CacheReader(dir / "c").info().cacheId);
    CacheWriter screen =
        CacheWriter::create(dir / "e", s.setup(), s.gbuffer(), s.layer(0, 0, 0), {});
    screen.commit();
    const CacheReader screenReader(dir / "e");
    EXPECT_FALSE(screenReader.manifest().surface());
    EXPECT_EQ(screenReader.manifest().header.requiredFeatures & kFeatureSurfaceAtlas, 0u);
    EXPECT_NE(screenReader.info().cacheId, reader.info().cacheId);
}

TEST(SurfaceCache, AWriterRefusesAnAtlasOfTheWrongTriangleCount) {
    TempDir dir;
    const Synthetic s;
    CacheSetup setup = s.setup();
    setup.surface = syntheticAtlas();
    setup.surface->atlas.triangleCount = 4;
    EXPECT_THROW(CacheWriter::create(dir / "c", setup, s.gbuffer(), s.layer(0, 0, 0), {}),
                 std::invalid_argument);
}

// Edits a surface cache's manifest (then reseals it) and expects the reader's
// CorruptCacheError to name `element` and say `words`.
class BadSurface : public ::testing::Test {
  protected:
    void SetUp() override {
        buildSurface(dir / "c", Synthetic{});
        manifest = test::readBytes(manifestPath());
        atlasAt = test::sectionOf(manifest, kSectionAtlas).offset;
        trianglesAt = test::sectionOf(manifest, kSectionAtlasTriangles).offset;
    }
    std::string manifestPath() const { return dir / "c/manifest.rlm"; }
    void expectRefused(const std::string& element, const std::string& words) {
        test::resealManifest(manifest);
        test::writeBytes(manifestPath(), manifest);
        try {
            const CacheReader reader(dir / "c");
            ADD_FAILURE() << "opened; expected a CorruptCacheError naming " << element;
        } catch (const CorruptCacheError& e) {
            EXPECT_EQ(e.element(), element) << e.what();
            EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
            EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << e.what();
        }
    }
    TempDir dir;
    std::vector<uint8_t> manifest;
    uint64_t atlasAt = 0, trianglesAt = 0;
};

TEST_F(BadSurface, SectionsWithoutTheFeatureBit) {
    const uint64_t features = test::loadAt<uint64_t>(manifest, 16);
    test::storeAt<uint64_t>(manifest, 16, features & ~kFeatureSurfaceAtlas);
    expectRefused("section ATLS", "without the surface feature");
}

TEST_F(BadSurface, AChartBeyondTheCount) {
    test::storeAt<uint32_t>(manifest, trianglesAt + 3 * sizeof(AtlasTriangleRecord) + 24, 2);
    expectRefused("atlas triangle 3", "chart 2 is not below chartCount 2");
}

TEST_F(BadSurface, AUvOutsideTheUnitSquare) {
    test::storeAt<float>(manifest, trianglesAt + sizeof(AtlasTriangleRecord) + 12, 1.5f);
    expectRefused("atlas triangle 1", "uv[1][1] 1.5 is not within [0, 1]");
    test::storeAt<float>(manifest, trianglesAt + sizeof(AtlasTriangleRecord) + 12,
                         std::numeric_limits<float>::quiet_NaN());
    expectRefused("atlas triangle 1", "is not within [0, 1]");
}

TEST_F(BadSurface, ATexelSizeThatIsNotPositive) {
    test::storeAt<float>(manifest, atlasAt + 16, 0.0f);
    expectRefused("section ATLS", "texelSizeWorld 0 is not within");
    test::storeAt<float>(manifest, atlasAt + 16, std::numeric_limits<float>::infinity());
    expectRefused("section ATLS", "texelSizeWorld inf is not within");
}

TEST_F(BadSurface, UnknownFlagsAndReservedFields) {
    test::storeAt<uint32_t>(manifest, atlasAt + 12, 2);
    expectRefused("section ATLS", "flags 0x2 set reserved bits");
    test::storeAt<uint32_t>(manifest, atlasAt + 12, 0);
    test::storeAt<uint32_t>(manifest, atlasAt + 20, 1);
    expectRefused("section ATLS", "reserved fields are not 0");
    test::storeAt<uint32_t>(manifest, atlasAt + 20, 0);
    test::storeAt<uint32_t>(manifest, trianglesAt + 28, 7);
    expectRefused("atlas triangle 0", "reserved is not 0");
}

TEST_F(BadSurface, CountsThatDisagree) {
    test::storeAt<uint32_t>(manifest, atlasAt, 6);  // triangleCount, ATRI holds 5
    expectRefused("section ATRI", "recordCount (ATLS triangleCount)");
    test::storeAt<uint32_t>(manifest, atlasAt, 5);
    test::storeAt<uint32_t>(manifest, atlasAt + 4, 0);  // chartCount
    expectRefused("section ATLS", "chartCount 0 is outside 1..triangleCount (5)");
    test::storeAt<uint32_t>(manifest, atlasAt + 4, 2);
    test::storeAt<uint32_t>(manifest, atlasAt + 8, 65);  // paddingTexels
    expectRefused("section ATLS", "paddingTexels 65 exceeds 64");
}

}  // namespace
}  // namespace relume::cache
