#include "relume/cache_format/reader.h"

#include <atomic>
#include <optional>
#include <stdexcept>

#include <xxhash.h>

#include "io.h"
#include "text.h"

namespace relume::cache {

using detail::FileDescriptor;
using detail::hex64;
using detail::MappedFile;

namespace {

// The directory of a cache given as the directory itself or its manifest.
std::string cacheDirectoryOf(const std::string& path) {
    if (detail::isDirectory(path)) return path;
    const std::string suffix = std::string("/") + kManifestFileName;
    if (path == kManifestFileName) return ".";
    if (path.size() > suffix.size() &&
        path.compare(path.size() - suffix.size(), suffix.size(), suffix) == 0) {
        return path.substr(0, path.size() - suffix.size());
    }
    if (!detail::pathExists(path)) {
        throw CacheIoError(path, "", kNoOffset, "no such file or directory");
    }
    throw NotACacheError(path, "", kNoOffset,
                         "not a directory (a relume cache is a directory holding " +
                             std::string(kManifestFileName) + " and segment files)");
}

}  // namespace

uint64_t TileView::chunkCount() const {
    uint64_t n = 0;
    for (const TileRun& run : *this) n += run.chunkCount;
    return n;
}

struct CacheReader::Impl {
    struct Segment {
        std::string path;
        MappedFile map;
        SegmentHeader header{};
        std::pair<uint64_t, uint64_t> identity;  // the mapped file's (device, inode)
    };

    std::string directory;
    ReaderOptions options;
    MappedFile manifestMap;
    ManifestView manifest;
    std::vector<Segment> segments;
    std::vector<TileRun> runs;           // grouped by tile, in layer order within a tile
    std::vector<uint32_t> tileRunBegin;  // runs of tile t: [tileRunBegin[t], tileRunBegin[t+1])
    std::vector<uint32_t> tilesDonePerLayer;
    std::unique_ptr<std::atomic<uint8_t>[]> verified;  // per entry of `runs`

