#include "relume/cache_format/parse.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

#include <xxhash.h>

#include "checked.h"
#include "relume/cache_format/errors.h"

namespace relume::cache {

using detail::checkedAdd;
using detail::checkedMul;
using detail::rangeWithin;

namespace {

constexpr uint64_t kWindowBytes = uint64_t{1} << 20;

std::string hex64(uint64_t v) {
    char text[24];
    std::snprintf(text, sizeof text, "0x%016llx", static_cast<unsigned long long>(v));
    return text;
}

std::string num(uint64_t v) {
    return std::to_string(v);
}

[[noreturn]] void corrupt(const std::string& file, const std::string& element, uint64_t offset,
                          const std::string& message) {
    throw CorruptCacheError(file, element, offset, message);
}

void expectEqual(uint64_t expected, uint64_t found, const std::string& file,
                 const std::string& element, uint64_t offset, const std::string& what) {
    if (expected != found) {
        corrupt(file, element, offset,
                what + ": expected " + num(expected) + ", found " + num(found));
    }
}

void expectChecksum(uint64_t expected, uint64_t found, const std::string& file,
                    const std::string& element, uint64_t offset) {
    if (expected != found) {
        corrupt(file, element, offset,
                "checksum mismatch: expected " + hex64(expected) + ", found " + hex64(found));
    }
}

template <class T>
T load(const uint8_t* p) {
    T value;
    std::memcpy(&value, p, sizeof value);
    return value;
}

// Version and required features: the part of a header every version keeps
// at the same place (magic at 0, version at 8), checked before the checksum,
// whose algorithm a later version may change.
void checkVersion(uint32_t version, const std::string& file, const char* element) {
    if (version == 0) corrupt(file, element, 8, "format version 0 is not valid");
    if (version > kFormatVersion) {
        throw UnsupportedCacheError(file, element, 8,
                                    "format version " + num(version) +
                                        " was written by a newer relume; this reader supports "
                                        "version " +
                                        num(kFormatVersion));
    }
}

void checkRequiredFeatures(uint64_t required, const std::string& file, const char* element,
                           uint64_t offset) {
    const uint64_t unknown = required & ~kKnownRequiredFeatures;
    if (unknown != 0) {
        throw UnsupportedCacheError(file, element, offset,
                                    "unknown required feature bits " + hex64(unknown) +
                                        " (this reader knows " + hex64(kKnownRequiredFeatures) +
                                        ")");
    }
}

struct KnownSection {
    uint32_t type;
    uint32_t recordSize;
};
constexpr KnownSection kKnownSections[] = {
    {kSectionInfo, sizeof(InfoRecord)},       {kSectionCamera, sizeof(CameraRecord)},
    {kSectionKeys, sizeof(KeyRecord)},        {kSectionTrees, sizeof(TreeRecord)},
    {kSectionLayers, sizeof(LayerRecord)},    {kSectionSegments, sizeof(SegmentRecord)},
    {kSectionGBuffer, sizeof(GBufferSample)}, {kSectionSettings, 1},
};
constexpr size_t kKnownSectionCount = sizeof(kKnownSections) / sizeof(kKnownSections[0]);

struct LocatedSection {
    SectionEntry entry;
    uint64_t size;
    uint32_t tableIndex;
};

void checkZero(const uint8_t* bytes, uint64_t begin, uint64_t end, const std::string& file,
               const std::string& element) {
    for (uint64_t i = begin; i < end; ++i) {
        if (bytes[i] != 0) {
            corrupt(file, element, i, "padding byte is " + num(bytes[i]) + ", expected 0");
        }
    }
}

bool finite3(const float v[3]) {
    return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}

void checkInfo(const InfoRecord& info, const ReaderLimits& limits, const std::string& file,
               uint64_t offset) {
    const std::string element = "section INFO";
    auto limit = [&](uint64_t value, uint64_t max, const char* field, const char* limitName) {
        if (value == 0 || value > max) {
            corrupt(file, element, offset,
                    std::string(field) + " " + num(value) + " is outside 1.." + num(max) +
                        " (ReaderLimits::" + limitName + ")");
        }
    };
    limit(info.width, limits.maxWidth, "width", "maxWidth");
    limit(info.height, limits.maxHeight, "height", "maxHeight");
    limit(info.samplesPerPixel, limits.maxSamplesPerPixel, "samplesPerPixel", "maxSamplesPerPixel");
    expectEqual(kTileSize, info.tileSize, file, element, offset + 28, "tileSize");
    expectEqual(tilesAlong(info.width), info.tilesX, file, element, offset + 32, "tilesX");
    expectEqual(tilesAlong(info.height), info.tilesY, file, element, offset + 36, "tilesY");
    // Tile indices are u32 (limits larger than the defaults could exceed that).
    if (uint64_t{info.tilesX} * info.tilesY > UINT32_MAX) {
        corrupt(file, element, offset + 32, "tilesX × tilesY exceeds 2^32 - 1");
    }
}

}  // namespace

std::string sectionName(uint32_t type) {
    std::string name;
    for (int i = 0; i < 4; ++i) {
        const char c = static_cast<char>((type >> (8 * i)) & 0xff);
        if (c < 'A' || c > 'Z') return hex64(type);
        name += c;
    }
    return name;
}

std::string hexBytes(const uint8_t* bytes, size_t count) {
    std::string text;
    char byte[4];
    for (size_t i = 0; i < count; ++i) {
        std::snprintf(byte, sizeof byte, i ? " %02x" : "%02x", bytes[i]);
        text += byte;
    }
    return text;
}

std::string ManifestView::layerSettings(uint32_t layerIndex) const {
    const LayerRecord& layer = layers[layerIndex];
    return std::string(settings.data() + layer.settingsOffset, layer.settingsSize);
}

ManifestView parseManifest(const uint8_t* bytes, uint64_t size, const std::string& file,
                           const ReaderLimits& limits) {
    if (size < sizeof kManifestMagic) {
        throw NotACacheError(file, "header", 0,
                             "file is " + num(size) + " bytes, too short for the 8-byte magic");
    }
    if (std::memcmp(bytes, kManifestMagic, sizeof kManifestMagic) != 0) {
        throw NotACacheError(file, "header", 0,
                             "magic is " + hexBytes(bytes, 8) + ", expected " +
                                 hexBytes(kManifestMagic, 8) + " (not a relume cache manifest)");
    }
    if (reinterpret_cast<uintptr_t>(bytes) % alignof(uint64_t) != 0) {
        throw std::invalid_argument("parseManifest: bytes must be 8-byte aligned");
    }
    if (size < 12) corrupt(file, "header", size, "truncated: file is " + num(size) + " bytes");
    checkVersion(load<uint32_t>(bytes + 8), file, "header");
    if (size < sizeof(ManifestHeader)) {
        corrupt(file, "header", size,
                "truncated: file is " + num(size) + " bytes, the header alone is " +
                    num(sizeof(ManifestHeader)));
    }
    ManifestView view;
    ManifestHeader& h = view.header;
    std::memcpy(&h, bytes, sizeof h);
    expectChecksum(h.headerChecksum,
                   XXH64(bytes, offsetof(ManifestHeader, headerChecksum), kChecksumSeed), file,
                   "header", offsetof(ManifestHeader, headerChecksum));
    expectEqual(sizeof(ManifestHeader), h.headerSize, file, "header", 12, "headerSize");
    checkRequiredFeatures(h.requiredFeatures, file, "header", 16);
    if (h.fileSize != size) {
        corrupt(file, "header", 32,
                "file is " + num(size) + " bytes, the header says " + num(h.fileSize) +
                    (size < h.fileSize ? " (truncated)" : " (trailing bytes)"));
    }
    if (h.sectionCount > limits.maxSections) {
        corrupt(file, "header", 40,
                "sectionCount " + num(h.sectionCount) + " exceeds " + num(limits.maxSections) +
                    " (ReaderLimits::maxSections)");
    }
    const uint64_t tableBegin = sizeof(ManifestHeader);
    const uint64_t tableSize = uint64_t{h.sectionCount} * sizeof(SectionEntry);
    if (!rangeWithin(tableBegin, tableSize, size)) {
        corrupt(file, "section table", tableBegin,
                "table of " + num(h.sectionCount) + " entries ends at byte " +
                    num(tableBegin + tableSize) + ", past the end of the file (" + num(size) + ")");
    }
    expectChecksum(h.sectionTableChecksum, XXH64(bytes + tableBegin, tableSize, kChecksumSeed),
                   file, "section table", 48);
    const uint64_t tableEnd = tableBegin + tableSize;

    // Locate every section: aligned, within the file, after the table, sized
    // recordSize × recordCount without overflow, checksum correct.
    const LocatedSection* known[kKnownSectionCount] = {};
    std::vector<LocatedSection> sections(h.sectionCount);
    for (uint32_t i = 0; i < h.sectionCount; ++i) {
        const uint64_t entryOffset = tableBegin + uint64_t{i} * sizeof(SectionEntry);
        const auto entry = load<SectionEntry>(bytes + entryOffset);
        const std::string element =
            "section " + sectionName(entry.type) + " (table entry " + num(i) + ")";
        const auto sectionSize = checkedMul(entry.recordSize, entry.recordCount);
        if (!sectionSize) {
            corrupt(file, element, entryOffset + 8,
                    "recordCount " + num(entry.recordCount) + " × recordSize " +
                        num(entry.recordSize) + " overflows 64 bits");
        }
        if (entry.offset % kRecordAlignment != 0) {
            corrupt(file, element, entryOffset + 16,
                    "offset " + num(entry.offset) + " is not a multiple of 8");
        }
        if (entry.offset < tableEnd) {
            corrupt(file, element, entryOffset + 16,
                    "offset " + num(entry.offset) +
                        " lies inside the header or section table "
                        "(which end at byte " +
                        num(tableEnd) + ")");
        }
        if (!rangeWithin(entry.offset, *sectionSize, size)) {
            corrupt(file, element, entryOffset + 16,
                    "section [" + num(entry.offset) + ", +" + num(*sectionSize) +
                        ") runs past the end of the file (" + num(size) + " bytes)");
        }
        for (size_t k = 0; k < kKnownSectionCount; ++k) {
            if (kKnownSections[k].type != entry.type) continue;
            if (known[k]) corrupt(file, element, entryOffset, "section appears twice");
            expectEqual(kKnownSections[k].recordSize, entry.recordSize, file, element,
                        entryOffset + 4, "recordSize");
            known[k] = &sections[i];
        }
        expectChecksum(entry.checksum, XXH64(bytes + entry.offset, *sectionSize, kChecksumSeed),
                       file, element, entry.offset);
        sections[i] = LocatedSection{entry, *sectionSize, i};
    }
    // No two sections overlap; the bytes between them (and after the table)
    // are zero, so that no byte of the file escapes a check.
    std::vector<LocatedSection> byOffset = sections;
    std::sort(byOffset.begin(), byOffset.end(),
              [](const LocatedSection& a, const LocatedSection& b) {
                  return a.entry.offset < b.entry.offset;
              });
    uint64_t previousEnd = tableEnd;
    std::string previousName = "section table";
    for (const LocatedSection& s : byOffset) {
        const std::string name = "section " + sectionName(s.entry.type);
        if (s.entry.offset < previousEnd) {
            corrupt(file, name, s.entry.offset,
                    "overlaps " + previousName + ": starts at byte " + num(s.entry.offset) +
                        ", which ends at byte " + num(previousEnd));
        }
        checkZero(bytes, previousEnd, s.entry.offset, file, "padding before " + name);
        previousEnd = s.entry.offset + s.size;
        previousName = name;
    }
    checkZero(bytes, previousEnd, size, file, "padding after " + previousName);

    for (size_t k = 0; k < kKnownSectionCount; ++k) {
        if (!known[k]) {
            corrupt(file, "section table", tableBegin,
                    "required section " + sectionName(kKnownSections[k].type) + " is missing");
        }
    }
    auto records = [&](size_t k) { return known[k]->entry.recordCount; };
    auto at = [&](size_t k) { return bytes + known[k]->entry.offset; };
    for (size_t k : {size_t{0}, size_t{1}}) {
        expectEqual(1, records(k), file, "section " + sectionName(kKnownSections[k].type),
                    known[k]->entry.offset, "recordCount");
    }

    view.info = reinterpret_cast<const InfoRecord*>(at(0));
    view.camera = reinterpret_cast<const CameraRecord*>(at(1));
    const InfoRecord& info = *view.info;
    checkInfo(info, limits, file, known[0]->entry.offset);

    auto countLimit = [&](size_t k, uint64_t max, const char* limitName) {
        if (records(k) > max) {
            corrupt(file, "section " + sectionName(kKnownSections[k].type), known[k]->entry.offset,
                    "recordCount " + num(records(k)) + " exceeds " + num(max) +
                        " (ReaderLimits::" + limitName + ")");
        }
    };
    countLimit(2, limits.maxKeys, "maxKeys");
    countLimit(3, limits.maxTrees, "maxTrees");
    countLimit(4, limits.maxLayers, "maxLayers");
    countLimit(5, limits.maxSegments, "maxSegments");
    countLimit(7, limits.maxSettingsBytes, "maxSettingsBytes");
    view.keys = Span<KeyRecord>(reinterpret_cast<const KeyRecord*>(at(2)), records(2));
    view.trees = Span<TreeRecord>(reinterpret_cast<const TreeRecord*>(at(3)), records(3));
    view.layers = Span<LayerRecord>(reinterpret_cast<const LayerRecord*>(at(4)), records(4));
    view.segments = Span<SegmentRecord>(reinterpret_cast<const SegmentRecord*>(at(5)), records(5));
    view.gbuffer = Span<GBufferSample>(reinterpret_cast<const GBufferSample*>(at(6)), records(6));
    view.settings = Span<char>(reinterpret_cast<const char*>(at(7)), records(7));

    const auto pixels = checkedMul(info.width, info.height);
    const auto samples = pixels ? checkedMul(*pixels, info.samplesPerPixel) : std::nullopt;
    if (!samples) corrupt(file, "section INFO", known[0]->entry.offset, "sample count overflows");
    expectEqual(*samples, view.gbuffer.size(), file, "section GBUF", known[6]->entry.offset,
                "recordCount (width × height × samplesPerPixel)");

    // Layers tile the key and tree tables in order.
    if (view.layers.empty()) corrupt(file, "section LAYR", known[4]->entry.offset, "no layers");
    uint64_t nextKey = 0, nextTree = 0;
    for (size_t l = 0; l < view.layers.size(); ++l) {
        const LayerRecord& layer = view.layers[l];
        const uint64_t offset = known[4]->entry.offset + l * sizeof(LayerRecord);
        const std::string element = "layer " + num(l);
        expectEqual(nextKey, layer.firstKey, file, element, offset + 8, "firstKey");
        expectEqual(nextTree, layer.firstTree, file, element, offset + 16, "firstTree");
        nextKey += layer.keyCount;
        nextTree += layer.treeCount;
        if (!rangeWithin(layer.settingsOffset, layer.settingsSize, view.settings.size())) {
            corrupt(file, element, offset + 24,
                    "settings [" + num(layer.settingsOffset) + ", +" + num(layer.settingsSize) +
                        ") lie outside the SETTINGS section (" + num(view.settings.size()) +
                        " bytes)");
        }
    }
    expectEqual(view.keys.size(), nextKey, file, "section LAYR", known[4]->entry.offset,
                "keys covered by layers");
    expectEqual(view.trees.size(), nextTree, file, "section LAYR", known[4]->entry.offset,
                "trees covered by layers");

    for (size_t k = 0; k < view.keys.size(); ++k) {
        const KeyRecord& key = view.keys[k];
        const uint64_t offset = known[2]->entry.offset + k * sizeof(KeyRecord);
        if (key.profile > static_cast<uint32_t>(EmissionProfile::Spot)) {
            corrupt(file, "key " + num(k), offset + 24,
                    "emission profile " + num(key.profile) + " is not 0 (point) or 1 (spot)");
        }
        if (!finite3(key.positionWorld) || !finite3(key.directionWorld) ||
            !finite3(key.powerWatts) || !std::isfinite(key.densityPeakPerSr)) {
            corrupt(file, "key " + num(k), offset, "non-finite value");
        }
    }
    // A tree may use keys of its own layer or earlier ones, never later ones.
    size_t layer = 0;
    for (size_t t = 0; t < view.trees.size(); ++t) {
        while (t >= uint64_t{view.layers[layer].firstTree} + view.layers[layer].treeCount) ++layer;
        const TreeRecord& tree = view.trees[t];
        const uint64_t offset = known[3]->entry.offset + t * sizeof(TreeRecord);
        const uint64_t keyEnd = uint64_t{view.layers[layer].firstKey} + view.layers[layer].keyCount;
        if (tree.keyIndex >= keyEnd) {
            corrupt(file, "tree " + num(t), offset,
                    "keyIndex " + num(tree.keyIndex) + " is not below " + num(keyEnd) +
                        " (keys of layer " + num(layer) + " and earlier)");
        }
        if (!std::isfinite(tree.denominator) || tree.denominator < 0.0) {
            corrupt(file, "tree " + num(t), offset + 48, "denominator D is not a finite value ≥ 0");
        }
        if (!finite3(tree.x1World) || !finite3(tree.n1World) || !finite3(tree.rho1)) {
            corrupt(file, "tree " + num(t), offset, "non-finite x1, n1 or rho1");
        }
    }
    uint32_t previousLayer = 0;
    for (size_t s = 0; s < view.segments.size(); ++s) {
        const SegmentRecord& seg = view.segments[s];
        const uint64_t offset = known[5]->entry.offset + s * sizeof(SegmentRecord);
        const std::string element = "segment " + num(s);
        expectEqual(s, seg.segmentIndex, file, element, offset, "segmentIndex");
        if (seg.layerIndex >= view.layers.size() || seg.layerIndex < previousLayer) {
            corrupt(file, element, offset + 4,
                    "layerIndex " + num(seg.layerIndex) + " is not in " + num(previousLayer) +
                        ".." + num(view.layers.size() - 1) + " (segments are in layer order)");
        }
        previousLayer = seg.layerIndex;
        const uint64_t indexSize = segmentIndexSize(seg.runCount, seg.chunkCount);
        const auto data = checkedMul(seg.chunkCount, kChunkBytes);
        const auto end = data ? checkedAdd(kSegmentHeaderBytes + *data, indexSize) : std::nullopt;
        if (indexSize == 0 || !end || *end != seg.fileSize) {
            corrupt(file, element, offset + 8,
                    "fileSize " + num(seg.fileSize) + " does not match " + num(seg.chunkCount) +
                        " chunks and " + num(seg.runCount) + " runs");
        }
    }
    return view;
}

SegmentHeader parseSegmentHeader(const uint8_t* bytes, uint64_t fileSize, const std::string& file) {
    const uint64_t available = std::min<uint64_t>(fileSize, kSegmentHeaderBytes);
    if (available < sizeof kSegmentMagic ||
        std::memcmp(bytes, kSegmentMagic, sizeof kSegmentMagic) != 0) {
        corrupt(
            file, "segment header", 0,
            available < sizeof kSegmentMagic
                ? "file is " + num(fileSize) + " bytes, too short for the magic"
                : "magic is " + hexBytes(bytes, 8) + ", expected " + hexBytes(kSegmentMagic, 8));
    }
    if (available < 12) corrupt(file, "segment header", available, "truncated");
    checkVersion(load<uint32_t>(bytes + 8), file, "segment header");
    if (available < kSegmentHeaderBytes) {
        corrupt(file, "segment header", available,
                "truncated: file is " + num(fileSize) + " bytes, the header page is " +
                    num(kSegmentHeaderBytes));
    }
    expectChecksum(load<uint64_t>(bytes + kSegmentHeaderChecksumOffset),
                   XXH64(bytes, kSegmentHeaderChecksumOffset, kChecksumSeed), file,
                   "segment header", kSegmentHeaderChecksumOffset);
    const auto h = load<SegmentHeader>(bytes);
    expectEqual(kSegmentHeaderBytes, h.headerSize, file, "segment header", 12, "headerSize");
    checkRequiredFeatures(h.requiredFeatures, file, "segment header", 16);
    const uint64_t indexSize = segmentIndexSize(h.runCount, h.chunkCount);
    const auto data = checkedMul(h.chunkCount, kChunkBytes);
    if (indexSize == 0 || !data || *data > fileSize) {
        corrupt(file, "segment header", 40,
                "chunkCount " + num(h.chunkCount) + " × 4096 bytes exceeds the file (" +
                    num(fileSize) + " bytes)");
    }
    expectEqual(kSegmentHeaderBytes + *data, h.indexOffset, file, "segment header", 56,
                "indexOffset (4096 + chunkCount × 4096)");
    expectEqual(indexSize, h.indexSize, file, "segment header", 64,
                "indexSize (for runCount " + num(h.runCount) + " and chunkCount " +
                    num(h.chunkCount) + ")");
    const auto end = checkedAdd(h.indexOffset, h.indexSize);
    if (!end || *end != fileSize) {
        corrupt(file, "segment header", 56,
                "index ends at byte " + (end ? num(*end) : std::string("2^64+")) +
                    ", the file is " + num(fileSize) + " bytes" +
                    (end && *end > fileSize ? " (truncated)" : ""));
    }
    return h;
}

void checkSegmentMatchesManifest(const SegmentHeader& h, const SegmentRecord& record,
                                 const InfoRecord& info, const std::string& file) {
    const std::string element = "segment header";
    if (h.cacheId != info.cacheId) {
        corrupt(file, element, 24,
                "cacheId " + hex64(h.cacheId) + " belongs to another cache (expected " +
                    hex64(info.cacheId) + ")");
    }
    expectEqual(record.segmentIndex, h.segmentIndex, file, element, 32, "segmentIndex");
    expectEqual(record.layerIndex, h.layerIndex, file, element, 36, "layerIndex");
    expectEqual(record.chunkCount, h.chunkCount, file, element, 40, "chunkCount (manifest)");
    expectEqual(record.runCount, h.runCount, file, element, 48, "runCount (manifest)");
    if (record.indexChecksum != h.indexChecksum) {
        corrupt(file, element, 72,
                "indexChecksum " + hex64(h.indexChecksum) + " differs from the manifest's " +
                    hex64(record.indexChecksum) + " (segment replaced?)");
    }
}

std::vector<RunEntry> parseSegmentIndex(const SegmentHeader& h, const uint8_t* index,
                                        const SegmentRules& rules,
                                        std::vector<uint32_t>* tileLayerMarks,
                                        const std::string& file,
                                        const std::function<void(uint64_t, uint64_t)>& release) {
    if (reinterpret_cast<uintptr_t>(index) % alignof(uint64_t) != 0) {
        throw std::invalid_argument("parseSegmentIndex: index must be 8-byte aligned");
    }
    // Pass 1: the checksum, window by window.
    XXH64_state_t* state = XXH64_createState();
    if (!state) throw std::bad_alloc();
    XXH64_reset(state, kChecksumSeed);
    for (uint64_t at = 0; at < h.indexSize; at += kWindowBytes) {
        const uint64_t n = std::min(kWindowBytes, h.indexSize - at);
        XXH64_update(state, index + at, n);
        if (release) release(at, n);
    }
    const uint64_t found = XXH64_digest(state);
    XXH64_freeState(state);
    expectChecksum(h.indexChecksum, found, file, "segment index", h.indexOffset);

    // Pass 2: the run table (kept), then every tree index.
    std::vector<RunEntry> runs(h.runCount);
    if (h.runCount) std::memcpy(runs.data(), index, h.runCount * sizeof(RunEntry));
    if (release) release(0, h.runCount * sizeof(RunEntry));
    uint64_t nextChunk = 0;
    for (uint32_t r = 0; r < h.runCount; ++r) {
        const RunEntry& run = runs[r];
        const uint64_t offset = h.indexOffset + uint64_t{r} * sizeof(RunEntry);
        const std::string element = "run " + num(r) + " (tile " + num(run.tileIndex) + ")";
        if (run.tileIndex >= rules.tileCount) {
            corrupt(file, element, offset,
                    "tileIndex " + num(run.tileIndex) + " is not below the tile count " +
                        num(rules.tileCount));
        }
        if (run.chunkCount > rules.treeCount) {
            corrupt(file, element, offset + 4,
                    "chunkCount " + num(run.chunkCount) + " exceeds the layer's " +
                        num(rules.treeCount) + " trees");
        }
        if (run.firstChunk != nextChunk) {
            corrupt(file, element, offset + 8,
                    "firstChunk " + num(run.firstChunk) + ", expected " + num(nextChunk) +
                        (run.firstChunk < nextChunk ? " (overlaps the previous run)"
                                                    : " (gap after the previous run)"));
        }
        if (run.chunkCount > h.chunkCount - nextChunk) {
            corrupt(file, element, offset + 4,
                    "chunks [" + num(run.firstChunk) + ", +" + num(run.chunkCount) +
                        ") run past the data area's " + num(h.chunkCount) + " chunks");
        }
        nextChunk += run.chunkCount;
        if (tileLayerMarks) {
            uint32_t& mark = (*tileLayerMarks)[run.tileIndex];
            if (mark == h.layerIndex + 1) {
                corrupt(file, element, offset,
                        "tile " + num(run.tileIndex) + " is stored twice in layer " +
                            num(h.layerIndex));
            }
            mark = h.layerIndex + 1;
        }
    }
    expectEqual(h.chunkCount, nextChunk, file, "segment index", h.indexOffset,
                "chunks covered by runs");

    const uint64_t treesAt = uint64_t{h.runCount} * sizeof(RunEntry);
    const uint64_t treeEnd = uint64_t{rules.firstTree} + rules.treeCount;
    uint64_t chunk = 0;
    for (uint32_t r = 0; r < h.runCount; ++r) {
        uint64_t previous = 0;
        for (uint32_t i = 0; i < runs[r].chunkCount; ++i, ++chunk) {
            const uint64_t at = treesAt + 4 * chunk;
            const uint32_t tree = load<uint32_t>(index + at);
            if (tree < rules.firstTree || tree >= treeEnd || (i > 0 && tree <= previous)) {
                corrupt(file, "tile " + num(runs[r].tileIndex) + " chunk " + num(i),
                        h.indexOffset + at,
                        "tree index " + num(tree) + " is not in " + num(rules.firstTree) + ".." +
                            num(treeEnd) + " above the previous " + num(previous) +
                            " (trees of the layer, strictly ascending)");
            }
            previous = tree;
            if (release && (at + 4) % kWindowBytes == 0)
                release(at + 4 - kWindowBytes, kWindowBytes);
        }
    }
    const uint64_t padBegin = treesAt + 4 * h.chunkCount;
    const uint64_t padEnd = treesAt + alignUp8(4 * h.chunkCount);
    for (uint64_t i = padBegin; i < padEnd; ++i) {
        if (index[i] != 0) corrupt(file, "segment index padding", h.indexOffset + i, "not zero");
    }
    if (release) release(0, padEnd);
    return runs;
}

}  // namespace relume::cache
