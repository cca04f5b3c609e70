#include "relume/cache_format/verify.h"

#include <filesystem>
#include <memory>
#include <set>
#include <system_error>

#include <fmt/format.h>

#include "relume/cache_format/compact.h"
#include "relume/cache_format/directory.h"
#include "relume/cache_format/errors.h"
#include "relume/cache_format/reader.h"

namespace relume::cache {
namespace {

namespace fs = std::filesystem;

// 16 hex digits without "0x": how verify's checksum problems print them
// (docs/inspect.md).
std::string plainHex64(uint64_t v) {
    return fmt::format("{:016x}", v);
}

}  // namespace

VerifyReport verify(const std::string& directory) {
    VerifyReport result;
    std::unique_ptr<CacheReader> reader;
    try {
        ReaderOptions options;
        options.verifyChecksums = false;  // every chunk is checked below, all mismatches listed
        options.adviseSequential = true;
        reader = std::make_unique<CacheReader>(directory, options);
    } catch (const NotACacheError&) {
        throw;  // not a cache at all: an error, not a verdict
    } catch (const CacheIoError&) {
        throw;  // the system refused (permissions): says nothing about the cache
    } catch (const CacheError& e) {
        result.problems.push_back(e.what());
        return result;
    }
    const CacheReader& r = *reader;
    result.complete = r.isComplete();
    const auto paths = r.segmentPaths();
    auto trees = r.trees();
    std::vector<uint32_t> chunksOfTree(trees.size(), 0);
    for (uint32_t t = 0; t < r.tileCount(); ++t) {
        for (const TileRun& run : r.tile(t))
            for (uint32_t i = 0; i < run.chunkCount; ++i) {
                ++result.chunksChecked;
                result.bytesChecked += kChunkBytes;
                chunksOfTree[run.treeIndices[i]]++;
            }
        for (const ChunkMismatch& bad : r.checkTile(t))
            result.problems.push_back(
                CorruptCacheError(bad.file,
                                  "tile " + std::to_string(bad.tileIndex) + " tree " +
                                      std::to_string(bad.treeIndex),
                                  bad.offset,
                                  "chunk checksum mismatch: expected " + plainHex64(bad.expected) +
                                      ", found " + plainHex64(bad.found))
                    .what());
        r.releaseTile(t);
    }
    const std::string manifest = (fs::path(r.directory()) / kManifestFileName).string();
    std::vector<uint64_t> treesOfKey(r.keys().size(), 0);
    uint64_t zeroD = 0;
    for (size_t t = 0; t < trees.size(); ++t) {
        treesOfKey[trees[t].keyIndex]++;
        const bool missed = trees[t].flags & kTreeFlagMissed;
        if (missed && chunksOfTree[t] > 0)
            result.problems.push_back(
                manifest + ": tree " + std::to_string(t) + ": the shot missed the scene, yet " +
                std::to_string(chunksOfTree[t]) + " tile(s) store an image of it");
        if (!missed && !(trees[t].denominator > 0)) ++zeroD;
    }
    for (size_t k = 0; k < treesOfKey.size(); ++k)
        if (treesOfKey[k] != r.keys()[k].treesShot)
            result.problems.push_back(manifest + ": key " + std::to_string(k) + ": treesShot is " +
                                      std::to_string(r.keys()[k].treesShot) + " but " +
                                      std::to_string(treesOfKey[k]) +
                                      " trees name it (the weights would be biased)");
    if (zeroD)
        result.notes.push_back(std::to_string(zeroD) +
                               " hit tree(s) have D = 0 (no key sees their first hit): the player "
                               "gives them weight 0");
    if (!result.complete)
        result.notes.push_back(
            "incomplete: the last build stored " +
            std::to_string(r.tilesDone(static_cast<uint32_t>(r.layers().size() - 1))) + " of " +
            std::to_string(r.tileCount()) +
            " tiles (an interrupted precompute; rerun it to finish)");
    // The compact part: every byte is checked when it is opened.
    try {
        const CompactFile compact(r.directory(), r.manifest());
        if (compact.state() == CompactState::Stale)
            result.notes.push_back(std::string(kCompactFileName) +
                                   " is stale (built before the cache's images last changed); "
                                   "the player ignores it: rerun relume-compact");
        else if (compact.state() == CompactState::Current)
            result.bytesChecked += compact.fileBytes();
    } catch (const CacheIoError&) {
        throw;
    } catch (const CacheError& e) {
        result.problems.push_back(e.what());
    }
    std::set<std::string> listed;
    for (const auto& p : paths) listed.insert(fs::path(p).filename().string());
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(r.directory(), ec)) {
        // Exactly what the next writer removes (CacheWriter::open); the lock
        // file and files that are not relume's are ignored, as readers do.
        const std::string name = entry.path().filename().string();
        const CacheFileKind kind = classifyCacheFile(name).kind;
        const bool orphan = kind == CacheFileKind::Segment && !listed.count(name);
        if (orphan || kind == CacheFileKind::ManifestTemporary ||
            kind == CacheFileKind::SegmentTemporary || kind == CacheFileKind::CompactTemporary)
            result.notes.push_back(
                name +
                " is not part of the cache (left by an interrupted writer; the next "
                "precompute deletes it)");
    }
    return result;
}

}  // namespace relume::cache
