#include "relume/cache_format/parse.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>

#include <fmt/format.h>
#include <xxhash.h>

#include "checked.h"
#include "relume/cache_format/errors.h"
#include "text.h"

namespace relume::cache {

using detail::checkedAdd;
using detail::checkedMul;
using detail::hex64;
using detail::rangeWithin;

namespace {

constexpr uint64_t kWindowBytes = uint64_t{1} << 20;

[[noreturn]] void corrupt(const std::string& file, const std::string& element, uint64_t offset,
                          const std::string& message) {
    throw CorruptCacheError(file, element, offset, message);
}

void expectEqual(uint64_t expected, uint64_t found, const std::string& file,
                 const std::string& element, uint64_t offset, const std::string& what) {
    if (expected != found) {
        corrupt(file, element, offset,
                fmt::format("{}: expected {}, found {}", what, expected, found));
    }
}

void expectChecksum(uint64_t expected, uint64_t found, const std::string& file,
                    const std::string& element, uint64_t offset) {
    if (expected != found) {
        corrupt(
            file, element, offset,
            fmt::format("checksum mismatch: expected {}, found {}", hex64(expected), hex64(found)));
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
        throw UnsupportedCacheError(
            file, element, 8,
            fmt::format("format version {} was written by a newer relume; this reader supports "
                        "version {}",
                        version, kFormatVersion));
    }
}

void checkRequiredFeatures(uint64_t required, const std::string& file, const char* element,
                           uint64_t offset) {
    const uint64_t unknown = required & ~kKnownRequiredFeatures;
    if (unknown != 0) {
        throw UnsupportedCacheError(file, element, offset,
                                    fmt::format("unknown required feature bits {} (this reader "
                                                "knows {})",
                                                hex64(unknown), hex64(kKnownRequiredFeatures)));
    }
}

void checkZero(const uint8_t* bytes, uint64_t begin, uint64_t end, const std::string& file,
               const std::string& element) {
    for (uint64_t i = begin; i < end; ++i) {
        if (bytes[i] != 0) {
            corrupt(file, element, i, fmt::format("padding byte is {}, expected 0", bytes[i]));
        }
    }
}

bool within3(const float v[3], double bound) {
    for (int c = 0; c < 3; ++c)
        if (!(std::abs(static_cast<double>(v[c])) <= bound)) return false;  // false for NaN
    return true;
}

bool albedo3(const float v[3]) {
    for (int c = 0; c < 3; ++c)
        if (!(v[c] >= 0.0f && v[c] <= 1.0f)) return false;
    return true;
}

bool unit3(const float v[3]) {
    const double x = v[0], y = v[1], z = v[2];
    const double length = std::sqrt(x * x + y * y + z * z);
    return std::abs(length - 1.0) <= kUnitTolerance;
}

bool finite3(const float v[3]) {
    return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}

uint32_t bitsOf(float v) {
    uint32_t u;
    std::memcpy(&u, &v, sizeof u);
    return u;
}

// Every byte +0: what writers store in a field that has no value (a missed
// shot's x1, n1, ρ1 and D; a missed G-buffer sample's fields).
bool zeroBytes(const void* p, size_t n) {
    const auto* b = static_cast<const uint8_t*>(p);
    for (size_t i = 0; i < n; ++i)
        if (b[i] != 0) return false;
    return true;
}

constexpr double kPi = 3.14159265358979323846;

// ---- parseManifest, in three stages ---------------------------------------
//
// 1. locate: the header and the section table are sound; every entry's byte
//    range lies within the file, after the table, and matches its checksum;
//    each known section is found, by its type, exactly once.
// 2. layout: each known section holds whole records of its record size; the
//    sections do not overlap and the bytes between them are zero; record
//    counts are within ReaderLimits and agree between sections (INFO's
//    dimensions, GBUF, the layers over KEYS, TREE and SETT).
// 3. semantics: the values of the records make sense (keys, trees, segments).
//
// Each stage relies only on what the stages before it proved.

// The manifest being parsed.
struct ManifestBytes {
    const uint8_t* bytes;
    uint64_t size;
    const std::string& file;
    const ReaderLimits& limits;
};

// A section table entry whose bytes lie within the file.
struct LocatedSection {
    SectionEntry entry;
    uint64_t size;              // recordSize × recordCount, without overflow
    uint32_t tableIndex;        // its position in the section table
    const KnownSection* known;  // nullptr for a type this reader does not know
};

struct LocatedSections {
    ManifestHeader header{};
    uint64_t tableEnd = 0;
    std::vector<LocatedSection> all;                          // in table order
    std::array<uint32_t, kKnownSectionCount> tableIndexOf{};  // by SectionId

