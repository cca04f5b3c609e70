// CacheWriter: builds a cache directory tile by tile, streaming chunks to
// disk, and makes each state durable atomically.
//
// Life of a build: create() writes a manifest with the first layer (keys,
// trees, G-buffer, settings) and no tiles; precompute then writes tiles
// (beginTile/addChunk/endTile or writeTile) into a temporary segment file;
// commit() finishes that segment (index, header, fsync, rename) and then
// replaces the manifest (temporary file, fsync, rename, fsync of the
// directory). A crash at any point leaves the last committed state: the
// reader never sees a segment the manifest does not list, nor a half
// manifest. open() reopens a cache to resume its last layer (tileDone /
// tilesToDo say what is left) or, once that is complete, to append a layer
// with beginLayer(): new keys and trees in new segments, the D of existing
// trees replaced in the manifest, earlier segments never touched.
//
// Determinism: the bytes written depend only on the inputs and their order.
// Submit tiles in ascending tile order and let segments roll over by size
// (maxSegmentBytes) rather than committing at time-dependent moments, and the
// same build gives the same bytes whatever the thread count (a resumed build
// has the same tile contents, split into different segments).
//
// Not thread-safe: one thread (precompute's ordered output stage) calls it.
// Caller mistakes (tile out of range, trees out of order) throw
// std::invalid_argument / std::logic_error; the file system failing throws
// CacheIoError. The destructor discards uncommitted tiles; it never commits.
//
// Safety (docs/cache-format.md §8.1): a writer holds the cache's WriterLock
// (directory.h) for its life, so a second writer fails at once. When the file
// system fails a write (disk full), everything not yet committed is removed
// before the CacheIoError propagates, and the writer then refuses further
// calls (std::logic_error); reopen the cache to resume from its last commit.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "relume/cache_format/format.h"
#include "relume/cache_format/merge.h"
#include "relume/cache_format/span.h"

namespace relume::cache {

// A surface cache's atlas (format.h, kFeatureSurfaceAtlas): ATLS and one
// ATRI record per triangle (atlas.triangleCount of them).
struct SurfaceAtlasSetup {
    AtlasRecord atlas{};
    std::vector<AtlasTriangleRecord> triangles;
};

// What the first build fixes for the life of the cache.
struct CacheSetup {
    uint32_t width = 0;
    uint32_t height = 0;
    uint32_t samplesPerPixel = 1;
    CameraRecord camera{};
    uint64_t sceneHash = 0;  // the caller's hash of scene geometry and camera
    // Set: a surface cache, its images the atlas' width × height texels and
    // the G-buffer one record per texel (samplesPerPixel 1).
    std::optional<SurfaceAtlasSetup> surface;
};

// One build: the keys and trees it adds, its seed and settings (JSON text).
struct LayerSetup {
    uint64_t seed = 0;
    std::string settings;
    std::vector<KeyRecord> keys;    // appended to the key table
    std::vector<TreeRecord> trees;  // appended; keyIndex may name this layer's or earlier keys
};

struct WriterOptions {
    // A segment is finished and committed before a tile that starts once it
    // holds this many bytes (a single tile run may exceed it).
    uint64_t maxSegmentBytes = uint64_t{4} << 30;
    // fsync files and directory on commit. Off only for tests and benchmarks
    // that do not care about durability.
    bool syncToDisk = true;
    // Segment numbers: the j-th segment of the manifest is number
    // segmentNumberFirst + segmentNumberStride × j (it names the file). The
    // default numbers segments by position; a shard I of N (relume-precompute
    // --shard) passes I and N, so that the shards' files keep distinct names
    // in the merged cache (the manifest then sets kFeatureSegmentNumbers).
    uint32_t segmentNumberFirst = 0;
    uint32_t segmentNumberStride = 1;
    // The layer whose tiles this writer writes: the last one by default; a
    // shard I of N writes layer I of the N (create() with every layer).
    static constexpr uint32_t kLastLayer = UINT32_MAX;
    uint32_t layerToWrite = kLastLayer;
    // Called with "segment-written", "segment-renamed", "manifest-written" and
    // "manifest-renamed" during commit, so tests can simulate a crash there.
    std::function<void(const char* stage)> crashPointForTests;
};

class CacheWriter {
  public:
    // Creates `directory` (it must not exist, be empty, or hold only an
    // interrupted first build's leftovers, which are removed) and commits the
    // first layer's metadata. `gbuffer` holds width × height × samplesPerPixel
    // samples (format.h order).
    static CacheWriter create(const std::string& directory, const CacheSetup& setup,
                              std::vector<GBufferSample> gbuffer, LayerSetup firstLayer,
                              const WriterOptions& options = {});
    // The same with several layers at once, options.layerToWrite the one to
    // be written: a shard of a distributed build holds every shard's layer
    // records (keys, trees, settings), and builds the tiles of its own.
    static CacheWriter create(const std::string& directory, const CacheSetup& setup,
                              std::vector<GBufferSample> gbuffer, std::vector<LayerSetup> layers,
                              const WriterOptions& options = {});
    // Merges the shards of one distributed build into a new cache at
    // `output`, or into the cache they append to (merge.h says how).
    static MergeReport mergeShards(const std::vector<std::string>& shardDirs,
                                   const std::string& output, const MergeOptions& options = {});
    // Reopens a cache (validating it as CacheReader does) to resume or append.
    // Removes what a crashed writer left behind: its temporary files and
    // orphan segments (not listed by the manifest); nothing else.
    static CacheWriter open(const std::string& directory, const WriterOptions& options = {});

    ~CacheWriter();
    CacheWriter(CacheWriter&&) noexcept;
    CacheWriter& operator=(CacheWriter&&) noexcept;

    const InfoRecord& info() const;
    uint32_t tileCount() const;
    uint32_t layerIndex() const;  // the layer being written (options.layerToWrite)
    const LayerRecord& layer() const;
    Span<KeyRecord> keys() const;
    Span<TreeRecord> trees() const;

    // Tiles of the current layer: stored (committed or written since) or not.
    bool tileDone(uint32_t tileIndex) const;
    std::vector<uint32_t> tilesToDo() const;
    bool layerComplete() const;

    // Starts a new layer after a complete one: commits anything pending,
    // appends the layer's keys and trees and replaces the D of the existing
    // trees by `denominatorsOfExistingTrees` (one per existing tree, or empty
    // to keep them). Written to disk by the next commit.
    void beginLayer(LayerSetup layer, const std::vector<double>& denominatorsOfExistingTrees);

    // Streams one tile: beginTile, then addChunk for each tree in strictly
    // ascending tree order (trees of the current layer), then endTile.
    // addChunk copies the 4096 bytes at `chunk` and skips an all-black chunk
    // (every exponent byte 0), so callers may pass every tree.
    void beginTile(uint32_t tileIndex);
    void addChunk(uint32_t treeIndex, const uint8_t* chunk);
    void endTile();
    // The same in one call: `chunks` holds count × 4096 bytes.
    void writeTile(uint32_t tileIndex, const uint32_t* treeIndices, const uint8_t* chunks,
                   size_t count);

    // Makes everything written so far durable and visible (see above).
    void commit();

  private:
    struct Impl;
    explicit CacheWriter(std::unique_ptr<Impl> impl);
    std::unique_ptr<Impl> impl_;
};

}  // namespace relume::cache
