// Bad caches: truncated, flipped, mis-sized, mis-versioned and incomplete
// copies of the golden cache. Each must give its typed error naming the file
// and the element, and none may crash or read out of bounds (CI runs these
// under AddressSanitizer).
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <optional>

#include <gtest/gtest.h>

#include "cache_test_support.h"
#include "relume/cache_format/parse.h"
#include "relume/cache_format/reader.h"

namespace relume::cache {
namespace {

using test::loadAt;
using test::storeAt;

enum class Tier { Opens, NotACache, Corrupt, Unsupported, Io };

const char* tierName(Tier tier) {
    switch (tier) {
        case Tier::Opens:
            return "opens";
        case Tier::NotACache:
            return "NotACacheError";
        case Tier::Corrupt:
            return "CorruptCacheError";
        case Tier::Unsupported:
            return "UnsupportedCacheError";
        case Tier::Io:
            return "CacheIoError";
    }
    return "?";
}

struct Outcome {
    Tier tier = Tier::Opens;
    std::string what, file, element;
};

std::ostream& operator<<(std::ostream& out, const Outcome& o) {
    return out << tierName(o.tier) << ": " << o.what;
}

// Opens the cache and reads every tile (verifying chunk checksums unless
// told otherwise); returns how that ended.
Outcome openAndReadAll(const std::string& path, const ReaderOptions& options = {}) {
    Outcome outcome;
    auto fill = [&](Tier tier, const CacheError& e) {
        outcome = Outcome{tier, e.what(), e.file(), e.element()};
    };
    try {
        const CacheReader reader(path, options);
        for (uint32_t t = 0; t < reader.tileCount(); ++t) (void)reader.tile(t);
    } catch (const NotACacheError& e) {
        fill(Tier::NotACache, e);
    } catch (const UnsupportedCacheError& e) {
        fill(Tier::Unsupported, e);
    } catch (const CorruptCacheError& e) {
        fill(Tier::Corrupt, e);
    } catch (const CacheIoError& e) {
        fill(Tier::Io, e);
    }
    return outcome;
}

// A private copy of the golden cache whose bytes a test edits.
class BadCache : public ::testing::Test {
  protected:
    void SetUp() override {
        path = dir / "c";
        test::copyDirectory(test::goldenDirectory(), path);
        manifest = test::readBytes(manifestPath());
        segment = test::readBytes(segmentPath());
    }
    std::string manifestPath() const { return path + "/manifest.rlm"; }
    std::string segmentPath() const { return path + "/segment-000000.rlb"; }
    void save(const std::vector<uint8_t>& m, const std::vector<uint8_t>& s) const {
        test::writeBytes(manifestPath(), m);
        test::writeBytes(segmentPath(), s);
    }
    Outcome openWith(const std::vector<uint8_t>& m, const std::vector<uint8_t>& s,
                     const ReaderOptions& options = {}) const {
        save(m, s);
        return openAndReadAll(path, options);
    }
    // Expects `tier`, the file named, and each of `words` in the message.
    void expectFailure(const Outcome& o, Tier tier, const std::string& file,
                       std::initializer_list<const char*> words) const {
        EXPECT_EQ(o.tier, tier) << o;
        EXPECT_EQ(o.file, file) << o;
        for (const char* w : words)
            EXPECT_NE(o.what.find(w), std::string::npos) << w << " in " << o;
    }

    uint64_t segmentIndexOffset() const {
        return loadAt<uint64_t>(segment, offsetof(SegmentHeader, indexOffset));
    }