    const LocatedSection& operator[](SectionId id) const {
        return all[tableIndexOf[sectionIndex(id)]];
    }
    uint64_t offset(SectionId id) const { return (*this)[id].entry.offset; }
    uint64_t records(SectionId id) const { return (*this)[id].entry.recordCount; }
};

std::string sectionElement(uint32_t type) {
    return "section " + sectionName(type);
}

std::string sectionElement(SectionId id) {
    return sectionElement(knownSection(id).type);
}

std::string tableEntryElement(const SectionEntry& entry, uint32_t tableIndex) {
    return fmt::format("{} (table entry {})", sectionElement(entry.type), tableIndex);
}

uint64_t tableEntryOffset(uint32_t tableIndex) {
    return sizeof(ManifestHeader) + uint64_t{tableIndex} * sizeof(SectionEntry);
}

const KnownSection* knownSectionOfType(uint32_t type) {
    for (const KnownSection& known : kKnownSections) {
        if (known.type == type) return &known;
    }
    return nullptr;
}

// Stage 1 (locate): magic, version, header, section table, and every
// section's byte range and checksum.
LocatedSections locateSections(const ManifestBytes& m) {
    const uint8_t* bytes = m.bytes;
    const uint64_t size = m.size;
    const std::string& file = m.file;
    if (size < sizeof kManifestMagic) {
        throw NotACacheError(file, "header", 0,
                             fmt::format("file is {} bytes, too short for the 8-byte magic", size));
    }
    if (std::memcmp(bytes, kManifestMagic, sizeof kManifestMagic) != 0) {
        throw NotACacheError(file, "header", 0,
                             fmt::format("magic is {}, expected {} (not a relume cache manifest)",
                                         hexBytes(bytes, 8), hexBytes(kManifestMagic, 8)));
    }
    if (reinterpret_cast<uintptr_t>(bytes) % alignof(uint64_t) != 0) {
        throw std::invalid_argument("parseManifest: bytes must be 8-byte aligned");
    }
    if (size < 12) corrupt(file, "header", size, fmt::format("truncated: file is {} bytes", size));
    checkVersion(load<uint32_t>(bytes + 8), file, "header");
    if (size < sizeof(ManifestHeader)) {
        corrupt(file, "header", size,
                fmt::format("truncated: file is {} bytes, the header alone is {}", size,
                            sizeof(ManifestHeader)));
    }
    LocatedSections located;
    ManifestHeader& h = located.header;
    std::memcpy(&h, bytes, sizeof h);
    expectChecksum(h.headerChecksum,
                   XXH64(bytes, offsetof(ManifestHeader, headerChecksum), kChecksumSeed), file,
                   "header", offsetof(ManifestHeader, headerChecksum));
    expectEqual(sizeof(ManifestHeader), h.headerSize, file, "header", 12, "headerSize");
    checkRequiredFeatures(h.requiredFeatures, file, "header", 16);
    if (h.fileSize != size) {
        corrupt(file, "header", 32,
                fmt::format("file is {} bytes, the header says {} ({})", size, h.fileSize,
                            size < h.fileSize ? "truncated" : "trailing bytes"));
    }
    if (h.sectionCount > m.limits.maxSections) {
        corrupt(file, "header", 40,
                fmt::format("sectionCount {} exceeds {} (ReaderLimits::maxSections)",
                            h.sectionCount, m.limits.maxSections));
    }
    const uint64_t tableBegin = sizeof(ManifestHeader);
    const uint64_t tableSize = uint64_t{h.sectionCount} * sizeof(SectionEntry);
    if (!rangeWithin(tableBegin, tableSize, size)) {
        corrupt(file, "section table", tableBegin,
                fmt::format("table of {} entries ends at byte {}, past the end of the file ({})",
                            h.sectionCount, tableBegin + tableSize, size));
    }
    expectChecksum(h.sectionTableChecksum, XXH64(bytes + tableBegin, tableSize, kChecksumSeed),
                   file, "section table", 48);
    located.tableEnd = tableBegin + tableSize;

    // Each entry: sized recordSize × recordCount without overflow, aligned,
    // after the table, within the file, checksum correct; known types once.
    constexpr uint32_t kNotFound = ~uint32_t{0};
    located.tableIndexOf.fill(kNotFound);
    located.all.reserve(h.sectionCount);
    for (uint32_t i = 0; i < h.sectionCount; ++i) {
        const uint64_t entryOffset = tableEntryOffset(i);
        const auto entry = load<SectionEntry>(bytes + entryOffset);
        const std::string element = tableEntryElement(entry, i);
        const auto sectionSize = checkedMul(entry.recordSize, entry.recordCount);
        if (!sectionSize) {
            corrupt(file, element, entryOffset + 8,
                    fmt::format("recordCount {} × recordSize {} overflows 64 bits",
                                entry.recordCount, entry.recordSize));
        }
        if (entry.offset % kRecordAlignment != 0) {
            corrupt(file, element, entryOffset + 16,
                    fmt::format("offset {} is not a multiple of 8", entry.offset));
        }
        if (entry.offset < located.tableEnd) {
            corrupt(file, element, entryOffset + 16,
                    fmt::format("offset {} lies inside the header or section table (which end "
                                "at byte {})",
                                entry.offset, located.tableEnd));
        }
        if (!rangeWithin(entry.offset, *sectionSize, size)) {
            corrupt(file, element, entryOffset + 16,
                    fmt::format("section [{}, +{}) runs past the end of the file ({} bytes)",
                                entry.offset, *sectionSize, size));
        }
        const KnownSection* known = knownSectionOfType(entry.type);
        if (known) {
            uint32_t& slot = located.tableIndexOf[sectionIndex(known->id)];
            if (slot != kNotFound) corrupt(file, element, entryOffset, "section appears twice");
            slot = i;
        }
        expectChecksum(entry.checksum, XXH64(bytes + entry.offset, *sectionSize, kChecksumSeed),
                       file, element, entry.offset);
        located.all.push_back(LocatedSection{entry, *sectionSize, i, known});
    }
    for (const KnownSection& known : kKnownSections) {
        if (located.tableIndexOf[sectionIndex(known.id)] == kNotFound) {
            corrupt(file, "section table", tableBegin,
                    fmt::format("required section {} is missing", sectionName(known.type)));
        }
    }
    return located;
}

void checkInfo(const InfoRecord& info, const ReaderLimits& limits, const std::string& file,
               uint64_t offset) {
    const std::string element = sectionElement(SectionId::Info);
    auto limit = [&](uint64_t value, uint64_t max, const char* field, const char* limitName) {
        if (value == 0 || value > max) {
            corrupt(file, element, offset,
                    fmt::format("{} {} is outside 1..{} (ReaderLimits::{})", field, value, max,
                                limitName));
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

template <class Record>
Span<Record> recordsOf(const ManifestBytes& m, const LocatedSections& located, SectionId id) {
    return Span<Record>(reinterpret_cast<const Record*>(m.bytes + located.offset(id)),
                        located.records(id));
}

// The surface sections (format.h, kFeatureSurfaceAtlas): present exactly
// when the bit is set, ATLS one record, ATRI one per triangle ATLS counts.
void layOutSurfaceSections(const ManifestBytes& m, const LocatedSections& located,
                           ManifestView& view) {
    const std::string& file = m.file;
    const LocatedSection* atlas = nullptr;
    const LocatedSection* triangles = nullptr;
    for (const LocatedSection& s : located.all) {
        const LocatedSection** slot = s.entry.type == kSectionAtlas            ? &atlas
                                      : s.entry.type == kSectionAtlasTriangles ? &triangles
                                                                               : nullptr;
        if (!slot) continue;
        const std::string element = tableEntryElement(s.entry, s.tableIndex);
        if (*slot) corrupt(file, element, tableEntryOffset(s.tableIndex), "section appears twice");
        const uint32_t size =
            s.entry.type == kSectionAtlas ? sizeof(AtlasRecord) : sizeof(AtlasTriangleRecord);
        expectEqual(size, s.entry.recordSize, file, element, tableEntryOffset(s.tableIndex) + 4,
                    "recordSize");
        *slot = &s;
    }
    const bool surface = (located.header.requiredFeatures & kFeatureSurfaceAtlas) != 0;
    if (!surface) {
        if (atlas || triangles)
            corrupt(file, sectionElement((atlas ? atlas : triangles)->entry.type),
                    (atlas ? atlas : triangles)->entry.offset,
                    "a surface section in a manifest without the surface feature (requiredFeatures "
                    "bit 1)");
        return;
    }
    if (!atlas || !triangles)
        corrupt(file, "section table", located.tableEnd,
                fmt::format("required section {} is missing (a surface cache: requiredFeatures "
                            "bit 1)",
                            sectionName(atlas ? kSectionAtlasTriangles : kSectionAtlas)));
    expectEqual(1, atlas->entry.recordCount, file, sectionElement(kSectionAtlas),
                atlas->entry.offset, "recordCount");
    view.atlas = reinterpret_cast<const AtlasRecord*>(m.bytes + atlas->entry.offset);
    expectEqual(view.atlas->triangleCount, triangles->entry.recordCount, file,
                sectionElement(kSectionAtlasTriangles), triangles->entry.offset,
                "recordCount (ATLS triangleCount)");
    view.atlasTriangles = Span<AtlasTriangleRecord>(
        reinterpret_cast<const AtlasTriangleRecord*>(m.bytes + triangles->entry.offset),
        triangles->entry.recordCount);
    view.atlasOffset = atlas->entry.offset;
    view.atlasTrianglesOffset = triangles->entry.offset;
}

// Stage 2 (layout): record sizes, no overlap and zero padding, record counts
// within limits and consistent across sections. Returns the view.
ManifestView layOutSections(const ManifestBytes& m, const LocatedSections& located) {
    const std::string& file = m.file;
    const ReaderLimits& limits = m.limits;
    for (const LocatedSection& s : located.all) {
        if (!s.known) continue;  // unknown types are skipped, whatever their records
        expectEqual(s.known->recordSize, s.entry.recordSize, file,
                    tableEntryElement(s.entry, s.tableIndex), tableEntryOffset(s.tableIndex) + 4,
                    "recordSize");
    }
    // No two sections overlap; the bytes between them (and after the table)
    // are zero, so that no byte of the file escapes a check.
    std::vector<LocatedSection> byOffset = located.all;
    std::sort(byOffset.begin(), byOffset.end(),
              [](const LocatedSection& a, const LocatedSection& b) {
                  return a.entry.offset < b.entry.offset;
              });
    uint64_t previousEnd = located.tableEnd;
    std::string previousName = "section table";
    for (const LocatedSection& s : byOffset) {
        const std::string name = sectionElement(s.entry.type);
        if (s.entry.offset < previousEnd) {
            corrupt(file, name, s.entry.offset,
                    fmt::format("overlaps {}: starts at byte {}, which ends at byte {}",
                                previousName, s.entry.offset, previousEnd));
        }
        checkZero(m.bytes, previousEnd, s.entry.offset, file, "padding before " + name);
        previousEnd = s.entry.offset + s.size;
        previousName = name;
    }
    checkZero(m.bytes, previousEnd, m.size, file, "padding after " + previousName);

    for (const KnownSection& known : kKnownSections) {
        if (!known.singleRecord) continue;
        expectEqual(1, located.records(known.id), file, sectionElement(known.id),
                    located.offset(known.id), "recordCount");
    }
    ManifestView view;
    view.header = located.header;
    view.info = reinterpret_cast<const InfoRecord*>(m.bytes + located.offset(SectionId::Info));
    view.camera =
        reinterpret_cast<const CameraRecord*>(m.bytes + located.offset(SectionId::Camera));
    const InfoRecord& info = *view.info;
    checkInfo(info, limits, file, located.offset(SectionId::Info));

    struct CountLimit {
        SectionId id;
        uint64_t max;
        const char* limitName;
    };
    const CountLimit countLimits[] = {
        {SectionId::Keys, limits.maxKeys, "maxKeys"},
        {SectionId::Trees, limits.maxTrees, "maxTrees"},
        {SectionId::Layers, limits.maxLayers, "maxLayers"},
        {SectionId::Segments, limits.maxSegments, "maxSegments"},
        {SectionId::Settings, limits.maxSettingsBytes, "maxSettingsBytes"},
    };
    for (const CountLimit& c : countLimits) {
        if (located.records(c.id) > c.max) {
            corrupt(file, sectionElement(c.id), located.offset(c.id),
                    fmt::format("recordCount {} exceeds {} (ReaderLimits::{})",
                                located.records(c.id), c.max, c.limitName));
        }
    }
    view.keys = recordsOf<KeyRecord>(m, located, SectionId::Keys);
    view.trees = recordsOf<TreeRecord>(m, located, SectionId::Trees);
    view.layers = recordsOf<LayerRecord>(m, located, SectionId::Layers);
    view.segments = recordsOf<SegmentRecord>(m, located, SectionId::Segments);
    view.gbuffer = recordsOf<GBufferSample>(m, located, SectionId::GBuffer);
    view.settings = recordsOf<char>(m, located, SectionId::Settings);

    const auto pixels = checkedMul(info.width, info.height);
    const auto samples = pixels ? checkedMul(*pixels, info.samplesPerPixel) : std::nullopt;
    if (!samples) {
        corrupt(file, sectionElement(SectionId::Info), located.offset(SectionId::Info),
                "sample count overflows");
    }
    expectEqual(*samples, view.gbuffer.size(), file, sectionElement(SectionId::GBuffer),
                located.offset(SectionId::GBuffer),
                "recordCount (width × height × samplesPerPixel)");

    // Layers tile the key and tree tables in order, and name settings in SETT.
    const std::string layersElement = sectionElement(SectionId::Layers);
    const uint64_t layersOffset = located.offset(SectionId::Layers);
    if (view.layers.empty()) corrupt(file, layersElement, layersOffset, "no layers");
    uint64_t nextKey = 0, nextTree = 0, nextSettings = 0;
    for (size_t l = 0; l < view.layers.size(); ++l) {
        const LayerRecord& layer = view.layers[l];
        const uint64_t offset = layersOffset + l * sizeof(LayerRecord);
        const std::string element = fmt::format("layer {}", l);
        expectEqual(nextKey, layer.firstKey, file, element, offset + 8, "firstKey");
        expectEqual(nextTree, layer.firstTree, file, element, offset + 16, "firstTree");
        nextKey += layer.keyCount;
        nextTree += layer.treeCount;
        if (!rangeWithin(layer.settingsOffset, layer.settingsSize, view.settings.size())) {
            corrupt(file, element, offset + 24,
                    fmt::format("settings [{}, +{}) lie outside the SETTINGS section ({} bytes)",
                                layer.settingsOffset, layer.settingsSize, view.settings.size()));
        }
        // Writers append each layer's settings to SETT: the ranges tile it in order.
        expectEqual(nextSettings, layer.settingsOffset, file, element, offset + 24,
                    "settingsOffset (each layer's settings follow the previous layer's)");
        nextSettings += layer.settingsSize;
    }
    expectEqual(view.keys.size(), nextKey, file, layersElement, layersOffset,
                "keys covered by layers");
    expectEqual(view.settings.size(), nextSettings, file, layersElement, layersOffset,
                "settings bytes covered by layers");
    expectEqual(view.trees.size(), nextTree, file, layersElement, layersOffset,
                "trees covered by layers");
    layOutSurfaceSections(m, located, view);
    return view;
}

// Whether a key with trees lies in front of the tree's first hit, on the n1
// side of its plane: every other key's term n_k pl_k g_k of D is 0, since
// g_k = V · max(0, n1 · ω_{x1→z_k}) / |x1 − z_k|². In double, as the writer
// computes g; a key in the plane (to 1e-9 of its distance) counts as in front.
bool someKeyInFront(Span<KeyRecord> keys, const TreeRecord& tree) {
    auto inFront = [&tree](const KeyRecord& key) {
        if (key.treesShot == 0) return false;
        double dot = 0.0, distance2 = 0.0;
        for (int c = 0; c < 3; ++c) {
            const double d = double{key.positionWorld[c]} - double{tree.x1World[c]};
            dot += double{tree.n1World[c]} * d;
            distance2 += d * d;
        }
        return dot > -1e-9 * std::sqrt(distance2);
    };
    if (tree.keyIndex < keys.size() && inFront(keys[tree.keyIndex])) return true;  // usually
    for (const KeyRecord& key : keys)
        if (inFront(key)) return true;
    return false;
}

// Stage 3 (semantics): the values of the camera, keys, trees, G-buffer and
// segments. Beyond the ranges of §7, the writer's own invariants (§9): a
// reserved field or flag bit is 0, a field without a value (a miss) is +0,
// and values that depend on others agree with them.
void checkRecordValues(const LocatedSections& located, const ManifestView& view,
                       const std::string& file) {
    // The camera (the player checks it against the scene through the scene
    // hash; without the scene: finite, unit axes, a field of view in (0, π]).
    const CameraRecord& camera = *view.camera;
    const uint64_t cameraOffset = located.offset(SectionId::Camera);
    const std::string cameraElement = sectionElement(SectionId::Camera);
    bool cameraFinite = finite3(camera.eyeWorld) && std::isfinite(camera.yfovRad);
    for (const float v : camera.worldFromCamera) cameraFinite = cameraFinite && std::isfinite(v);
    if (!cameraFinite) corrupt(file, cameraElement, cameraOffset, "non-finite value");
    for (int c = 0; c < 3; ++c)
        if (!unit3(camera.worldFromCamera + 3 * c))
            corrupt(file, cameraElement, cameraOffset + 12 + 12 * static_cast<uint64_t>(c),
                    fmt::format("axis {} of worldFromCamera is not a unit vector", c));
    if (!(camera.yfovRad > 0.0f && camera.yfovRad <= static_cast<float>(kPi)))
        corrupt(file, cameraElement, cameraOffset + 48,
                fmt::format("yfov {:g} rad is not within (0, π]", camera.yfovRad));
    if (camera.reserved != 0)
        corrupt(file, cameraElement, cameraOffset + 52,
                fmt::format("reserved is {}, expected 0", camera.reserved));

    const uint64_t keysOffset = located.offset(SectionId::Keys);
    for (size_t k = 0; k < view.keys.size(); ++k) {
        const KeyRecord& key = view.keys[k];
        const uint64_t offset = keysOffset + k * sizeof(KeyRecord);
        const std::string element = fmt::format("key {}", k);
        if (key.profile > static_cast<uint32_t>(EmissionProfile::Spot)) {
            corrupt(file, element, offset + 24,
                    fmt::format("emission profile {} is not 0 (point) or 1 (spot)", key.profile));
        }
        if (!finite3(key.positionWorld) || !finite3(key.directionWorld) ||
            !finite3(key.powerWatts) || !std::isfinite(key.densityPeakPerSr)) {
            corrupt(file, element, offset, "non-finite value");
        }
        if (!within3(key.positionWorld, kMaxCoordinate))
            corrupt(file, element, offset,
                    fmt::format("position ({:g}, {:g}, {:g}) is beyond ±{:g}", key.positionWorld[0],
                                key.positionWorld[1], key.positionWorld[2], kMaxCoordinate));
        for (int c = 0; c < 3; ++c)
            if (!(key.powerWatts[c] >= 0.0f &&
                  static_cast<double>(key.powerWatts[c]) <= kMaxKeyPowerWatts))
                corrupt(file, element, offset + 44,
                        fmt::format("power {:g} W is not within [0, {:g}]", key.powerWatts[c],
                                    kMaxKeyPowerWatts));
        const double peak = key.densityPeakPerSr, isotropic = 1.0 / (4.0 * 3.14159265358979323846);
        const bool spot = key.profile == static_cast<uint32_t>(EmissionProfile::Spot);
        if (spot ? !(peak >= isotropic * (1.0 - 1e-6) && peak <= kMaxDensityPeakPerSr)
                 : !(std::abs(peak - isotropic) <= 1e-6 * isotropic))
            corrupt(file, element, offset + 40,
                    fmt::format(
                        "peak density {:g} /sr is not {}", peak,
                        spot ? fmt::format("within [1/4π, {:g}] for a spot", kMaxDensityPeakPerSr)
                             : std::string("1/4π for a point light")));
        if (spot) {
            if (!unit3(key.directionWorld))
                corrupt(file, element, offset + 12, "the spot axis is not a unit vector");
            if (!(key.innerConeRad >= 0.0f && key.innerConeRad < key.outerConeRad &&
                  key.outerConeRad <= 1.5708f))
                corrupt(
                    file, element, offset + 32,
                    fmt::format("spot cones inner {:g}, outer {:g} rad break 0 <= inner < outer "
                                "<= pi/2",
                                key.innerConeRad, key.outerConeRad));
            // pl_k(ω) = densityPeakPerSr × a(ω) integrates to 1: the peak is a
            // function of the cones, written as float(1 / ∫a dω).
            const double expected = 1.0 / spotSolidAngleSr(key.innerConeRad, key.outerConeRad);
            if (!(std::abs(peak - expected) <= 1e-6 * expected))
                corrupt(file, element, offset + 40,
                        fmt::format("peak density {:g} /sr is not 1/∫a dω = {:g} /sr of its cones "
                                    "(inner {:g}, outer {:g} rad)",
                                    peak, expected, key.innerConeRad, key.outerConeRad));
        } else if ((bitsOf(key.innerConeRad) | bitsOf(key.outerConeRad)) != 0) {
            corrupt(file, element, offset + 32,
                    fmt::format("a point light's cones are +0, found inner {:g}, outer {:g}",
                                key.innerConeRad, key.outerConeRad));
        }
        if (key.flags != 0 || key.reserved != 0)
            corrupt(file, element, offset + 56,
                    fmt::format("flags {:#x} and reserved {:#x} are reserved: both are 0",
                                key.flags, key.reserved));
    }
    // A tree may use keys of its own layer or earlier ones, never later ones
    // (stage 2 proved that the layers tile the trees).
    const uint64_t treesOffset = located.offset(SectionId::Trees);
    size_t layer = 0;
    for (size_t t = 0; t < view.trees.size(); ++t) {
        while (t >= uint64_t{view.layers[layer].firstTree} + view.layers[layer].treeCount) ++layer;
        const TreeRecord& tree = view.trees[t];
        const uint64_t offset = treesOffset + t * sizeof(TreeRecord);
        const auto element = [t] { return fmt::format("tree {}", t); };
        const uint64_t keyEnd = uint64_t{view.layers[layer].firstKey} + view.layers[layer].keyCount;
        if (tree.keyIndex >= keyEnd) {
            corrupt(file, element(), offset,
                    fmt::format("keyIndex {} is not below {} (keys of layer {} and earlier)",
                                tree.keyIndex, keyEnd, layer));
        }
        if (tree.flags & ~kTreeFlagMissed)
            corrupt(file, element(), offset + 4,
                    fmt::format("flags {:#x} set reserved bits (bit 0, missed, is the only one; "
                                "the others are 0)",
                                tree.flags));
        // −0 too: D is a sum of terms ≥ 0, and a D of zero is written +0.
        if (!std::isfinite(tree.denominator) || tree.denominator < 0.0 ||
            std::signbit(tree.denominator)) {
            corrupt(file, element(), offset + 48,
                    fmt::format("denominator D {:g} is not a finite value ≥ 0 (zero is +0)",
                                tree.denominator));
        }
        if (!finite3(tree.x1World) || !finite3(tree.n1World) || !finite3(tree.rho1)) {
            corrupt(file, element(), offset, "non-finite x1, n1 or rho1");
        }
        if (!(tree.flags & kTreeFlagMissed)) {
            if (!within3(tree.x1World, kMaxCoordinate))
                corrupt(file, element(), offset + 8,
                        fmt::format("x1 is beyond ±{:g}", kMaxCoordinate));
            if (!unit3(tree.n1World))
                corrupt(file, element(), offset + 20, "n1 is not a unit vector");
            if (!albedo3(tree.rho1))
                corrupt(file, element(), offset + 32, "rho1 is not within [0, 1]");
        }
        if (tree.reserved != 0 || tree.reserved2 != 0)
            corrupt(file, element(), offset + 44,
                    fmt::format("reserved {:#x} and reserved2 {:#x} are reserved: both are 0",
                                tree.reserved, tree.reserved2));
        if (tree.flags & kTreeFlagMissed) {
            constexpr size_t kValueBytes =
                offsetof(TreeRecord, reserved) - offsetof(TreeRecord, x1World);
            if (!zeroBytes(&tree.x1World, kValueBytes) || tree.denominator != 0.0)
                corrupt(file, element(), offset + 8,
                        "the shot missed the scene, yet its x1, n1, rho1 or D is not +0 (a "
                        "missed shot has none of them)");
        } else if (tree.denominator > 0.0 && !someKeyInFront(view.keys, tree)) {
            corrupt(file, element(), offset + 48,
                    fmt::format("D is {:g}, yet no key lies in front of x1 ({:g}, {:g}, {:g}) "
                                "along n1 ({:g}, {:g}, {:g}): every term of D is 0 there",
                                tree.denominator, tree.x1World[0], tree.x1World[1], tree.x1World[2],
                                tree.n1World[0], tree.n1World[1], tree.n1World[2]));
        }
    }
    // n_k counts every shot of key k, hits and misses: exactly the trees that name it.
    std::vector<uint64_t> treesOfKey(view.keys.size(), 0);
    for (const TreeRecord& tree : view.trees)
        if (tree.keyIndex < treesOfKey.size()) ++treesOfKey[tree.keyIndex];
    for (size_t k = 0; k < view.keys.size(); ++k)
        if (treesOfKey[k] != view.keys[k].treesShot)
            corrupt(
                file, fmt::format("key {}", k), keysOffset + k * sizeof(KeyRecord) + 28,
                fmt::format("treesShot is {} but {} trees name it (the weights would be biased)",
                            view.keys[k].treesShot, treesOfKey[k]));
    const uint64_t gbufferOffset = located.offset(SectionId::GBuffer);
    double eyeMax = 0.0;
    for (const float e : camera.eyeWorld) eyeMax = std::max(eyeMax, std::abs(double{e}));
    for (size_t i = 0; i < view.gbuffer.size(); ++i) {
        const GBufferSample& g = view.gbuffer[i];
        const uint64_t offset = gbufferOffset + i * sizeof(GBufferSample);
        const auto element = [i] { return fmt::format("G-buffer sample {}", i); };
        if (g.flags & ~kGBufferFlagHit)
            corrupt(file, element(), offset + 36,
                    fmt::format("flags {:#x} set reserved bits (bit 0, hit, is the only one; the "
                                "others are 0)",
                                g.flags));
        if (!(g.flags & kGBufferFlagHit)) {
            if (!zeroBytes(&g, offsetof(GBufferSample, flags)))
                corrupt(file, element(), offset,
                        "the camera ray missed the scene (flags 0), yet its position, normal or "
                        "albedo is not +0 (a miss has none of them)");
            continue;
        }
        if (!within3(g.positionWorld, kMaxCoordinate))
            corrupt(file, element(), offset,
                    fmt::format("position is not finite within ±{:g}", kMaxCoordinate));
        if (!unit3(g.normalWorld))
            corrupt(file, element(), offset + 12, "normal is not a unit vector");
        if (!albedo3(g.albedo))
            corrupt(file, element(), offset + 24, "albedo is not within [0, 1]");
        // A surface cache's texel normals face the side their light is for, not a camera.
        if (view.atlas) continue;
        // The normal faces the camera: n · (p − eye) ≤ 0, up to the float
        // rounding of p = eye + t·dir (a few ulp of |p| and |eye|) and of the
        // writer's own test on dir (1e-6 of |p − eye|, generous).
        double d[3], dot = 0.0;
        for (int c = 0; c < 3; ++c) {
            d[c] = double{g.positionWorld[c]} - double{camera.eyeWorld[c]};
            dot += double{g.normalWorld[c]} * d[c];
        }
        if (!(dot > 0.0)) continue;  // most samples: no rounding to allow for
        double distance2 = 0.0, pMax = 0.0;
        for (int c = 0; c < 3; ++c) {
            distance2 += d[c] * d[c];
            pMax = std::max(pMax, std::abs(double{g.positionWorld[c]}));
        }
        if (dot > 2e-6 * std::sqrt(distance2) + 2.5e-7 * (pMax + eyeMax))
            corrupt(file, element(), offset + 12,
                    fmt::format("normal ({:g}, {:g}, {:g}) faces away from the camera at ({:g}, "
                                "{:g}, {:g}) that saw position ({:g}, {:g}, {:g})",
                                g.normalWorld[0], g.normalWorld[1], g.normalWorld[2],
                                camera.eyeWorld[0], camera.eyeWorld[1], camera.eyeWorld[2],
                                g.positionWorld[0], g.positionWorld[1], g.positionWorld[2]));
    }
    const uint64_t segmentsOffset = located.offset(SectionId::Segments);
    uint32_t previousLayer = 0;
    const bool numbered = (view.header.requiredFeatures & kFeatureSegmentNumbers) != 0;
    std::vector<uint32_t> numbers;
    for (size_t s = 0; s < view.segments.size(); ++s) {
        const SegmentRecord& seg = view.segments[s];
        const uint64_t offset = segmentsOffset + s * sizeof(SegmentRecord);
        const std::string element = fmt::format("segment {}", s);
        if (numbered)
            numbers.push_back(seg.segmentIndex);  // distinct: checked below
        else
            expectEqual(s, seg.segmentIndex, file, element, offset, "segmentIndex");
        if (seg.layerIndex >= view.layers.size() || seg.layerIndex < previousLayer) {
            corrupt(file, element, offset + 4,
                    fmt::format("layerIndex {} is not in {}..{} (segments are in layer order)",
                                seg.layerIndex, previousLayer, view.layers.size() - 1));
        }
        previousLayer = seg.layerIndex;
        if (seg.reserved != 0)
            corrupt(file, element, offset + 28,
                    fmt::format("reserved is {}, expected 0", seg.reserved));
        const uint64_t indexSize = segmentIndexSize(seg.runCount, seg.chunkCount);
        const auto data = checkedMul(seg.chunkCount, kChunkBytes);
        const auto end = data ? checkedAdd(kSegmentHeaderBytes + *data, indexSize) : std::nullopt;
        if (indexSize == 0 || !end || *end != seg.fileSize) {
            corrupt(file, element, offset + 8,
                    fmt::format("fileSize {} does not match {} chunks and {} runs", seg.fileSize,
                                seg.chunkCount, seg.runCount));
        }
    }
    std::sort(numbers.begin(), numbers.end());
    const auto twice = std::adjacent_find(numbers.begin(), numbers.end());
    if (twice != numbers.end())
        corrupt(file, "section SEGS", segmentsOffset,
                fmt::format("segment number {} is listed twice", *twice));
}

// The surface sections' values: flags and reserved fields, a padding and a
// texel size in range, every UV finite within [0, 1], every chart below the count.
void checkAtlasValues(const ManifestView& view, const std::string& file) {
    const AtlasRecord& a = *view.atlas;
    const std::string element = sectionElement(kSectionAtlas);
    const uint64_t offset = view.atlasOffset;
    if (a.flags & ~kAtlasFlagUvsFromFile)
        corrupt(file, element, offset + 12,
                fmt::format("flags {:#x} set reserved bits (bit 0 is the only one)", a.flags));
    if (a.reserved != 0 || a.reserved2 != 0)
        corrupt(file, element, offset + 20, "reserved fields are not 0");
    if (a.chartCount == 0 || a.chartCount > a.triangleCount)
        corrupt(file, element, offset + 4,
                fmt::format("chartCount {} is outside 1..triangleCount ({})", a.chartCount,
                            a.triangleCount));
    if (a.paddingTexels > kMaxAtlasPaddingTexels)
        corrupt(
            file, element, offset + 8,
            fmt::format("paddingTexels {} exceeds {}", a.paddingTexels, kMaxAtlasPaddingTexels));
    if (!(a.texelSizeWorld > 0.0f) || !(double{a.texelSizeWorld} <= kMaxCoordinate))
        corrupt(file, element, offset + 16,
                fmt::format("texelSizeWorld {:g} is not within (0, {:g}] scene units",
                            a.texelSizeWorld, kMaxCoordinate));
    for (size_t i = 0; i < view.atlasTriangles.size(); ++i) {
        const AtlasTriangleRecord& t = view.atlasTriangles[i];
        const uint64_t at = view.atlasTrianglesOffset + i * sizeof(AtlasTriangleRecord);
        for (int v = 0; v < 3; ++v)
            for (int c = 0; c < 2; ++c)
                if (!(t.uv[v][c] >= 0.0f && t.uv[v][c] <= 1.0f))
                    corrupt(file, fmt::format("atlas triangle {}", i),
                            at + 8 * static_cast<uint64_t>(v) + 4 * static_cast<uint64_t>(c),
                            fmt::format("uv[{}][{}] {:g} is not within [0, 1]", v, c, t.uv[v][c]));
        if (t.chart >= a.chartCount)
            corrupt(file, fmt::format("atlas triangle {}", i), at + 24,
                    fmt::format("chart {} is not below chartCount {}", t.chart, a.chartCount));
        if (t.reserved != 0)
            corrupt(file, fmt::format("atlas triangle {}", i), at + 28, "reserved is not 0");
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
    return fmt::format("{:02x}", fmt::join(bytes, bytes + count, " "));
}

double spotSolidAngleSr(float innerConeRad, float outerConeRad) {
    // a(ω) = t², t = (cosθ − cos outer) / width clamped to [0, 1], width =
    // max(0.001, cos inner − cos outer): a flat core above cos outer + width
    // and a quadratic ramp below it (KHR_lights_punctual), integrated in
    // closed form. The same operations, in the same order, as the scene
    // library's emissionSolidAngle (the estimator tests compare the two).
    const double cosOuter = std::cos(static_cast<double>(outerConeRad));
    const double cosInner = std::cos(static_cast<double>(innerConeRad));
    const double width = std::max(0.001, cosInner - cosOuter);
    const double rampTop = std::min(1.0, cosOuter + width);
    const double core = 1.0 - rampTop;
    const double span = rampTop - cosOuter;
    const double ramp = span * span * span / (3.0 * width * width);
    return 2.0 * kPi * (core + ramp);
}

std::string ManifestView::layerSettings(uint32_t layerIndex) const {
    const LayerRecord& layer = layers[layerIndex];
    return std::string(settings.data() + layer.settingsOffset, layer.settingsSize);
}

ManifestView parseManifest(const uint8_t* bytes, uint64_t size, const std::string& file,
                           const ReaderLimits& limits) {
    const ManifestBytes m{bytes, size, file, limits};
    const LocatedSections located = locateSections(m);
    ManifestView view = layOutSections(m, located);
    checkRecordValues(located, view, file);
    if (view.atlas) checkAtlasValues(view, file);
    return view;
}

SegmentHeader parseSegmentHeader(const uint8_t* bytes, uint64_t fileSize, const std::string& file) {
    const uint64_t available = std::min<uint64_t>(fileSize, kSegmentHeaderBytes);
    if (available < sizeof kSegmentMagic ||
        std::memcmp(bytes, kSegmentMagic, sizeof kSegmentMagic) != 0) {
        corrupt(file, "segment header", 0,
                available < sizeof kSegmentMagic
                    ? fmt::format("file is {} bytes, too short for the magic", fileSize)
                    : fmt::format("magic is {}, expected {}", hexBytes(bytes, 8),
                                  hexBytes(kSegmentMagic, 8)));
    }
    if (available < 12) corrupt(file, "segment header", available, "truncated");
    checkVersion(load<uint32_t>(bytes + 8), file, "segment header");
    if (available < kSegmentHeaderBytes) {
        corrupt(file, "segment header", available,
                fmt::format("truncated: file is {} bytes, the header page is {}", fileSize,
                            kSegmentHeaderBytes));
    }
    expectChecksum(load<uint64_t>(bytes + kSegmentHeaderChecksumOffset),
                   XXH64(bytes, kSegmentHeaderChecksumOffset, kChecksumSeed), file,
                   "segment header", kSegmentHeaderChecksumOffset);
    const auto h = load<SegmentHeader>(bytes);
    expectEqual(kSegmentHeaderBytes, h.headerSize, file, "segment header", 12, "headerSize");
    checkRequiredFeatures(h.requiredFeatures, file, "segment header", 16);
    expectEqual(0, h.reserved, file, "segment header", offsetof(SegmentHeader, reserved),
                "reserved");
    checkZero(bytes, sizeof(SegmentHeader), kSegmentHeaderChecksumOffset, file,
              "segment header padding");
    const uint64_t indexSize = segmentIndexSize(h.runCount, h.chunkCount);
    const auto data = checkedMul(h.chunkCount, kChunkBytes);
    if (indexSize == 0 || !data || *data > fileSize) {
        corrupt(file, "segment header", 40,
                fmt::format("chunkCount {} × 4096 bytes exceeds the file ({} bytes)", h.chunkCount,
                            fileSize));
    }
    expectEqual(kSegmentHeaderBytes + *data, h.indexOffset, file, "segment header", 56,
                "indexOffset (4096 + chunkCount × 4096)");
    expectEqual(
        indexSize, h.indexSize, file, "segment header", 64,
        fmt::format("indexSize (for runCount {} and chunkCount {})", h.runCount, h.chunkCount));
    const auto end = checkedAdd(h.indexOffset, h.indexSize);
    if (!end || *end != fileSize) {
        corrupt(file, "segment header", 56,
                fmt::format("index ends at byte {}, the file is {} bytes{}",
                            end ? fmt::format("{}", *end) : std::string("2^64+"), fileSize,
                            end && *end > fileSize ? " (truncated)" : ""));
    }
    return h;
}

void checkSegmentMatchesManifest(const SegmentHeader& h, const SegmentRecord& record,
                                 const InfoRecord& info, const std::string& file) {
    const std::string element = "segment header";
    if (h.cacheId != info.cacheId) {
        corrupt(file, element, 24,
                fmt::format("cacheId {} belongs to another cache (expected {})", hex64(h.cacheId),
                            hex64(info.cacheId)));
    }
    expectEqual(record.segmentIndex, h.segmentIndex, file, element, 32, "segmentIndex");
    expectEqual(record.layerIndex, h.layerIndex, file, element, 36, "layerIndex");
    expectEqual(record.chunkCount, h.chunkCount, file, element, 40, "chunkCount (manifest)");
    expectEqual(record.runCount, h.runCount, file, element, 48, "runCount (manifest)");
    if (record.indexChecksum != h.indexChecksum) {
        corrupt(file, element, 72,
                fmt::format("indexChecksum {} differs from the manifest's {} (segment replaced?)",
                            hex64(h.indexChecksum), hex64(record.indexChecksum)));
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
        const std::string element = fmt::format("run {} (tile {})", r, run.tileIndex);
        if (run.tileIndex >= rules.tileCount) {
            corrupt(file, element, offset,
                    fmt::format("tileIndex {} is not below the tile count {}", run.tileIndex,
                                rules.tileCount));
        }
        if (run.chunkCount > rules.treeCount) {
            corrupt(file, element, offset + 4,
                    fmt::format("chunkCount {} exceeds the layer's {} trees", run.chunkCount,
                                rules.treeCount));
        }
        if (run.firstChunk != nextChunk) {
            corrupt(file, element, offset + 8,
                    fmt::format("firstChunk {}, expected {} ({})", run.firstChunk, nextChunk,
                                run.firstChunk < nextChunk ? "overlaps the previous run"
                                                           : "gap after the previous run"));
        }
        if (run.chunkCount > h.chunkCount - nextChunk) {
            corrupt(file, element, offset + 4,
                    fmt::format("chunks [{}, +{}) run past the data area's {} chunks",
                                run.firstChunk, run.chunkCount, h.chunkCount));
        }
        nextChunk += run.chunkCount;
        if (tileLayerMarks) {
            uint32_t& mark = (*tileLayerMarks)[run.tileIndex];
            if (mark == h.layerIndex + 1) {
                corrupt(file, element, offset,
                        fmt::format("tile {} is stored twice in layer {}", run.tileIndex,
                                    h.layerIndex));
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
                corrupt(file, fmt::format("tile {} chunk {}", runs[r].tileIndex, i),
                        h.indexOffset + at,
                        fmt::format("tree index {} is not in {}..{} above the previous {} (trees "
                                    "of the layer, strictly ascending)",
                                    tree, rules.firstTree, treeEnd, previous));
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
