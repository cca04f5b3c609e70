// CacheReader: opens a cache directory read-only, validates all its metadata
// and segment indexes, and memory-maps the bulk so the player can stream the
// chunks of one tile at a time, for caches larger than RAM.
//
// Opening reads the manifest (mapped) and every segment's header and index
// (mapped, read window by window and released again), never the chunk data,
// so the resident memory after opening is the manifest plus a small table per
// tile run. Chunk checksums are verified lazily, the first time a tile is
// asked for (ReaderOptions::verifyChecksums turns that off for benchmarks).
//
// Files must not be modified in place while a reader has them mapped (the
// writer never does: it writes new files and renames them in, which leaves an
// open mapping on the old file intact). Mapped pages of a tile count in the
// process's resident set until releaseTile(); they are clean file pages the
// kernel can reclaim, so a cache larger than RAM still plays, at disk speed.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "relume/cache_format/errors.h"
#include "relume/cache_format/format.h"
#include "relume/cache_format/parse.h"
#include "relume/cache_format/span.h"

namespace relume::cache {

struct ReaderOptions {
    // Verify every chunk's XXH64 the first time its tile is read (each run
    // once per reader). Off: no checksum is ever computed on chunk data.
    bool verifyChecksums = true;
    // madvise(MADV_SEQUENTIAL) on each segment mapping: the combine reads
    // tiles in file order, so the kernel can read ahead and drop behind.
    bool adviseSequential = true;
    ReaderLimits limits;
};

// The chunks of one tile stored by one layer: a contiguous, page-aligned run
// of chunkCount × 4096 bytes in a mapped segment, chunk i belonging to tree
// treeIndices[i] (ascending). Valid while the CacheReader lives.
struct TileRun {
    const uint32_t* treeIndices = nullptr;  // global tree indices, ascending
    const uint8_t* chunks = nullptr;        // chunkCount × kChunkBytes RGBE bytes
    const uint64_t* chunkChecksums = nullptr;
    uint32_t chunkCount = 0;
    uint32_t layerIndex = 0;
    uint32_t segmentIndex = 0;     // the segment's number (names the file)
    uint32_t segmentPosition = 0;  // its position in the manifest's SEGS table
    uint32_t runIndex = 0;         // in its segment
    uint32_t tileIndex = 0;
    uint64_t firstChunkOffset = 0;  // byte offset of chunk 0 in the segment file

    const uint8_t* chunk(uint32_t i) const { return chunks + uint64_t{i} * kChunkBytes; }
};

// Every run of one tile, in layer order. A tile a layer has not stored yet
// (incomplete build) has no run of that layer.
struct TileView {
    const TileRun* runs = nullptr;
    uint32_t runCount = 0;

    const TileRun* begin() const { return runs; }
    const TileRun* end() const { return runs + runCount; }
    uint64_t chunkCount() const;
};

// Pixel rectangle of a tile, clipped to the image (edge tiles are smaller;
// their chunks still hold 32 × 32 pixels, the outside ones black).
struct TileRect {
    uint32_t x0 = 0, y0 = 0, width = 0, height = 0;
};

// A chunk whose bytes do not match the checksum its segment records.
struct ChunkMismatch {
    std::string file;  // the segment file's path
    uint32_t tileIndex = 0, treeIndex = 0;
    uint64_t offset = 0;  // of the chunk in the file, bytes
    uint64_t expected = 0, found = 0;
};

class CacheReader {
  public:
    // `path`: the cache directory (or its manifest.rlm). Throws NotACacheError,
    // CorruptCacheError (UnsupportedCacheError) or CacheIoError.
    explicit CacheReader(const std::string& path, const ReaderOptions& options = {});
    ~CacheReader();
    CacheReader(CacheReader&&) noexcept;
    CacheReader& operator=(CacheReader&&) noexcept;

    const std::string& directory() const;
    const ManifestView& manifest() const;  // every table, validated
    const InfoRecord& info() const { return *manifest().info; }
    const CameraRecord& camera() const { return *manifest().camera; }
    Span<KeyRecord> keys() const { return manifest().keys; }
    Span<TreeRecord> trees() const { return manifest().trees; }
    Span<LayerRecord> layers() const { return manifest().layers; }
    Span<GBufferSample> gbuffer() const { return manifest().gbuffer; }
    uint32_t generation() const { return manifest().header.generation; }

    uint32_t tileCount() const;
    TileRect tileRect(uint32_t tileIndex) const;

    // Whether layer `layerIndex` has stored tile `tileIndex` (possibly with no
    // chunks); a build is complete when every layer has every tile.
    bool tileDone(uint32_t layerIndex, uint32_t tileIndex) const;
    uint32_t tilesDone(uint32_t layerIndex) const;
    bool isComplete() const;

    // The runs of a tile. With verifyChecksums, the first call for a tile
    // verifies its chunks and throws CorruptCacheError naming the segment,
    // tile, tree and both checksums on a mismatch (later calls do not
    // re-check). Thread-safe: any number of threads may read tiles at once.
    // tileIndex must be below tileCount() (std::out_of_range otherwise).
    TileView tile(uint32_t tileIndex) const;

    // The runs of a tile with their chunks' bytes read into `bytes` (resized
    // to the tile's chunk count × kChunkBytes) and checked against their
    // checksums there, whatever verifyChecksums says; each returned run's
    // `chunks` points into `bytes` (valid while it is neither resized nor
    // freed). For a reader that takes every chunk of a tile once
    // (relume-compact): the file's bytes are copied by the kernel (pread)
    // and hashed and decoded while in cache, where a mapping's first touch
    // of the same pages reads a third as fast (a KVM guest, 2026). Throws
    // CorruptCacheError as tile() does on a mismatch (and marks the runs
    // verified otherwise), CacheIoError where a segment cannot be read (gone,
    // or shorter than when opened). Thread-safe (one `bytes` per thread).
    std::vector<TileRun> readTile(uint32_t tileIndex, std::vector<uint8_t>& bytes) const;

    // Verifies every chunk of the cache, throwing at the first mismatch
    // (verify.h's cache::verify lists them all).
    void verifyAll() const;
    // Every chunk of a tile against its checksum (XXH64, kChecksumSeed),
    // whatever verifyChecksums says: one ChunkMismatch per chunk that fails
    // (tile() throws CorruptCacheError for the first), in run and chunk
    // order; empty when the tile is intact. Marks nothing verified.
    // Thread-safe; tileIndex below tileCount() (std::out_of_range otherwise).
    std::vector<ChunkMismatch> checkTile(uint32_t tileIndex) const;

    // Kernel hints for the pages of one tile: read them ahead, or drop them
    // from this process's resident set once combined (they stay in the page
    // cache). Both are harmless no-ops where unsupported.
    void prefetchTile(uint32_t tileIndex) const;
    void releaseTile(uint32_t tileIndex) const;

    uint64_t segmentFileBytes() const;  // bytes of all segment files
    std::vector<std::string> segmentPaths() const;

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace relume::cache
