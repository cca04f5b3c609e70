// The validating parsers behind CacheReader, exposed for tools (inspect, the
// fuzz target) that want to check one file in memory. Each check names the
// file, the element and the expected versus the found value; nothing here
// reads a byte it has not first proven to lie within the buffer.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "relume/cache_format/format.h"
#include "relume/cache_format/span.h"

namespace relume::cache {

// Upper bounds a reader accepts, so that a corrupt count cannot make it
// allocate or loop without end. The defaults admit any cache relume builds.
struct ReaderLimits {
    uint32_t maxWidth = 1u << 16;
    uint32_t maxHeight = 1u << 16;
    uint32_t maxSamplesPerPixel = 1024;
    uint64_t maxKeys = uint64_t{1} << 24;
    uint64_t maxTrees = uint64_t{1} << 28;
    uint32_t maxLayers = 1u << 16;
    uint32_t maxSegments = 1u << 20;
    uint32_t maxSections = 256;
    uint64_t maxSettingsBytes = uint64_t{64} << 20;
};

// A validated manifest: views into the bytes it was parsed from (which must
// outlive it, unchanged).
struct ManifestView {
    ManifestHeader header{};
    const InfoRecord* info = nullptr;
    const CameraRecord* camera = nullptr;
    Span<KeyRecord> keys;
    Span<TreeRecord> trees;
    Span<LayerRecord> layers;
    Span<SegmentRecord> segments;
    Span<GBufferSample> gbuffer;
    Span<char> settings;  // UTF-8; each layer names its slice
    // A surface cache's atlas (kFeatureSurfaceAtlas): null and empty for a
    // screen cache. The offsets locate them in the file, for errors.
    const AtlasRecord* atlas = nullptr;
    Span<AtlasTriangleRecord> atlasTriangles;
    uint64_t atlasOffset = 0, atlasTrianglesOffset = 0;
    bool surface() const { return atlas != nullptr; }

    std::string layerSettings(uint32_t layerIndex) const;
};

// Parses and validates a whole manifest file held in `bytes` (`size` bytes,
// 8-byte aligned: the views point into it). `fileName` is used in errors.
// Throws NotACacheError (too short for the magic, wrong magic),
// UnsupportedCacheError (newer version, unknown required feature) or
// CorruptCacheError (everything else).
ManifestView parseManifest(const uint8_t* bytes, uint64_t size, const std::string& fileName,
                           const ReaderLimits& limits = {});

// The solid angle ∫ a(ω) dω, in sr, of a spot's KHR_lights_punctual falloff
// a between the half-angles inner and outer (docs/cache-format.md §4.7): a
// spot's KEYS record has densityPeakPerSr = float(1 / this), which the reader
// checks. The scene library's emissionSolidAngle gives the same value.
double spotSolidAngleSr(float innerConeRad, float outerConeRad);

// Validates a segment's header page. `bytes` holds the first min(fileSize,
// 4096) bytes of a file of `fileSize` bytes. Every failure is a
// CorruptCacheError (UnsupportedCacheError for version and features): the
// manifest said a segment is here.
SegmentHeader parseSegmentHeader(const uint8_t* bytes, uint64_t fileSize,
                                 const std::string& fileName);

// Checks a parsed segment header against the manifest's record of it.
void checkSegmentMatchesManifest(const SegmentHeader& header, const SegmentRecord& record,
                                 const InfoRecord& info, const std::string& fileName);

// What a segment's runs may contain: tiles below tileCount, trees of its layer.
struct SegmentRules {
    uint32_t tileCount = 0;
    uint32_t firstTree = 0;
    uint32_t treeCount = 0;
};

// Validates a segment index (`index` = the header's indexSize bytes, 8-byte
// aligned) and returns its run table. Verifies the index checksum first, then
// that runs are contiguous and in order (no overlap, no gap), name tiles
// below tileCount, hold at most treeCount chunks, list strictly ascending
// trees of the layer, and that no tile appears twice in one layer:
// `tileLayerMarks` (tileCount entries, shared by all the segments of a cache,
// which come in non-decreasing layer order; may be null) holds for each tile
// 1 + the last layer found to store it, and is updated. `releaseWindow(offsetInIndex, size)`, when
// given, is called after each window of at most 1 MiB has been read, so a mapped index need not
// stay resident.
std::vector<RunEntry> parseSegmentIndex(
    const SegmentHeader& header, const uint8_t* index, const SegmentRules& rules,
    std::vector<uint32_t>* tileLayerMarks, const std::string& fileName,
    const std::function<void(uint64_t, uint64_t)>& releaseWindow = {});

// The name of a section type ("TREE": the fourCC text, or hex when unprintable).
std::string sectionName(uint32_t type);

// Hex text "89 52 4c 4d" of the first `count` bytes.
std::string hexBytes(const uint8_t* bytes, size_t count);

}  // namespace relume::cache
