#include "relume/cache_format/compact.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include <fmt/format.h>
#include <half.h>
#include <xxhash.h>

#include "checked.h"
#include "io.h"
#include "relume/cache_format/errors.h"
#include "text.h"

namespace relume::cache {

using detail::hex64;

// ---- binary16 ---------------------------------------------------------------

// Imath's conversions (round to nearest even; overflow to infinity; NaN kept
// a NaN), the same bits as core's F16C path for EXR files.
uint16_t halfFromFloat(float value) {
    return half(value).bits();
}

float floatFromHalf(uint16_t bits) {
    half h;
    h.setBits(bits);
    return static_cast<float>(h);
}

void roundToHalf(std::vector<float>& values) {
    for (float& v : values) v = floatFromHalf(halfFromFloat(v));
}

uint64_t compactImagesChecksum(const ManifestView& manifest) {
    return XXH64(manifest.segments.data(), manifest.segments.size() * sizeof(SegmentRecord),
                 kChecksumSeed);
}

// ---- CompactView --------------------------------------------------------------

const float* CompactView::sigma(uint32_t tile) const {
    return reinterpret_cast<const float*>(bytes + tiles[tile].offset);
}
const uint32_t* CompactView::trees(uint32_t tile) const {
    const CompactTileEntry& e = tiles[tile];
    return reinterpret_cast<const uint32_t*>(bytes + e.offset + compactTileTreesOffset(e.rank));
}
const uint16_t* CompactView::u(uint32_t tile) const {
    const CompactTileEntry& e = tiles[tile];
    return reinterpret_cast<const uint16_t*>(bytes + e.offset +
                                             compactTileUOffset(e.rank, e.columns));
}
const uint16_t* CompactView::vt(uint32_t tile) const {
    const CompactTileEntry& e = tiles[tile];
    return reinterpret_cast<const uint16_t*>(bytes + e.offset +
                                             compactTileVOffset(e.rank, e.columns));
}

CompactTileFactors CompactView::decode(uint32_t tile) const {
    const CompactTileEntry& e = tiles[tile];
    CompactTileFactors f;
    f.sigma.assign(sigma(tile), sigma(tile) + e.rank);
    f.trees.assign(trees(tile), trees(tile) + e.columns);
    const uint64_t uCount = uint64_t{kCompactRows} * e.rank, vCount = uint64_t{e.rank} * e.columns;
    f.u.resize(uCount);
    f.vt.resize(vCount);
    const uint16_t* uh = u(tile);
    const uint16_t* vh = vt(tile);
    for (uint64_t i = 0; i < uCount; ++i) f.u[i] = floatFromHalf(uh[i]);
    for (uint64_t i = 0; i < vCount; ++i) f.vt[i] = floatFromHalf(vh[i]);
    return f;
}

// ---- parseCompact -------------------------------------------------------------

namespace {

[[noreturn]] void corrupt(const std::string& file, const std::string& element, uint64_t offset,
                          const std::string& message) {
    throw CorruptCacheError(file, element, offset, message);
}

std::string tileElement(uint32_t tile) {
    return "tile " + std::to_string(tile);
}

void checkZero(const uint8_t* bytes, uint64_t begin, uint64_t end, const std::string& file,
               const std::string& element) {
    for (uint64_t i = begin; i < end; ++i)
        if (bytes[i] != 0)
            corrupt(file, element, i, fmt::format("padding byte is {}, expected 0", bytes[i]));
}

bool finiteNonNegative(float v) {
    return std::isfinite(v) && v >= 0.0f;
}

// The first non-finite half in [p, p + count), or count.
uint64_t firstNonFiniteHalf(const uint16_t* p, uint64_t count) {
    for (uint64_t i = 0; i < count; ++i)
        if ((p[i] & 0x7C00u) == 0x7C00u) return i;
    return count;
}

// The values of a tile block (§10.3), the reader's rules, which the writer
// applies to what it writes too: σ finite and ≥ 0, every half finite.
// `blockAt`: the block's offset in the file, for the message.
void checkTileSigma(const float* sigma, uint32_t rank, const std::string& file,
                    const std::string& element, uint64_t blockAt) {
    for (uint32_t j = 0; j < rank; ++j)
        if (!finiteNonNegative(sigma[j]))
            corrupt(file, element, blockAt + 4 * uint64_t{j},
                    fmt::format("singular value {} is {}, expected finite and ≥ 0", j, sigma[j]));
}

void checkTileHalves(const uint16_t* u, const uint16_t* vt, uint32_t rank, uint32_t columns,
                     const std::string& file, const std::string& element, uint64_t blockAt) {
    const uint64_t uCount = uint64_t{kCompactRows} * rank, vCount = uint64_t{rank} * columns;
    if (uint64_t i = firstNonFiniteHalf(u, uCount); i < uCount)
        corrupt(file, element, blockAt + compactTileUOffset(rank, columns) + 2 * i,
                fmt::format("U[{}] is not finite (binary16 {:#06x})", i, u[i]));
    if (uint64_t i = firstNonFiniteHalf(vt, vCount); i < vCount)
        corrupt(file, element, blockAt + compactTileVOffset(rank, columns) + 2 * i,
                fmt::format("V[{}] is not finite (binary16 {:#06x})", i, vt[i]));
}

// The header's values that depend neither on the file's size nor on its
// cache (§10.1): encoding, maxRank, tolerance, the measured fields, reserved.
void checkHeaderValues(const CompactHeader& h, const std::string& file) {
    const std::string el = "header";
    if (h.encoding != kCompactEncodingHalf)
        corrupt(file, el, offsetof(CompactHeader, encoding),
                fmt::format("encoding is {}, expected {} (binary16 factors)", h.encoding,
                            kCompactEncodingHalf));
    if (h.maxRank > kCompactMaxRank)
        corrupt(file, el, offsetof(CompactHeader, maxRank),
                fmt::format("maxRank is {}, expected at most {}", h.maxRank, kCompactMaxRank));
    if (!(h.tolerance > 0.0f && h.tolerance <= 1.0f))
        corrupt(file, el, offsetof(CompactHeader, tolerance),
                fmt::format("tolerance is {}, expected within (0, 1]", h.tolerance));
    struct Measured {
        float value;
        size_t offset;
        const char* name;
    };
    for (const Measured& m :
         {Measured{h.worstTileResidual, offsetof(CompactHeader, worstTileResidual),
                   "worstTileResidual"},
          Measured{h.overallResidual, offsetof(CompactHeader, overallResidual), "overallResidual"},
          Measured{h.checkWorstRelativeRmse, offsetof(CompactHeader, checkWorstRelativeRmse),
                   "checkWorstRelativeRmse"},
          Measured{h.checkWorstMeanError, offsetof(CompactHeader, checkWorstMeanError),
                   "checkWorstMeanError"}})
        if (!finiteNonNegative(m.value))
            corrupt(file, el, m.offset,
                    fmt::format("{} is {}, expected a finite value ≥ 0", m.name, m.value));
    for (int i = 0; i < 3; ++i)
        if (h.reserved[i] != 0)
            corrupt(file, el, offsetof(CompactHeader, reserved) + 8 * static_cast<size_t>(i),
                    fmt::format("reserved is {}, expected 0", hex64(h.reserved[i])));
}

void checkHeader(const CompactHeader& h, uint64_t size, const std::string& file,
                 const ManifestView& manifest) {
    const std::string el = "header";
    if (h.headerSize != sizeof(CompactHeader))
        corrupt(file, el, offsetof(CompactHeader, headerSize),
                fmt::format("headerSize is {}, expected {}", h.headerSize, sizeof(CompactHeader)));
    if (h.requiredFeatures & ~kCompactKnownRequiredFeatures)
        throw UnsupportedCacheError(
            file, el, offsetof(CompactHeader, requiredFeatures),
            fmt::format("unknown required features {} (written by a newer relume)",
                        hex64(h.requiredFeatures & ~kCompactKnownRequiredFeatures)));
    if (h.fileSize != size)
        corrupt(file, el, offsetof(CompactHeader, fileSize),
                fmt::format("fileSize is {}, but the file has {} bytes", h.fileSize, size));
    if (h.cacheId != manifest.info->cacheId)
        corrupt(file, el, offsetof(CompactHeader, cacheId),
                fmt::format("cacheId is {}, expected {}: it belongs to another cache",
                            hex64(h.cacheId), hex64(manifest.info->cacheId)));
    checkHeaderValues(h, file);
}

}  // namespace

CompactView parseCompact(const uint8_t* bytes, uint64_t size, const std::string& file,
                         const ManifestView& manifest, bool* stale) {
    *stale = false;
    if (size < 8 || std::memcmp(bytes, kCompactMagic, 8) != 0)
        corrupt(file, "header", 0,
                fmt::format("magic is {}, expected {} (not a relume compact part)",
                            hexBytes(bytes, size < 8 ? size : 8), hexBytes(kCompactMagic, 8)));
    if (size < 12) corrupt(file, "header", 8, fmt::format("{} bytes, too short", size));
    uint32_t version;
    std::memcpy(&version, bytes + 8, 4);
    if (version == 0) corrupt(file, "header", 8, "formatVersion is 0 (invalid)");
    if (version > kCompactVersion)
        throw UnsupportedCacheError(file, "header", 8,
                                    fmt::format("formatVersion is {}, this relume reads up to {} "
                                                "(written by a newer relume)",
                                                version, kCompactVersion));
    if (size < sizeof(CompactHeader))
        corrupt(
            file, "header", kNoOffset,
            fmt::format("{} bytes, shorter than the {}-byte header", size, sizeof(CompactHeader)));
    CompactView view;
    view.bytes = bytes;
    std::memcpy(&view.header, bytes, sizeof(CompactHeader));
    const CompactHeader& h = view.header;
    const uint64_t headerSum = XXH64(bytes, offsetof(CompactHeader, headerChecksum), kChecksumSeed);
    if (headerSum != h.headerChecksum)
        corrupt(file, "header", offsetof(CompactHeader, headerChecksum),
                fmt::format("header checksum is {}, expected {}", hex64(h.headerChecksum),
                            hex64(headerSum)));
    checkHeader(h, size, file, manifest);
    const uint64_t images = compactImagesChecksum(manifest);
    if (h.imagesChecksum != images || h.treeCount != manifest.trees.size()) {
        *stale = true;
        return view;
    }
    const uint32_t tileCount = manifest.info->tilesX * manifest.info->tilesY;
    if (h.tileCount != tileCount)
        corrupt(file, "header", offsetof(CompactHeader, tileCount),
                fmt::format("tileCount is {}, expected {}", h.tileCount, tileCount));
    const uint64_t tableBytes = uint64_t{tileCount} * sizeof(CompactTileEntry);
    if (!detail::rangeWithin(sizeof(CompactHeader), tableBytes, size))
        corrupt(file, "tile table", sizeof(CompactHeader),
                fmt::format("{} bytes for {} tiles lie beyond the end of the file ({} bytes)",
                            tableBytes, tileCount, size));
    const uint64_t tableSum = XXH64(bytes + sizeof(CompactHeader), tableBytes, kChecksumSeed);
    if (tableSum != h.tileTableChecksum)
        corrupt(file, "tile table", offsetof(CompactHeader, tileTableChecksum),
                fmt::format("tile table checksum is {}, expected {}", hex64(h.tileTableChecksum),
                            hex64(tableSum)));
    view.tiles = Span<CompactTileEntry>(
        reinterpret_cast<const CompactTileEntry*>(bytes + sizeof(CompactHeader)), tileCount);
    // Blocks follow the table in tile order, each 8-aligned, without gaps but
    // zero padding; the file ends at the last block's aligned end.
    uint64_t expected = alignUp8(sizeof(CompactHeader) + tableBytes);
    checkZero(bytes, sizeof(CompactHeader) + tableBytes, expected, file, "tile table");
    const uint64_t treeCount = manifest.trees.size();
    for (uint32_t t = 0; t < tileCount; ++t) {
        const CompactTileEntry& e = view.tiles[t];
        const std::string el = tileElement(t);
        const uint64_t entryAt = sizeof(CompactHeader) + uint64_t{t} * sizeof(CompactTileEntry);
        if (e.columns > treeCount)
            corrupt(file, el, entryAt + offsetof(CompactTileEntry, columns),
                    fmt::format("{} columns (trees), but the cache has {} trees", e.columns,
                                treeCount));
        if (e.rank > h.maxRank || e.rank > e.columns)
            corrupt(file, el, entryAt,
                    fmt::format("rank is {}, expected at most min(maxRank {}, columns {})", e.rank,
                                h.maxRank, e.columns));
        const uint64_t blockBytes = compactTileBytes(e.rank, e.columns);
        if (e.size != blockBytes)
            corrupt(file, el, entryAt + offsetof(CompactTileEntry, size),
                    fmt::format("size is {}, expected {} for rank {} and {} columns", e.size,
                                blockBytes, e.rank, e.columns));
        if (e.offset != expected)
            corrupt(file, el, entryAt + offsetof(CompactTileEntry, offset),
                    fmt::format("offset is {}, expected {} (blocks are contiguous, 8-aligned)",
                                e.offset, expected));
        if (!detail::rangeWithin(e.offset, e.size, size))
            corrupt(file, el, e.offset,
                    fmt::format("{} bytes at {} lie beyond the end of the file ({} bytes)", e.size,
                                e.offset, size));
        const uint64_t sum = XXH64(bytes + e.offset, e.size, kChecksumSeed);
        if (sum != e.checksum)
            corrupt(file, el, e.offset,
                    fmt::format("checksum is {}, expected {}", hex64(sum), hex64(e.checksum)));
        checkTileSigma(view.sigma(t), e.rank, file, el, e.offset);
        const uint32_t* trees = view.trees(t);
        for (uint32_t i = 0; i < e.columns; ++i) {
            if (trees[i] >= treeCount || (i > 0 && trees[i] <= trees[i - 1]))
                corrupt(file, el, e.offset + compactTileTreesOffset(e.rank) + 4 * uint64_t{i},
                        fmt::format("column {} is tree {}, expected strictly ascending trees "
                                    "below {}",
                                    i, trees[i], treeCount));
        }
        checkZero(bytes, e.offset + 4 * uint64_t{e.rank} + 4 * uint64_t{e.columns},
                  e.offset + compactTileUOffset(e.rank, e.columns), file, el);
        checkTileHalves(view.u(t), view.vt(t), e.rank, e.columns, file, el, e.offset);
        const uint64_t end = alignUp8(e.offset + e.size);
        if (end > size)
            corrupt(file, el, e.offset + e.size,
                    fmt::format("the block's padding to {} lies beyond the end of the file ({} "
                                "bytes)",
                                end, size));
        checkZero(bytes, e.offset + e.size, end, file, el);
        expected = end;
    }
    if (expected != size)
        corrupt(
            file, "tile " + std::to_string(tileCount - 1), expected,
            fmt::format("the last block ends at {}, but the file has {} bytes", expected, size));
    return view;
}

// ---- CompactFile --------------------------------------------------------------

struct CompactFile::Impl {
    std::string path;
    detail::MappedFile map;
    CompactState state = CompactState::Absent;
    CompactView view;
};

CompactFile::CompactFile(const std::string& cacheDirectory, const ManifestView& manifest)
    : impl_(std::make_unique<Impl>()) {
    impl_->path = detail::joinPath(cacheDirectory, kCompactFileName);
    detail::FileDescriptor file = detail::openForReading(impl_->path);
    if (!file.isOpen()) return;  // Absent
    impl_->map = detail::MappedFile(file);
    bool stale = false;
    impl_->view = parseCompact(impl_->map.data(), impl_->map.size(), impl_->path, manifest, &stale);
    impl_->state = stale ? CompactState::Stale : CompactState::Current;
}

CompactFile::~CompactFile() = default;
CompactFile::CompactFile(CompactFile&&) noexcept = default;
CompactFile& CompactFile::operator=(CompactFile&&) noexcept = default;

CompactState CompactFile::state() const {
    return impl_->state;
}
const std::string& CompactFile::path() const {
    return impl_->path;
}
uint64_t CompactFile::fileBytes() const {
    return impl_->map.size();
}
const CompactView& CompactFile::view() const {
    return impl_->view;
}

// ---- CompactWriter ------------------------------------------------------------

namespace {
// The writer's refusal of a value the reader would refuse: one line naming
// the file, the element and the value, without the byte of a file that is
// never committed.
std::string outOfRange(const CorruptCacheError& error) {
    return fmt::format(
        "{}: {}: {}; not written (the compact part would be refused: the cache "
        "plays exactly without one)",
        error.file(), error.element(), error.message());
}
}  // namespace

struct CompactWriter::Impl {
    std::string directory, finalPath, temporaryPath;
    bool sync = true;
    bool finished = false;
    detail::FileDescriptor file;
    CompactHeader header{};
    std::vector<CompactTileEntry> entries;
    uint32_t nextTile = 0;
    uint64_t offset = 0;
    uint64_t treeCount = 0;
};

CompactWriter::CompactWriter(const std::string& cacheDirectory, const ManifestView& manifest,
                             bool syncToDisk)
    : impl_(std::make_unique<Impl>()) {
    Impl& m = *impl_;
    m.directory = cacheDirectory;
    m.finalPath = detail::joinPath(cacheDirectory, kCompactFileName);
    m.temporaryPath = m.finalPath + kTemporarySuffix;
    m.sync = syncToDisk;
    std::memcpy(m.header.magic, kCompactMagic, 8);
    m.header.formatVersion = kCompactVersion;
    m.header.headerSize = sizeof(CompactHeader);
    m.header.cacheId = manifest.info->cacheId;
    m.header.imagesChecksum = compactImagesChecksum(manifest);
    m.header.treeCount = static_cast<uint32_t>(manifest.trees.size());
    m.header.tileCount = manifest.info->tilesX * manifest.info->tilesY;
    m.header.encoding = kCompactEncodingHalf;
    m.treeCount = manifest.trees.size();
    m.entries.resize(m.header.tileCount);
    m.file = detail::createTemporary(m.temporaryPath);
    // Header and table are written by finish(); the blocks start after them.
    m.offset = alignUp8(sizeof(CompactHeader) + m.entries.size() * sizeof(CompactTileEntry));
    const std::vector<uint8_t> zeros(m.offset, 0);
    detail::writeAll(m.file, zeros.data(), zeros.size());
}

CompactWriter::~CompactWriter() {
    if (impl_ && !impl_->finished) {
        try {
            impl_->file = detail::FileDescriptor();
            detail::removeFileIfExists(impl_->temporaryPath);
        } catch (...) {
        }
    }
}

void CompactWriter::writeTile(uint32_t tileIndex, const CompactTileFactors& f) {
    writeEncodedTile(tileIndex, encodeTile(tileIndex, f));
}

EncodedCompactTile CompactWriter::encodeTile(uint32_t tileIndex,
                                             const CompactTileFactors& f) const {
    const Impl& m = *impl_;
    if (tileIndex >= m.entries.size())
        throw std::invalid_argument(
            fmt::format("CompactWriter: tile {} of {}", tileIndex, m.entries.size()));
    const uint64_t r = f.sigma.size(), n = f.trees.size();
    if (r > n || r > kCompactMaxRank || f.u.size() != r * kCompactRows || f.vt.size() != r * n)
        throw std::invalid_argument(fmt::format(
            "CompactWriter: tile {}: rank {}, {} trees, {} U and {} V values do not fit", tileIndex,
            r, n, f.u.size(), f.vt.size()));
    for (uint64_t i = 0; i < n; ++i)
        if (f.trees[i] >= m.treeCount || (i > 0 && f.trees[i] <= f.trees[i - 1]))
            throw std::invalid_argument(
                fmt::format("CompactWriter: tile {}: trees not strictly ascending below {}",
                            tileIndex, m.treeCount));
    EncodedCompactTile e;
    e.rank = static_cast<uint32_t>(r);
    e.columns = static_cast<uint32_t>(n);
    e.size = compactTileBytes(r, n);
    e.bytes.assign(alignUp8(e.size), 0);
    // (A black tile has no σ and no trees: memcpy must not see their null data.)
    if (r > 0) std::memcpy(e.bytes.data(), f.sigma.data(), 4 * r);
    if (n > 0) std::memcpy(e.bytes.data() + compactTileTreesOffset(r), f.trees.data(), 4 * n);
    auto* u = reinterpret_cast<uint16_t*>(e.bytes.data() + compactTileUOffset(r, n));
    for (uint64_t i = 0; i < f.u.size(); ++i) u[i] = halfFromFloat(f.u[i]);
    auto* v = reinterpret_cast<uint16_t*>(e.bytes.data() + compactTileVOffset(r, n));
    for (uint64_t i = 0; i < f.vt.size(); ++i) v[i] = halfFromFloat(f.vt[i]);
    // What is written passes the reader's checks of §10.3, or nothing is (the
    // tile's byte in the file is not known yet, and the message names none).
    try {
        checkTileSigma(reinterpret_cast<const float*>(e.bytes.data()), e.rank, m.finalPath,
                       tileElement(tileIndex), kNoOffset);
        checkTileHalves(u, v, e.rank, e.columns, m.finalPath, tileElement(tileIndex), kNoOffset);
    } catch (const CorruptCacheError& error) {
        throw std::range_error(outOfRange(error));
    }
    e.checksum = XXH64(e.bytes.data(), e.size, kChecksumSeed);
    return e;
}

void CompactWriter::writeEncodedTile(uint32_t tileIndex, const EncodedCompactTile& tile) {
    Impl& m = *impl_;
    if (m.finished) throw std::logic_error("CompactWriter: writeTile after finish");
    if (tileIndex != m.nextTile)
        throw std::invalid_argument(
            fmt::format("CompactWriter: tile {} written, expected tile {}", tileIndex, m.nextTile));
    if (tile.bytes.size() != alignUp8(tile.size) ||
        tile.size != compactTileBytes(tile.rank, tile.columns))
        throw std::invalid_argument(
            fmt::format("CompactWriter: tile {}: not a block of encodeTile", tileIndex));
    CompactTileEntry& e = m.entries[tileIndex];
    e.rank = tile.rank;
    e.columns = tile.columns;
    e.offset = m.offset;
    e.size = tile.size;
    e.checksum = tile.checksum;
    detail::writeAll(m.file, tile.bytes.data(), tile.bytes.size());
    m.offset += tile.bytes.size();
    m.header.maxRank = std::max(m.header.maxRank, e.rank);
    ++m.nextTile;
}

uint64_t CompactWriter::finish(const CompactSummary& s) {
    Impl& m = *impl_;
    if (m.finished) throw std::logic_error("CompactWriter: finish called twice");
    if (m.nextTile != m.entries.size())
        throw std::logic_error(
            fmt::format("CompactWriter: {} of {} tiles written", m.nextTile, m.entries.size()));
    CompactHeader& h = m.header;
    h.maxRank = std::max(h.maxRank, s.maxRank);
    h.tolerance = s.tolerance;
    h.worstTileResidual = s.worstTileResidual;
    h.overallResidual = s.overallResidual;
    h.checkFrames = s.checkFrames;
    h.checkWorstRelativeRmse = s.checkWorstRelativeRmse;
    h.checkWorstMeanError = s.checkWorstMeanError;
    try {
        checkHeaderValues(h, m.finalPath);
    } catch (const CorruptCacheError& error) {
        throw std::range_error(outOfRange(error));
    }
    h.fileSize = m.offset;
    h.tileTableChecksum =
        XXH64(m.entries.data(), m.entries.size() * sizeof(CompactTileEntry), kChecksumSeed);
    h.headerChecksum = XXH64(&h, offsetof(CompactHeader, headerChecksum), kChecksumSeed);
    detail::writeAt(m.file, sizeof(CompactHeader), m.entries.data(),
                    m.entries.size() * sizeof(CompactTileEntry));
    detail::writeAt(m.file, 0, &h, sizeof(CompactHeader));
    if (m.sync) detail::syncFile(m.file);
    m.file.close();
    detail::renameFile(m.temporaryPath, m.finalPath);
    if (m.sync) detail::syncDirectory(m.directory);
    m.finished = true;
    return h.fileSize;
}

// ---- resealCompact --------------------------------------------------------------

void resealCompact(std::vector<uint8_t>& c) {
    if (c.size() < sizeof(CompactHeader)) return;
    CompactHeader h;
    std::memcpy(&h, c.data(), sizeof h);
    const uint64_t tableBytes = uint64_t{h.tileCount} * sizeof(CompactTileEntry);
    if (h.tileCount <= (1u << 26) &&
        detail::rangeWithin(sizeof(CompactHeader), tableBytes, c.size())) {
        for (uint32_t t = 0; t < h.tileCount; ++t) {
            CompactTileEntry e;
            uint8_t* at = c.data() + sizeof(CompactHeader) + uint64_t{t} * sizeof e;
            std::memcpy(&e, at, sizeof e);
            if (!detail::rangeWithin(e.offset, e.size, c.size())) continue;
            e.checksum = XXH64(c.data() + e.offset, e.size, kChecksumSeed);
            std::memcpy(at, &e, sizeof e);
        }
        h.tileTableChecksum = XXH64(c.data() + sizeof(CompactHeader), tableBytes, kChecksumSeed);
    }
    h.headerChecksum = XXH64(&h, offsetof(CompactHeader, headerChecksum), kChecksumSeed);
    std::memcpy(c.data(), &h, sizeof h);
}

}  // namespace relume::cache
