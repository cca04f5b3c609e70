// The writer's state, shared by writer.cpp (building a cache) and merge.cpp
// (merging shards, which writes a manifest as a commit does). Private to
// the cache library.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "io.h"
#include "relume/cache_format/directory.h"
#include "relume/cache_format/errors.h"
#include "relume/cache_format/format.h"
#include "relume/cache_format/reader.h"
#include "relume/cache_format/writer.h"

namespace relume::cache {

namespace detail {

constexpr uint64_t kWriteBufferBytes = uint64_t{1} << 20;

template <class T>
std::vector<T> copyOf(Span<T> span) {
    return std::vector<T>(span.begin(), span.end());
}

// Throws std::invalid_argument: a caller's mistake.
inline void invalid(const std::string& message) {
    throw std::invalid_argument("CacheWriter: " + message);
}

// A segment being written: chunks stream to SEGMENT.tmp through a buffer,
// the index grows in memory (12 bytes per chunk).
struct PendingSegment {
    uint32_t segmentIndex = 0;
    uint32_t layerIndex = 0;
    std::string temporaryPath;
    std::string finalPath;
    FileDescriptor file;
    std::vector<uint8_t> buffer;
    std::vector<RunEntry> runs;
    std::vector<uint32_t> treeIndices;
    std::vector<uint64_t> checksums;

    uint64_t chunkCount() const { return treeIndices.size(); }
    uint64_t bytesSoFar() const {
        return kSegmentHeaderBytes + chunkCount() * kChunkBytes +
               segmentIndexSize(runs.size(), chunkCount());
    }
    void flush() {
        writeAll(file, buffer.data(), buffer.size());
        buffer.clear();
    }
    void append(const void* data, uint64_t size) {
        const auto* p = static_cast<const uint8_t*>(data);
        buffer.insert(buffer.end(), p, p + size);
        if (buffer.size() >= kWriteBufferBytes) flush();
    }
};

// Makes `directory` a new cache's and locks it: it must not exist, be empty,
// or hold only the leftovers of a first build (or merge) killed before its
// first manifest, which are removed once the lock is held. Anything else is
// refused. *existed says whether it was there before.
WriterLock claimNewDirectory(const std::string& directory, bool* existedOut);

}  // namespace detail

struct CacheWriter::Impl {
    std::string directory;
    WriterLock lock;  // held for the writer's life (directory.h)
    WriterOptions options;
    InfoRecord info{};
    CameraRecord camera{};
    std::vector<KeyRecord> keys;
    std::vector<TreeRecord> trees;
    std::vector<LayerRecord> layers;
    std::vector<SegmentRecord> segments;
    std::vector<GBufferSample> gbuffer;
    std::optional<AtlasRecord> atlas;  // a surface cache's ATLS and ATRI
    std::vector<AtlasTriangleRecord> atlasTriangles;
    std::string settings;
    uint32_t generation = 0;
    size_t committedSegments = 0;  // the segments the manifest on disk lists
    uint32_t current = 0;          // the layer being written

    // Every section of `view` but its segments.
    void copyManifest(const ManifestView& view) {
        info = *view.info;
        camera = *view.camera;
        keys = detail::copyOf(view.keys);
        trees = detail::copyOf(view.trees);
        layers = detail::copyOf(view.layers);
        gbuffer = detail::copyOf(view.gbuffer);
        atlas.reset();
        if (view.atlas) atlas = *view.atlas;
        atlasTriangles = detail::copyOf(view.atlasTriangles);
        settings.assign(view.settings.data(), view.settings.size());
    }
    // Appends a layer's record, keys, trees and settings (the caller checked them).
    void addLayer(const LayerSetup& l) {
        LayerRecord layer{};
        layer.seed = l.seed;
        layer.firstKey = static_cast<uint32_t>(keys.size());
        layer.keyCount = static_cast<uint32_t>(l.keys.size());
        layer.firstTree = static_cast<uint32_t>(trees.size());
        layer.treeCount = static_cast<uint32_t>(l.trees.size());
        layer.settingsOffset = settings.size();
        layer.settingsSize = l.settings.size();
        layers.push_back(layer);
        keys.insert(keys.end(), l.keys.begin(), l.keys.end());
        trees.insert(trees.end(), l.trees.begin(), l.trees.end());
        settings += l.settings;
    }
    // options.layerToWrite, checked against the layers there are.
    void chooseLayer() {
        const auto last = static_cast<uint32_t>(layers.size() - 1);
        current = options.layerToWrite == WriterOptions::kLastLayer ? last : options.layerToWrite;
        if (current > last)
            detail::invalid("layerToWrite " + std::to_string(current) + " is not below " +
                            std::to_string(layers.size()) + " layers");
    }

    std::vector<uint8_t> tileDone;  // current layer
    std::optional<detail::PendingSegment> pending;
    bool inTile = false;
    RunEntry currentRun{};
    int64_t previousTree = -1;
    // Set when writing failed: what was not committed is gone from disk, so
    // the writer refuses further work (reopen the cache to go on).
    bool failed = false;

    ~Impl() { discardPending(); }

    uint32_t tileCount() const { return info.tilesX * info.tilesY; }
    void crashPoint(const char* stage) const {
        if (options.crashPointForTests) options.crashPointForTests(stage);
    }
    void discardPending() noexcept {
        if (!pending) return;
        pending->file = detail::FileDescriptor();
        std::error_code ignored;
        std::filesystem::remove(pending->temporaryPath, ignored);
        pending.reset();
    }
    void checkUsable() const {
        if (failed) {
            throw std::logic_error(
                "CacheWriter: an earlier write failed and its uncommitted files were removed; "
                "reopen the cache to go on");
        }
    }
    // Runs `body`, a step that writes; when the file system fails it, removes
    // everything not yet committed (the temporary files, a segment renamed
    // but not yet listed by a manifest) before the error propagates, so that
    // a full disk is not left full.
    template <class Body>
    void writing(Body&& body) {
        try {
            body();
        } catch (const CacheIoError&) {
            abandonUncommitted();
            throw;
        }
    }
    void abandonUncommitted() noexcept;
    void startSegment();
    void finishSegment();
    void writeManifest();
};

}  // namespace relume::cache