    uint32_t tileCount() const { return manifest.info->tilesX * manifest.info->tilesY; }
    void openSegments();
    void buildTileTable(const std::vector<std::vector<RunEntry>>& segmentRuns);
    // Chunk i of `run` against its checksum: none when they match.
    std::optional<ChunkMismatch> chunkMismatch(const TileRun& run, uint32_t i) const;
    void verifyRun(const TileRun& run) const;
    void adviseTile(uint32_t tileIndex, bool willNeed) const;
};

void CacheReader::Impl::openSegments() {
    const uint32_t tiles = tileCount();
    // Memory here is per tile, never per tile × layer: both counts come from the file.
    std::vector<uint32_t> tileLayerMarks(tiles, 0);
    std::vector<std::vector<RunEntry>> segmentRuns;
    segments.reserve(manifest.segments.size());
    for (const SegmentRecord& record : manifest.segments) {
        Segment segment;
        segment.path = detail::joinPath(directory, detail::segmentFileName(record.segmentIndex));
        FileDescriptor file = detail::openForReading(segment.path);
        if (!file.isOpen()) {
            throw CorruptCacheError(
                segment.path, "segment " + std::to_string(record.segmentIndex), kNoOffset,
                "missing: the manifest lists it (layer " + std::to_string(record.layerIndex) +
                    ", " + std::to_string(record.fileSize) + " bytes)");
        }
        segment.map = MappedFile(file);
        segment.identity = detail::fileIdentityOf(file);
        const uint64_t size = segment.map.size();
        segment.header = parseSegmentHeader(segment.map.data(), size, segment.path);
        checkSegmentMatchesManifest(segment.header, record, *manifest.info, segment.path);
        if (options.adviseSequential) segment.map.adviseSequential();
        const LayerRecord& layer = manifest.layers[record.layerIndex];
        const SegmentRules rules{tiles, layer.firstTree, layer.treeCount};
        const MappedFile& map = segment.map;
        const uint64_t indexOffset = segment.header.indexOffset;
        segmentRuns.push_back(
            parseSegmentIndex(segment.header, map.data() + indexOffset, rules, &tileLayerMarks,
                              segment.path, [&map, indexOffset](uint64_t offset, uint64_t bytes) {
                                  map.adviseDontNeed(indexOffset + offset, bytes);
                              }));
        map.adviseDontNeed(0, kSegmentHeaderBytes);
        segments.push_back(std::move(segment));
    }
    buildTileTable(segmentRuns);
}

void CacheReader::Impl::buildTileTable(const std::vector<std::vector<RunEntry>>& segmentRuns) {
    const uint32_t tiles = tileCount();
    tileRunBegin.assign(uint64_t{tiles} + 1, 0);
    for (const auto& list : segmentRuns) {
        for (const RunEntry& run : list) ++tileRunBegin[run.tileIndex + 1];
    }
    for (uint32_t t = 0; t < tiles; ++t) tileRunBegin[t + 1] += tileRunBegin[t];
    runs.assign(tileRunBegin[tiles], TileRun{});
    std::vector<uint32_t> next(tileRunBegin.begin(), tileRunBegin.end() - 1);
    for (size_t s = 0; s < segments.size(); ++s) {
        const SegmentHeader& h = segments[s].header;
        const uint8_t* base = segments[s].map.data();
        const uint8_t* treeArray = base + h.indexOffset + uint64_t{h.runCount} * sizeof(RunEntry);
        const uint8_t* checksumArray = treeArray + alignUp8(uint64_t{4} * h.chunkCount);
        for (uint32_t r = 0; r < segmentRuns[s].size(); ++r) {
            const RunEntry& entry = segmentRuns[s][r];
            TileRun& run = runs[next[entry.tileIndex]++];
            run.treeIndices = reinterpret_cast<const uint32_t*>(treeArray) + entry.firstChunk;
            run.chunkChecksums =
                reinterpret_cast<const uint64_t*>(checksumArray) + entry.firstChunk;
            run.firstChunkOffset = kSegmentHeaderBytes + entry.firstChunk * kChunkBytes;
            run.chunks = base + run.firstChunkOffset;
            run.chunkCount = entry.chunkCount;
            run.layerIndex = h.layerIndex;
            run.segmentIndex = h.segmentIndex;
            run.segmentPosition = static_cast<uint32_t>(s);
            run.runIndex = r;
            run.tileIndex = entry.tileIndex;
            // A missed shot has no image: a chunk of one is a contradiction the player
            // would silently drop (its weight is 0), so it is corrupt (spec §9).
            for (uint32_t i = 0; i < run.chunkCount; ++i)
                if (manifest.trees[run.treeIndices[i]].flags & kTreeFlagMissed)
                    throw CorruptCacheError(
                        segments[s].path,
                        "tile " + std::to_string(run.tileIndex) + " tree " +
                            std::to_string(run.treeIndices[i]),
                        h.indexOffset + uint64_t{h.runCount} * sizeof(RunEntry) +
                            4 * (entry.firstChunk + i),
                        "the TREE record says the shot missed the scene, yet the tile stores "
                        "an image of it");
        }
    }
    tilesDonePerLayer.assign(manifest.layers.size(), 0);
    for (const TileRun& run : runs) ++tilesDonePerLayer[run.layerIndex];
    verified.reset(new std::atomic<uint8_t>[runs.size()]);
    for (size_t i = 0; i < runs.size(); ++i) verified[i].store(0, std::memory_order_relaxed);
}

std::optional<ChunkMismatch> CacheReader::Impl::chunkMismatch(const TileRun& run,
                                                              uint32_t i) const {
    const uint64_t found = XXH64(run.chunk(i), kChunkBytes, kChecksumSeed);
    if (found == run.chunkChecksums[i]) return std::nullopt;
    return ChunkMismatch{segments[run.segmentPosition].path,
                         run.tileIndex,
                         run.treeIndices[i],
                         run.firstChunkOffset + uint64_t{i} * kChunkBytes,
                         run.chunkChecksums[i],
                         found};
}

void CacheReader::Impl::verifyRun(const TileRun& run) const {
    for (uint32_t i = 0; i < run.chunkCount; ++i) {
        if (const auto bad = chunkMismatch(run, i)) {
            throw CorruptCacheError(bad->file,
                                    "tile " + std::to_string(bad->tileIndex) + " tree " +
                                        std::to_string(bad->treeIndex),
                                    bad->offset,
                                    "chunk checksum mismatch: expected " + hex64(bad->expected) +
                                        ", found " + hex64(bad->found));
        }
    }
}

CacheReader::CacheReader(const std::string& path, const ReaderOptions& options)
    : impl_(std::make_unique<Impl>()) {
    Impl& m = *impl_;
    m.directory = cacheDirectoryOf(path);
    m.options = options;
    const std::string manifestPath = detail::joinPath(m.directory, kManifestFileName);
    FileDescriptor file = detail::openForReading(manifestPath);
    if (!file.isOpen()) {
        throw NotACacheError(manifestPath, "", kNoOffset,
                             "missing: " + m.directory + " is not a relume cache directory");
    }
    m.manifestMap = MappedFile(file);
    m.manifest =
        parseManifest(m.manifestMap.data(), m.manifestMap.size(), manifestPath, options.limits);
    m.openSegments();
}

CacheReader::~CacheReader() = default;
CacheReader::CacheReader(CacheReader&&) noexcept = default;
CacheReader& CacheReader::operator=(CacheReader&&) noexcept = default;

const std::string& CacheReader::directory() const {
    return impl_->directory;
}
const ManifestView& CacheReader::manifest() const {
    return impl_->manifest;
}
uint32_t CacheReader::tileCount() const {
    return impl_->tileCount();
}

TileRect CacheReader::tileRect(uint32_t tileIndex) const {
    const InfoRecord& info = *impl_->manifest.info;
    if (tileIndex >= tileCount()) throw std::out_of_range("tileRect: tile index out of range");
    TileRect rect;
    rect.x0 = tileIndex % info.tilesX * kTileSize;
    rect.y0 = tileIndex / info.tilesX * kTileSize;
    rect.width = std::min(kTileSize, info.width - rect.x0);
    rect.height = std::min(kTileSize, info.height - rect.y0);
    return rect;
}

bool CacheReader::tileDone(uint32_t layerIndex, uint32_t tileIndex) const {
    const Impl& m = *impl_;
    if (tileIndex >= m.tileCount()) throw std::out_of_range("tileDone: tile index out of range");
    for (uint32_t r = m.tileRunBegin[tileIndex]; r < m.tileRunBegin[tileIndex + 1]; ++r) {
        if (m.runs[r].layerIndex == layerIndex) return true;
    }
    return false;
}

uint32_t CacheReader::tilesDone(uint32_t layerIndex) const {
    return impl_->tilesDonePerLayer.at(layerIndex);
}

bool CacheReader::isComplete() const {
    for (uint32_t done : impl_->tilesDonePerLayer) {
        if (done != tileCount()) return false;
    }
    return true;
}

TileView CacheReader::tile(uint32_t tileIndex) const {
    const Impl& m = *impl_;
    if (tileIndex >= m.tileCount()) throw std::out_of_range("tile: tile index out of range");
    const uint32_t begin = m.tileRunBegin[tileIndex];
    const uint32_t end = m.tileRunBegin[tileIndex + 1];
    if (m.options.verifyChecksums) {
        for (uint32_t r = begin; r < end; ++r) {
            if (m.verified[r].load(std::memory_order_acquire)) continue;
            m.verifyRun(m.runs[r]);
            m.verified[r].store(1, std::memory_order_release);
        }
    }
    return TileView{m.runs.data() + begin, end - begin};
}

std::vector<TileRun> CacheReader::readTile(uint32_t tileIndex, std::vector<uint8_t>& bytes) const {
    const Impl& m = *impl_;
    if (tileIndex >= m.tileCount()) throw std::out_of_range("readTile: tile index out of range");
    const uint32_t begin = m.tileRunBegin[tileIndex];
    const uint32_t end = m.tileRunBegin[tileIndex + 1];
    uint64_t total = 0;
    for (uint32_t r = begin; r < end; ++r) total += m.runs[r].chunkCount;
    bytes.resize(total * kChunkBytes);
    std::vector<TileRun> runs(m.runs.begin() + begin, m.runs.begin() + end);
    uint64_t at = 0;
    for (uint32_t r = begin; r < end; ++r) {
        TileRun& run = runs[r - begin];
        const uint64_t size = uint64_t{run.chunkCount} * kChunkBytes;
        if (size > 0) {
            // The segment by its path again (a reader keeps no descriptor per
            // segment: a cache may hold more segments than a process may have
            // files open), and only the very file that is mapped.
            const Impl::Segment& segment = m.segments[run.segmentPosition];
            const FileDescriptor file = detail::openForReading(segment.path);
            if (!file.isOpen() || detail::fileIdentityOf(file) != segment.identity)
                throw CacheIoError(
                    segment.path, "tile " + std::to_string(tileIndex), run.firstChunkOffset,
                    std::string("the segment was ") + (file.isOpen() ? "replaced" : "removed") +
                        " since the cache was opened");
            detail::readAt(file, run.firstChunkOffset, bytes.data() + at, size);
        }
        run.chunks = bytes.data() + at;
        at += size;
        m.verifyRun(run);  // the bytes the caller gets, whatever tile() checked before
        m.verified[r].store(1, std::memory_order_release);
    }
    return runs;
}

void CacheReader::verifyAll() const {
    const Impl& m = *impl_;
    for (size_t r = 0; r < m.runs.size(); ++r) {
        m.verifyRun(m.runs[r]);
        m.verified[r].store(1, std::memory_order_release);
    }
}

std::vector<ChunkMismatch> CacheReader::checkTile(uint32_t tileIndex) const {
    const Impl& m = *impl_;
    if (tileIndex >= m.tileCount()) throw std::out_of_range("checkTile: tile index out of range");
    std::vector<ChunkMismatch> mismatches;
    for (uint32_t r = m.tileRunBegin[tileIndex]; r < m.tileRunBegin[tileIndex + 1]; ++r)
        for (uint32_t i = 0; i < m.runs[r].chunkCount; ++i)
            if (auto error = m.chunkMismatch(m.runs[r], i)) mismatches.push_back(*error);
    return mismatches;
}

void CacheReader::Impl::adviseTile(uint32_t tileIndex, bool willNeed) const {
    if (tileIndex >= tileCount()) return;
    for (uint32_t r = tileRunBegin[tileIndex]; r < tileRunBegin[tileIndex + 1]; ++r) {
        const TileRun& run = runs[r];
        const MappedFile& map = segments[run.segmentPosition].map;
        const uint64_t bytes = uint64_t{run.chunkCount} * kChunkBytes;
        if (willNeed) {
            map.adviseWillNeed(run.firstChunkOffset, bytes);
        } else {
            map.adviseDontNeed(run.firstChunkOffset, bytes);
        }
    }
}

void CacheReader::prefetchTile(uint32_t tileIndex) const {
    impl_->adviseTile(tileIndex, true);
}
void CacheReader::releaseTile(uint32_t tileIndex) const {
    impl_->adviseTile(tileIndex, false);
}

uint64_t CacheReader::segmentFileBytes() const {
    uint64_t n = 0;
    for (const auto& s : impl_->segments) n += s.map.size();
    return n;
}

std::vector<std::string> CacheReader::segmentPaths() const {
    std::vector<std::string> paths;
    for (const auto& s : impl_->segments) paths.push_back(s.path);
    return paths;
}

}  // namespace relume::cache
