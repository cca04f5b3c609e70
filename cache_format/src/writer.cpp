#include "relume/cache_format/writer.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <optional>
#include <stdexcept>

#include <fmt/format.h>
#include <unistd.h>
#include <xxhash.h>

#include "io.h"
#include "relume/cache_format/directory.h"
#include "relume/cache_format/errors.h"
#include "relume/cache_format/reader.h"
#include "writer_impl.h"

namespace relume::cache {

using detail::copyOf;
using detail::FileDescriptor;
using detail::invalid;
using detail::kWriteBufferBytes;
using detail::PendingSegment;

namespace {

bool chunkIsBlack(const uint8_t* chunk) {
    for (uint32_t p = 0; p < kPixelsPerTile; ++p) {
        if (chunk[4 * p + 3] != 0) return false;
    }
    return true;
}

void checkTrees(const std::vector<TreeRecord>& trees, uint64_t keyCount) {
    for (size_t t = 0; t < trees.size(); ++t) {
        if (trees[t].keyIndex >= keyCount) {
            invalid("tree " + std::to_string(t) + " of the layer names key " +
                    std::to_string(trees[t].keyIndex) + " of " + std::to_string(keyCount));
        }
        if (!std::isfinite(trees[t].denominator) || trees[t].denominator < 0.0) {
            invalid("tree " + std::to_string(t) + " of the layer has a D that is not finite ≥ 0");
        }
    }
}

}  // namespace

void CacheWriter::Impl::abandonUncommitted() noexcept {
    failed = true;
    discardPending();
    const std::string manifestTemporary =
        detail::joinPath(directory, std::string(kManifestFileName) + kTemporarySuffix);
    ::unlink(manifestTemporary.c_str());
    // Segments past those the manifest on disk lists (generation `generation`
    // lists `committedSegments`), renamed by a commit that did not complete.
    for (size_t i = committedSegments; i < segments.size(); ++i) {
        const std::string path =
            detail::joinPath(directory, detail::segmentFileName(segments[i].segmentIndex));
        ::unlink(path.c_str());
    }
    segments.resize(committedSegments);
}

void CacheWriter::Impl::startSegment() {
    PendingSegment segment;
    uint64_t number = uint64_t{options.segmentNumberFirst} +
                      uint64_t{options.segmentNumberStride} * segments.size();
    // A merged cache's numbers are not positions: a layer appended to it takes
    // the next number that no segment has.
    auto taken = [&](uint64_t candidate) {
        for (const SegmentRecord& r : segments)
            if (r.segmentIndex == candidate) return true;
        return false;
    };
    while (taken(number)) number += options.segmentNumberStride;
    if (number > UINT32_MAX)
        throw CacheIoError(directory, "segment " + std::to_string(segments.size()), kNoOffset,
                           "segment number " + std::to_string(number) + " exceeds 32 bits");
    segment.segmentIndex = static_cast<uint32_t>(number);
    segment.layerIndex = current;
    segment.finalPath = detail::joinPath(directory, detail::segmentFileName(segment.segmentIndex));
    segment.temporaryPath = segment.finalPath + kTemporarySuffix;
    segment.file = detail::createTemporary(segment.temporaryPath);
    segment.buffer.reserve(kWriteBufferBytes + kChunkBytes);
    // The header page is written last, once the index is known.
    segment.buffer.assign(kSegmentHeaderBytes, 0);
    pending = std::move(segment);
}

void CacheWriter::Impl::finishSegment() {
    PendingSegment& s = *pending;
    SegmentHeader h{};
    std::memcpy(h.magic, kSegmentMagic, sizeof h.magic);
    h.formatVersion = kFormatVersion;
    h.headerSize = kSegmentHeaderBytes;
    h.requiredFeatures = 0;
    h.cacheId = info.cacheId;
    h.segmentIndex = s.segmentIndex;
    h.layerIndex = s.layerIndex;
    h.chunkCount = s.chunkCount();
    h.runCount = static_cast<uint32_t>(s.runs.size());
    h.indexOffset = kSegmentHeaderBytes + h.chunkCount * kChunkBytes;
    h.indexSize = segmentIndexSize(h.runCount, h.chunkCount);

    XXH64_state_t* state = XXH64_createState();
    if (!state) throw std::bad_alloc();
    XXH64_reset(state, kChecksumSeed);
    auto indexPart = [&](const void* data, uint64_t size) {
        XXH64_update(state, data, size);
        s.append(data, size);
    };
    indexPart(s.runs.data(), s.runs.size() * sizeof(RunEntry));
    indexPart(s.treeIndices.data(), s.treeIndices.size() * sizeof(uint32_t));
    const uint64_t zero = 0;
    indexPart(&zero, alignUp8(4 * h.chunkCount) - 4 * h.chunkCount);
    indexPart(s.checksums.data(), s.checksums.size() * sizeof(uint64_t));
    h.indexChecksum = XXH64_digest(state);
    XXH64_freeState(state);
    s.flush();

    std::vector<uint8_t> page(kSegmentHeaderBytes, 0);
    std::memcpy(page.data(), &h, sizeof h);
    const uint64_t headerChecksum = XXH64(page.data(), kSegmentHeaderChecksumOffset, kChecksumSeed);
    std::memcpy(page.data() + kSegmentHeaderChecksumOffset, &headerChecksum, 8);
    writeAt(s.file, 0, page.data(), page.size());
    if (options.syncToDisk) syncFile(s.file);
    s.file.close();
    crashPoint("segment-written");
    detail::renameFile(s.temporaryPath, s.finalPath);
    crashPoint("segment-renamed");

    SegmentRecord record{};
    record.segmentIndex = h.segmentIndex;
    record.layerIndex = h.layerIndex;
    record.fileSize = h.indexOffset + h.indexSize;
    record.chunkCount = h.chunkCount;
    record.runCount = h.runCount;
    record.indexChecksum = h.indexChecksum;
    segments.push_back(record);
    pending.reset();
}

void CacheWriter::Impl::writeManifest() {
    // Every known section, in SectionId order (the spec's order): section i
    // of the table and of the file is kKnownSections[i]; a surface cache's
    // ATLS and ATRI after them.
    struct Section {
        uint32_t type, recordSize;
        uint64_t recordCount;
        const void* data;
    };
    std::vector<Section> sections(kKnownSectionCount);
    auto set = [&](SectionId id, uint64_t recordCount, const void* data) {
        const KnownSection& known = knownSection(id);
        sections[sectionIndex(id)] = Section{known.type, known.recordSize, recordCount, data};
    };
    set(SectionId::Info, 1, &info);
    set(SectionId::Camera, 1, &camera);
    set(SectionId::Layers, layers.size(), layers.data());
    set(SectionId::Segments, segments.size(), segments.data());
    set(SectionId::Keys, keys.size(), keys.data());
    set(SectionId::Trees, trees.size(), trees.data());
    set(SectionId::Settings, settings.size(), settings.data());
    set(SectionId::GBuffer, gbuffer.size(), gbuffer.data());
    if (atlas) {
        sections.push_back(Section{kSectionAtlas, sizeof(AtlasRecord), 1, &*atlas});
        sections.push_back(Section{kSectionAtlasTriangles, sizeof(AtlasTriangleRecord),
                                   atlasTriangles.size(), atlasTriangles.data()});
    }
    const auto count = static_cast<uint32_t>(sections.size());
    std::vector<SectionEntry> table(count);
    uint64_t offset = sizeof(ManifestHeader) + count * sizeof(SectionEntry);
    for (uint32_t i = 0; i < count; ++i) {
        offset = alignUp8(offset);
        const uint64_t size = uint64_t{sections[i].recordSize} * sections[i].recordCount;
        table[i] = SectionEntry{sections[i].type, sections[i].recordSize, sections[i].recordCount,
                                offset, XXH64(sections[i].data, size, kChecksumSeed)};
        offset += size;
    }
    ManifestHeader h{};
    std::memcpy(h.magic, kManifestMagic, sizeof h.magic);
    h.formatVersion = kFormatVersion;
    for (size_t i = 0; i < segments.size(); ++i)
        if (segments[i].segmentIndex != i) h.requiredFeatures |= kFeatureSegmentNumbers;
    if (atlas) h.requiredFeatures |= kFeatureSurfaceAtlas;
    h.headerSize = sizeof(ManifestHeader);
    h.fileSize = offset;
    h.sectionCount = count;
    h.generation = generation + 1;
    h.sectionTableChecksum = XXH64(table.data(), count * sizeof(SectionEntry), kChecksumSeed);
    h.headerChecksum = XXH64(&h, offsetof(ManifestHeader, headerChecksum), kChecksumSeed);

    const std::string finalPath = detail::joinPath(directory, kManifestFileName);
    const std::string temporaryPath = finalPath + kTemporarySuffix;
    FileDescriptor file = detail::createTemporary(temporaryPath);
    writeAll(file, &h, sizeof h);
    writeAll(file, table.data(), count * sizeof(SectionEntry));
    uint64_t written = sizeof h + count * sizeof(SectionEntry);
    const uint8_t zeros[kRecordAlignment] = {};
    for (uint32_t i = 0; i < count; ++i) {
        writeAll(file, zeros, table[i].offset - written);
        const uint64_t size = uint64_t{table[i].recordSize} * table[i].recordCount;
        writeAll(file, sections[i].data, size);
        written = table[i].offset + size;
    }
    if (options.syncToDisk) syncFile(file);
    file.close();
    crashPoint("manifest-written");
    detail::renameFile(temporaryPath, finalPath);
    // From here on the manifest on disk lists every segment finished so far.
    ++generation;
    committedSegments = segments.size();
    if (options.syncToDisk) detail::syncDirectory(directory);
    crashPoint("manifest-renamed");
}

WriterLock detail::claimNewDirectory(const std::string& directory, bool* existedOut) {
    const bool existed = detail::pathExists(directory);
    if (existed && !detail::isDirectory(directory)) {
        throw CacheIoError(directory, "", kNoOffset,
                           "exists and is not a directory; a new cache needs a new directory");
    }
    // It may be empty, or hold only the leftovers of a first build that was
    // killed before its first manifest (isInterruptedFirstBuild): those are
    // removed once the lock is held. Anything else is refused.
    auto refuse = [&] {
        throw CacheIoError(directory, "", kNoOffset,
                           "exists and is not empty; a new cache needs a new directory");
    };
    if (existed) {
        // Someone else's files: refused before a lock file is created there.
        for (const auto& entry : std::filesystem::directory_iterator(directory)) {
            if (classifyCacheFile(entry.path().filename().string()).kind == CacheFileKind::Other)
                refuse();
        }
    }
    detail::makeDirectory(directory);
    WriterLock lock = WriterLock::acquire(directory);  // a writer at work: "in use by PID N"
    auto refuseOthers = [&] {
        if (!isInterruptedFirstBuild(directory)) refuse();  // the lock file is there now
    };
    refuseOthers();  // again, now that no other writer can change it
    for (const auto& entry : std::filesystem::directory_iterator(directory)) {
        const std::string name = entry.path().filename().string();
        if (classifyCacheFile(name).kind != CacheFileKind::Lock) {
            detail::removeFileIfExists(entry.path().string());
        }
    }
    *existedOut = existed;
    return lock;
}

CacheWriter::CacheWriter(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
CacheWriter::~CacheWriter() = default;
CacheWriter::CacheWriter(CacheWriter&&) noexcept = default;
CacheWriter& CacheWriter::operator=(CacheWriter&&) noexcept = default;

CacheWriter CacheWriter::create(const std::string& directory, const CacheSetup& setup,
                                std::vector<GBufferSample> gbuffer, LayerSetup firstLayer,
                                const WriterOptions& options) {
    std::vector<LayerSetup> layers;
    layers.push_back(std::move(firstLayer));
    return create(directory, setup, std::move(gbuffer), std::move(layers), options);
}

CacheWriter CacheWriter::create(const std::string& directory, const CacheSetup& setup,
                                std::vector<GBufferSample> gbuffer,
                                std::vector<LayerSetup> layerSetups, const WriterOptions& options) {
    if (layerSetups.empty()) invalid("a cache needs at least one layer");
    if (options.segmentNumberStride == 0) invalid("segmentNumberStride must be positive");
    const LayerSetup& firstLayer = layerSetups.front();
    if (setup.width == 0 || setup.height == 0 || setup.samplesPerPixel == 0) {
        invalid("width, height and samplesPerPixel must be positive");
    }
    const uint64_t samples = uint64_t{setup.width} * setup.height * setup.samplesPerPixel;
    if (gbuffer.size() != samples) {
        invalid("G-buffer has " + std::to_string(gbuffer.size()) + " samples, expected " +
                std::to_string(samples));
    }
    {
        uint64_t keyCount = 0;
        for (const LayerSetup& l : layerSetups) {
            keyCount += l.keys.size();
            checkTrees(l.trees, keyCount);
        }
    }
    bool existed = false;
    WriterLock lock = detail::claimNewDirectory(directory, &existed);

    auto impl = std::make_unique<Impl>();
    Impl& m = *impl;
    m.directory = directory;
    m.lock = std::move(lock);
    m.options = options;
    m.info.sceneHash = setup.sceneHash;
    m.info.width = setup.width;
    m.info.height = setup.height;
    m.info.samplesPerPixel = setup.samplesPerPixel;
    m.info.tileSize = kTileSize;
    m.info.tilesX = tilesAlong(setup.width);
    m.info.tilesY = tilesAlong(setup.height);
    m.camera = setup.camera;
    // Deterministic: the same setup and seed give the same cache, byte for byte.
    const uint64_t idParts[6] = {
        setup.sceneHash, setup.width,
        setup.height,    setup.samplesPerPixel,
        firstLayer.seed, XXH64(&setup.camera, sizeof setup.camera, kChecksumSeed)};
    m.info.cacheId = XXH64(idParts, sizeof idParts, kChecksumSeed);
    if (setup.surface) {
        // A surface cache's id also depends on its atlas (a screen cache's stays as it was).
        const SurfaceAtlasSetup& a = *setup.surface;
        if (a.triangles.size() != a.atlas.triangleCount)
            invalid("the atlas has " + std::to_string(a.triangles.size()) +
                    " triangle records, its ATLS record says " +
                    std::to_string(a.atlas.triangleCount));
        const uint64_t atlasParts[3] = {
            m.info.cacheId, XXH64(&a.atlas, sizeof a.atlas, kChecksumSeed),
            XXH64(a.triangles.data(), a.triangles.size() * sizeof(AtlasTriangleRecord),
                  kChecksumSeed)};
        m.info.cacheId = XXH64(atlasParts, sizeof atlasParts, kChecksumSeed);
        m.atlas = a.atlas;
        m.atlasTriangles = a.triangles;
    }
    m.gbuffer = std::move(gbuffer);
    for (const LayerSetup& l : layerSetups) m.addLayer(l);
    m.chooseLayer();
    m.tileDone.assign(m.tileCount(), 0);
    try {
        m.writing([&] { m.writeManifest(); });
    } catch (const CacheIoError&) {
        m.lock.release();
        if (!existed) ::rmdir(directory.c_str());  // only when empty: ours, created above
        throw;
    }
    return CacheWriter(std::move(impl));
}

CacheWriter CacheWriter::open(const std::string& directory, const WriterOptions& options) {
    ReaderOptions readerOptions;
    readerOptions.verifyChecksums = false;
    readerOptions.adviseSequential = false;
    std::string cacheDirectory = directory;
    if (!detail::isDirectory(directory) ||
        !detail::pathExists(detail::joinPath(directory, kManifestFileName))) {
        // Not a cache directory (its error), or the path of a manifest.
        cacheDirectory = CacheReader(directory, readerOptions).directory();
    }
    // Locked before reading, so that the state read is the one resumed.
    WriterLock lock = WriterLock::acquire(cacheDirectory);
    CacheReader reader(cacheDirectory, readerOptions);
    auto impl = std::make_unique<Impl>();
    Impl& m = *impl;
    m.directory = reader.directory();
    m.lock = std::move(lock);
    m.options = options;
    const ManifestView& view = reader.manifest();
    m.copyManifest(view);
    m.segments = copyOf(view.segments);
    m.generation = view.header.generation;
    m.committedSegments = m.segments.size();
    m.chooseLayer();
    m.tileDone.assign(m.tileCount(), 0);
    for (uint32_t t = 0; t < m.tileCount(); ++t) m.tileDone[t] = reader.tileDone(m.current, t);

    // Leftovers of a crashed or failed writer: its temporary files, and
    // segments the manifest does not list (renamed, but the manifest never
    // replaced). Files that are not relume's are left alone.
    std::vector<uint32_t> listed;
    for (const SegmentRecord& record : m.segments) listed.push_back(record.segmentIndex);
    std::sort(listed.begin(), listed.end());
    for (const auto& entry : std::filesystem::directory_iterator(m.directory)) {
        const CacheFileName file = classifyCacheFile(entry.path().filename().string());
        const bool orphan = file.kind == CacheFileKind::Segment &&
                            !std::binary_search(listed.begin(), listed.end(), file.segmentIndex);
        if (orphan || file.kind == CacheFileKind::ManifestTemporary ||
            file.kind == CacheFileKind::SegmentTemporary ||
            file.kind == CacheFileKind::CompactTemporary) {
            detail::removeFileIfExists(entry.path().string());
        }
    }
    return CacheWriter(std::move(impl));
}

const InfoRecord& CacheWriter::info() const {
    return impl_->info;
}
uint32_t CacheWriter::tileCount() const {
    return impl_->tileCount();
}
uint32_t CacheWriter::layerIndex() const {
    return impl_->current;
}
const LayerRecord& CacheWriter::layer() const {
    return impl_->layers[impl_->current];
}
Span<KeyRecord> CacheWriter::keys() const {
    return {impl_->keys.data(), impl_->keys.size()};
}
Span<TreeRecord> CacheWriter::trees() const {
    return {impl_->trees.data(), impl_->trees.size()};
}

bool CacheWriter::tileDone(uint32_t tileIndex) const {
    return impl_->tileDone.at(tileIndex) != 0;
}

std::vector<uint32_t> CacheWriter::tilesToDo() const {
    std::vector<uint32_t> tiles;
    for (uint32_t t = 0; t < tileCount(); ++t) {
        if (!impl_->tileDone[t]) tiles.push_back(t);
    }
    return tiles;
}

bool CacheWriter::layerComplete() const {
    return tilesToDo().empty();
}

void CacheWriter::beginLayer(LayerSetup setup, const std::vector<double>& denominators) {
    Impl& m = *impl_;
    m.checkUsable();
    if (m.inTile) throw std::logic_error("CacheWriter::beginLayer: a tile is open");
    if (m.current + 1 != m.layers.size())
        throw std::logic_error("CacheWriter::beginLayer: the writer writes layer " +
                               std::to_string(m.current) + ", not the last (a shard)");
    if (!layerComplete()) {
        throw std::logic_error("CacheWriter::beginLayer: layer " + std::to_string(layerIndex()) +
                               " still has " + std::to_string(tilesToDo().size()) +
                               " tiles to do; resume it first");
    }
    if (!denominators.empty() && denominators.size() != m.trees.size()) {
        invalid("beginLayer: " + std::to_string(denominators.size()) + " denominators for " +
                std::to_string(m.trees.size()) + " existing trees");
    }
    for (double d : denominators) {
        if (!std::isfinite(d) || d < 0.0) invalid("beginLayer: a D is not finite ≥ 0");
    }
    checkTrees(setup.trees, m.keys.size() + setup.keys.size());
    if (m.pending) m.writing([&] { m.finishSegment(); });
    for (size_t t = 0; t < denominators.size(); ++t) m.trees[t].denominator = denominators[t];
    m.addLayer(setup);
    m.current = static_cast<uint32_t>(m.layers.size() - 1);
    m.tileDone.assign(m.tileCount(), 0);
}

void CacheWriter::beginTile(uint32_t tileIndex) {
    Impl& m = *impl_;
    m.checkUsable();
    if (m.inTile) throw std::logic_error("CacheWriter::beginTile: tile already open");
    if (tileIndex >= m.tileCount()) {
        invalid("tile " + std::to_string(tileIndex) + " is not below " +
                std::to_string(m.tileCount()));
    }
    if (m.tileDone[tileIndex]) {
        invalid("tile " + std::to_string(tileIndex) + " of layer " + std::to_string(layerIndex()) +
                " is already stored");
    }
    if (m.pending && m.pending->bytesSoFar() >= m.options.maxSegmentBytes) commit();
    if (!m.pending) m.writing([&] { m.startSegment(); });
    m.inTile = true;
    m.currentRun = RunEntry{tileIndex, 0, m.pending->chunkCount()};
    m.previousTree = -1;
}

void CacheWriter::addChunk(uint32_t treeIndex, const uint8_t* chunk) {
    Impl& m = *impl_;
    m.checkUsable();
    if (!m.inTile) throw std::logic_error("CacheWriter::addChunk: no tile open");
    const LayerRecord& layer = m.layers[m.current];
    if (treeIndex < layer.firstTree || treeIndex - layer.firstTree >= layer.treeCount ||
        static_cast<int64_t>(treeIndex) <= m.previousTree) {
        invalid("addChunk: tree " + std::to_string(treeIndex) +
                " is not a tree of the current layer above the previous one");
    }
    m.previousTree = treeIndex;
    if (chunkIsBlack(chunk)) return;
    m.writing([&] { m.pending->append(chunk, kChunkBytes); });
    m.pending->treeIndices.push_back(treeIndex);
    m.pending->checksums.push_back(XXH64(chunk, kChunkBytes, kChecksumSeed));
    ++m.currentRun.chunkCount;
}

void CacheWriter::endTile() {
    Impl& m = *impl_;
    m.checkUsable();
    if (!m.inTile) throw std::logic_error("CacheWriter::endTile: no tile open");
    m.pending->runs.push_back(m.currentRun);
    m.tileDone[m.currentRun.tileIndex] = 1;
    m.inTile = false;
}

void CacheWriter::writeTile(uint32_t tileIndex, const uint32_t* treeIndices, const uint8_t* chunks,
                            size_t count) {
    beginTile(tileIndex);
    for (size_t i = 0; i < count; ++i) addChunk(treeIndices[i], chunks + i * kChunkBytes);
    endTile();
}

void CacheWriter::commit() {
    Impl& m = *impl_;
    m.checkUsable();
    if (m.inTile) throw std::logic_error("CacheWriter::commit: a tile is open");
    m.writing([&] {
        if (m.pending) m.finishSegment();
        m.writeManifest();
    });
}

}  // namespace relume::cache