    test::TempDir dir;
    std::string path;
    std::vector<uint8_t> manifest, segment;
};

TEST_F(BadCache, TheUneditedCopyOpens) {
    EXPECT_EQ(openWith(manifest, segment).tier, Tier::Opens);
}

TEST_F(BadCache, ManifestTruncatedAtEverySectionBoundaryAndMidSection) {
    std::vector<uint64_t> cuts = {0, 1, 7, 8, 11, 12, 40, 63, 64, 64 + 32, 64 + 8 * 32 - 1};
    for (const KnownSection& known : kKnownSections) {
        const SectionEntry s = test::sectionOf(manifest, known.type);
        const uint64_t size = uint64_t{s.recordSize} * s.recordCount;
        for (uint64_t cut : {s.offset, s.offset + size / 2, s.offset + size}) cuts.push_back(cut);
    }
    cuts.push_back(manifest.size() - 1);
    for (uint64_t cut : cuts) {
        if (cut >= manifest.size()) continue;
        SCOPED_TRACE("manifest cut at byte " + std::to_string(cut));
        const std::vector<uint8_t> truncated(manifest.begin(), manifest.begin() + cut);
        const Outcome o = openWith(truncated, segment);
        expectFailure(o, cut < 8 ? Tier::NotACache : Tier::Corrupt, manifestPath(), {});
        if (cut >= 64) {
            EXPECT_NE(o.what.find("truncated"), std::string::npos) << o;
        }
    }
}

TEST_F(BadCache, SegmentTruncatedAtEveryBoundaryAndMidChunk) {
    const uint64_t index = segmentIndexOffset();
    std::vector<uint64_t> cuts = {0,
                                  7,
                                  8,
                                  100,
                                  4095,
                                  4096,
                                  4096 + 2048,
                                  2 * 4096,
                                  3 * 4096 + 1,
                                  index,
                                  index + 8,
                                  index + 16,
                                  index + 40,
                                  segment.size() - 1};
    for (uint64_t cut : cuts) {
        SCOPED_TRACE("segment cut at byte " + std::to_string(cut));
        const std::vector<uint8_t> truncated(segment.begin(), segment.begin() + cut);
        expectFailure(openWith(manifest, truncated), Tier::Corrupt, segmentPath(), {});
    }
}

// The section (or structure) that holds byte `i` of the manifest.
std::string manifestPartOf(const std::vector<uint8_t>& m, uint64_t i) {
    if (i < 64) return "header";
    if (i < 64 + 8 * 32) return "section table";
    for (const KnownSection& known : kKnownSections) {
        const SectionEntry s = test::sectionOf(m, known.type);
        if (i >= s.offset && i < s.offset + uint64_t{s.recordSize} * s.recordCount) {
            return "section " + sectionName(known.type);
        }
    }
    return "padding";
}

TEST_F(BadCache, AFlippedByteAnywhereInTheManifest) {
    for (uint64_t i = 0; i < manifest.size(); ++i) {
        std::vector<uint8_t> m = manifest;
        m[i] ^= 0x5a;
        const Outcome o = openWith(m, segment);
        const std::string part = manifestPartOf(manifest, i);
        SCOPED_TRACE("flipped manifest byte " + std::to_string(i) + " in " + part);
        const Tier tier = i < 8 ? Tier::NotACache : i < 12 ? Tier::Unsupported : Tier::Corrupt;
        ASSERT_EQ(o.tier, tier) << o;
        ASSERT_EQ(o.file, manifestPath()) << o;
        if (i >= 12) {
            ASSERT_NE(o.element.find(part), std::string::npos) << o;
        }
    }
}

TEST_F(BadCache, AFlippedByteAnywhereInTheSegmentHeaderOrIndex) {
    const uint64_t index = segmentIndexOffset();
    std::vector<uint64_t> positions;
    for (uint64_t i = 0; i < kSegmentHeaderBytes; ++i) positions.push_back(i);
    for (uint64_t i = index; i < segment.size(); ++i) positions.push_back(i);
    for (uint64_t i : positions) {
        std::vector<uint8_t> s = segment;
        s[i] ^= 0x01;
        SCOPED_TRACE("flipped segment byte " + std::to_string(i));
        const Outcome o = openWith(manifest, s);
        // Byte 8 turns version 1 into 0 (corrupt); 9..11 make a newer version.
        ASSERT_EQ(o.tier, i >= 9 && i < 12 ? Tier::Unsupported : Tier::Corrupt) << o;
        ASSERT_EQ(o.file, segmentPath()) << o;
        ASSERT_NE(o.element.find(i < kSegmentHeaderBytes ? "segment header" : "segment index"),
                  std::string::npos)
            << o;
    }
}

TEST_F(BadCache, AFlippedByteInEveryChunkIsFoundOnFirstUse) {
    struct Chunk {
        uint32_t tile, tree;
    };
    const Chunk chunks[] = {{0, 0}, {1, 0}, {1, 1}};  // the golden layout, in file order
    for (uint32_t c = 0; c < 3; ++c) {
        for (uint64_t within : {uint64_t{0}, uint64_t{2047}, uint64_t{4095}}) {
            std::vector<uint8_t> s = segment;
            const uint64_t at = kSegmentHeaderBytes + uint64_t{c} * kChunkBytes + within;
            s[at] ^= 0x80;
            SCOPED_TRACE("flipped byte " + std::to_string(at));
            const std::string element = "tile " + std::to_string(chunks[c].tile) + " tree " +
                                        std::to_string(chunks[c].tree);
            const Outcome o = openWith(manifest, s);
            expectFailure(o, Tier::Corrupt, segmentPath(), {"checksum mismatch"});
            EXPECT_EQ(o.element, element) << o;
            // Benchmarks may skip verification: the bytes are then served as they are.
            ReaderOptions unchecked;
            unchecked.verifyChecksums = false;
            EXPECT_EQ(openWith(manifest, s, unchecked).tier, Tier::Opens);
            const CacheReader reader(path, unchecked);
            EXPECT_THROW(reader.verifyAll(), CorruptCacheError);
        }
    }
}

TEST(CacheText, SectionNamesAndHex) {
    EXPECT_EQ(sectionName(kSectionTrees), "TREE");
    EXPECT_EQ(sectionName(knownSection(SectionId::GBuffer).type), "GBUF");
    EXPECT_EQ(sectionName(0x01020304), "0x0000000001020304");
    EXPECT_EQ(hexBytes(kManifestMagic, 8), "89 52 4c 4d 0d 0a 1a 0a");
    EXPECT_EQ(hexBytes(kSegmentMagic, 1), "89");
    EXPECT_EQ(hexBytes(kSegmentMagic, 0), "");
}

TEST_F(BadCache, ARecordSizeThatIsNotTheSpecs) {
    std::vector<uint8_t> m = manifest;  // 32-byte trees: the 128 bytes read as 4 records
    const uint64_t trees = test::sectionEntryOffset(m, kSectionTrees);
    storeAt<uint32_t>(m, trees + offsetof(SectionEntry, recordSize), 32);
    storeAt<uint64_t>(m, trees + offsetof(SectionEntry, recordCount), 4);
    test::resealManifest(m);
    expectFailure(openWith(m, segment), Tier::Corrupt, manifestPath(),
                  {"section TREE (table entry 5)", "recordSize: expected 64, found 32"});
}

TEST_F(BadCache, WrongMagic) {
    std::vector<uint8_t> m = manifest;
    std::memcpy(m.data(), "\x89PNG\r\n\x1a\n", 8);
    expectFailure(openWith(m, segment), Tier::NotACache, manifestPath(),
                  {"magic is 89 50 4e 47", "expected 89 52 4c 4d 0d 0a 1a 0a"});
    expectFailure(openWith({}, segment), Tier::NotACache, manifestPath(), {"too short"});
    std::vector<uint8_t> s = segment;
    s[3] = 'M';  // a manifest's magic where a segment's belongs
    expectFailure(openWith(manifest, s), Tier::Corrupt, segmentPath(), {"magic"});
}

TEST_F(BadCache, NotACacheDirectory) {
    std::filesystem::remove(manifestPath());
    expectFailure(openAndReadAll(path), Tier::NotACache, manifestPath(), {"missing"});
    test::writeBytes(dir / "file.exr", {1, 2, 3});
    expectFailure(openAndReadAll(dir / "file.exr"), Tier::NotACache, dir / "file.exr",
                  {"not a directory"});
    EXPECT_EQ(openAndReadAll(dir / "nothing-here").tier, Tier::Io);
}

TEST_F(BadCache, UnknownVersion) {
    std::vector<uint8_t> m = manifest;
    storeAt<uint32_t>(m, 8, 2);  // checked before the checksum, which v2 may define otherwise
    expectFailure(openWith(m, segment), Tier::Unsupported, manifestPath(),
                  {"format version 2", "supports version 1"});
    storeAt<uint32_t>(m, 8, 0);
    test::resealManifest(m);
    expectFailure(openWith(m, segment), Tier::Corrupt, manifestPath(), {"version 0"});
    std::vector<uint8_t> s = segment;
    storeAt<uint32_t>(s, 8, 7);
    expectFailure(openWith(manifest, s), Tier::Unsupported, segmentPath(), {"format version 7"});
}

TEST_F(BadCache, UnknownRequiredFeatureBit) {
    std::vector<uint8_t> m = manifest;
    storeAt<uint64_t>(m, offsetof(ManifestHeader, requiredFeatures), uint64_t{1} << 5);
    test::resealManifest(m);
    expectFailure(openWith(m, segment), Tier::Unsupported, manifestPath(),
                  {"unknown required feature bits 0x0000000000000020"});
    // An unknown optional bit is ignored.
    m = manifest;
    storeAt<uint64_t>(m, offsetof(ManifestHeader, optionalFeatures), uint64_t{1} << 9);
    test::resealManifest(m);
    EXPECT_EQ(openWith(m, segment).tier, Tier::Opens);
    std::vector<uint8_t> s = segment;
    storeAt<uint64_t>(s, offsetof(SegmentHeader, requiredFeatures), uint64_t{1} << 63);
    m = manifest;
    test::resealSegment(s, m, 0);
    expectFailure(openWith(m, s), Tier::Unsupported, segmentPath(), {"required feature"});
}

TEST_F(BadCache, OffsetsPastTheEnd) {
    std::vector<uint8_t> m = manifest;
    const uint64_t trees = test::sectionEntryOffset(m, kSectionTrees);
    storeAt<uint64_t>(m, trees + offsetof(SectionEntry, offset), manifest.size() + 64);
    test::resealManifest(m);
    expectFailure(openWith(m, segment), Tier::Corrupt, manifestPath(),
                  {"section TREE", "past the end of the file"});

    m = manifest;  // a count whose size overflows 64 bits
    storeAt<uint64_t>(m, trees + offsetof(SectionEntry, recordCount), uint64_t{1} << 60);
    test::resealManifest(m);
    expectFailure(openWith(m, segment), Tier::Corrupt, manifestPath(), {"overflows 64 bits"});

    m = manifest;  // a count that fits 64 bits but not the file
    storeAt<uint64_t>(m, trees + offsetof(SectionEntry, recordCount), 1000000);
    test::resealManifest(m);
    expectFailure(openWith(m, segment), Tier::Corrupt, manifestPath(), {"past the end"});

    m = manifest;  // the section table itself
    storeAt<uint32_t>(m, offsetof(ManifestHeader, sectionCount), 200);
    test::resealManifest(m);
    expectFailure(openWith(m, segment), Tier::Corrupt, manifestPath(),
                  {"section table", "past the end"});

    std::vector<uint8_t> s = segment;  // a run's chunks beyond the data area
    m = manifest;
    storeAt<uint32_t>(s, segmentIndexOffset() + 16 + offsetof(RunEntry, chunkCount), 2000);
    test::resealSegment(s, m, 0);
    expectFailure(openWith(m, s), Tier::Corrupt, segmentPath(), {"run 1 (tile 1)"});

    s = segment;  // a header whose index lies past the end
    m = manifest;
    storeAt<uint64_t>(s, offsetof(SegmentHeader, chunkCount), 1u << 30);
    test::resealSegment(s, m, 0);
    expectFailure(openWith(m, s), Tier::Corrupt, segmentPath(), {"exceeds the file"});
}

TEST_F(BadCache, OverlappingChunksAndSections) {
    std::vector<uint8_t> s = segment;
    std::vector<uint8_t> m = manifest;
    storeAt<uint64_t>(s, segmentIndexOffset() + 16 + offsetof(RunEntry, firstChunk), 0);
    test::resealSegment(s, m, 0);
    expectFailure(openWith(m, s), Tier::Corrupt, segmentPath(),
                  {"run 1 (tile 1)", "firstChunk 0, expected 1", "overlaps"});

    m = manifest;
    const SectionEntry info = test::sectionOf(m, kSectionInfo);
    storeAt<uint64_t>(m,
                      test::sectionEntryOffset(m, kSectionCamera) + offsetof(SectionEntry, offset),
                      info.offset + 8);
    test::resealManifest(m);
    expectFailure(openWith(m, segment), Tier::Corrupt, manifestPath(), {"overlaps section INFO"});

    s = segment;  // the same tile twice
    m = manifest;
    storeAt<uint32_t>(s, segmentIndexOffset() + 16, 0);
    test::resealSegment(s, m, 0);
    expectFailure(openWith(m, s), Tier::Corrupt, segmentPath(), {"tile 0 is stored twice"});
}

TEST_F(BadCache, AbsurdDimensionsAndCounts) {
    std::vector<uint8_t> m = manifest;
    const uint64_t info = test::sectionOf(m, kSectionInfo).offset;
    storeAt<uint32_t>(m, info + offsetof(InfoRecord, width), 0xffffffffu);
    test::resealManifest(m);
    expectFailure(openWith(m, segment), Tier::Corrupt, manifestPath(),
                  {"width 4294967295", "ReaderLimits::maxWidth"});

    m = manifest;
    storeAt<uint32_t>(m, info + offsetof(InfoRecord, samplesPerPixel), 0);
    test::resealManifest(m);
    expectFailure(openWith(m, segment), Tier::Corrupt, manifestPath(), {"samplesPerPixel 0"});

    m = manifest;
    storeAt<uint32_t>(m, info + offsetof(InfoRecord, tilesX), 3);
    test::resealManifest(m);
    expectFailure(openWith(m, segment), Tier::Corrupt, manifestPath(),
                  {"tilesX: expected 2, found 3"});

    ReaderOptions strict;  // limits are the caller's to choose
    strict.limits.maxWidth = 16;
    expectFailure(openWith(manifest, segment, strict), Tier::Corrupt, manifestPath(),
                  {"width 33", "1..16"});
    strict = ReaderOptions();
    strict.limits.maxTrees = 1;
    expectFailure(openWith(manifest, segment, strict), Tier::Corrupt, manifestPath(),
                  {"section TREE", "maxTrees"});
}

TEST_F(BadCache, BadRecordValues) {
    std::vector<uint8_t> m = manifest;
    const uint64_t trees = test::sectionOf(m, kSectionTrees).offset;
    storeAt<uint32_t>(m, trees + sizeof(TreeRecord) + offsetof(TreeRecord, keyIndex), 5);
    test::resealManifest(m);
    expectFailure(openWith(m, segment), Tier::Corrupt, manifestPath(), {"tree 1", "keyIndex 5"});

    m = manifest;
    storeAt<double>(m, trees + offsetof(TreeRecord, denominator), -1.0);
    test::resealManifest(m);
    expectFailure(openWith(m, segment), Tier::Corrupt, manifestPath(), {"tree 0", "denominator"});

    std::vector<uint8_t> s = segment;  // a chunk of a tree outside the layer
    m = manifest;
    const uint64_t treeArray = segmentIndexOffset() + 2 * sizeof(RunEntry);
    storeAt<uint32_t>(s, treeArray + 8, 9);
    test::resealSegment(s, m, 0);
    expectFailure(openWith(m, s), Tier::Corrupt, segmentPath(), {"tile 1 chunk 1", "tree index 9"});
}

// The writer's invariants beyond the ranges (spec §9): reserved fields and
// flag bits 0, a miss stores +0, D ≥ +0 and not without a key in front of x1,
// a spot's peak density from its cones, a G-buffer normal facing the camera,
// settings that tile SETT. Each edit is resealed: only the rule stops it.
TEST_F(BadCache, WriterInvariantsBeyondTheRanges) {
    const uint64_t keys = test::sectionOf(manifest, kSectionKeys).offset;
    const uint64_t trees = test::sectionOf(manifest, kSectionTrees).offset;
    const uint64_t gbuf = test::sectionOf(manifest, kSectionGBuffer).offset;
    const uint64_t camera = test::sectionOf(manifest, kSectionCamera).offset;
    const uint64_t segs = test::sectionOf(manifest, kSectionSegments).offset;
    const uint64_t layers = test::sectionOf(manifest, kSectionLayers).offset;
    auto bits = [](float f) {
        uint32_t u;
        std::memcpy(&u, &f, 4);
        return u;
    };
    struct Case {
        std::vector<std::pair<uint64_t, uint32_t>> words;  // (offset, value)
        std::initializer_list<const char*> message;
    };
    const uint64_t sample1 = gbuf + sizeof(GBufferSample);  // a miss
    const Case cases[] = {
        // G-buffer: flag 2 (reserved) on a miss with a position; a miss with an albedo.
        {{{sample1 + 36, 2}, {sample1, bits(0.5f)}}, {"G-buffer sample 1", "reserved bits"}},
        {{{sample1 + 24, bits(0.5f)}}, {"G-buffer sample 1", "missed the scene", "+0"}},
        {{{gbuf + 36, 3}}, {"G-buffer sample 0", "flags 0x3", "reserved bits"}},
        // Sample 0 at (0, 0, -1) seen from (0, 1, 4): its normal (0, 0, 1) flipped.
        {{{gbuf + 20, bits(-1.0f)}}, {"G-buffer sample 0", "faces away from the camera"}},
        // Trees: D = −0; reserved bits and fields; a missed shot with values; n1 flipped.
        {{{trees + 52, 0x80000000u}}, {"tree 0", "denominator D -0"}},
        {{{trees + 4, 0x10}}, {"tree 0", "flags 0x10", "reserved bits"}},
        {{{trees + 44, 1}}, {"tree 0", "reserved 0x1"}},
        {{{trees + 60, 1}}, {"tree 0", "reserved2 0x100000000"}},
        {{{sizeof(TreeRecord) + trees + 4, 1}}, {"tree 1", "missed the scene", "+0"}},
        {{{trees + 28, bits(-1.0f)}}, {"tree 0", "D is 0.5", "no key lies in front of x1"}},
        // Keys: reserved fields; a point light's cones; a spot's peak density.
        {{{keys + 56, 1}}, {"key 0", "flags 0x1", "reserved"}},
        {{{keys + 60, 4}}, {"key 0", "reserved 0x4"}},
        {{{keys + 36, bits(0.1f)}}, {"key 0", "a point light's cones are +0"}},
        {{{keys + 24, 1}, {keys + 32, bits(0.3f)}, {keys + 36, bits(0.6f)}},
         {"key 0", "peak density 0.0795775 /sr is not 1/∫a dω"}},
        // The camera, the segment table, the layers' settings.
        {{{camera + 52, 1}}, {"section CAMR", "reserved is 1"}},
        {{{camera + 48, 0}}, {"section CAMR", "yfov 0 rad"}},
        {{{camera + 12, bits(2.0f)}}, {"section CAMR", "axis 0", "unit vector"}},
        {{{segs + 28, 7}}, {"segment 0", "reserved is 7"}},
        {{{layers + 24, 1}, {layers + 32, 10}}, {"layer 0", "settingsOffset"}},
    };
    for (const Case& c : cases) {
        std::vector<uint8_t> m = manifest;
        for (const auto& [offset, value] : c.words) storeAt<uint32_t>(m, offset, value);
        test::resealManifest(m);
        expectFailure(openWith(m, segment), Tier::Corrupt, manifestPath(), c.message);
    }
    // A spot whose peak density is its cones' opens.
    std::vector<uint8_t> m = manifest;
    storeAt<uint32_t>(m, keys + 24, 1);
    storeAt<uint32_t>(m, keys + 32, bits(0.3f));
    storeAt<uint32_t>(m, keys + 36, bits(0.6f));
    storeAt<uint32_t>(m, keys + 40, bits(static_cast<float>(1.0 / spotSolidAngleSr(0.3f, 0.6f))));
    test::resealManifest(m);
    EXPECT_EQ(openWith(m, segment).tier, Tier::Opens) << openWith(m, segment);

    // The segment header's reserved field and padding.
    for (const uint64_t at : {uint64_t{offsetof(SegmentHeader, reserved)}, uint64_t{100}}) {
        std::vector<uint8_t> s = segment;
        m = manifest;
        s[at] = 1;
        test::resealSegment(s, m, 0);
        expectFailure(openWith(m, s), Tier::Corrupt, segmentPath(),
                      {at == 100 ? "segment header padding" : "reserved"});
    }
}

TEST_F(BadCache, MissingOrForeignSegment) {
    std::filesystem::remove(segmentPath());
    expectFailure(openAndReadAll(path), Tier::Corrupt, segmentPath(), {"segment 0", "missing"});

    std::vector<uint8_t> s = segment;
    std::vector<uint8_t> m = manifest;
    storeAt<uint64_t>(s, offsetof(SegmentHeader, cacheId), 77);
    test::resealSegment(s, m, 0);
    expectFailure(openWith(m, s), Tier::Corrupt, segmentPath(), {"belongs to another cache"});

    s = segment;  // a valid segment, but not the one the manifest recorded
    storeAt<uint64_t>(s, s.size() - 8, 1);  // the last chunk checksum
    std::vector<uint8_t> unrelated = manifest;
    test::resealSegment(s, unrelated, 0);  // segment self-consistent, manifest left as it was
    expectFailure(openWith(manifest, s), Tier::Corrupt, segmentPath(), {"segment replaced"});
}

}  // namespace
}  // namespace relume::cache
