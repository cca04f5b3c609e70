#include "relume/precompute/output_directory.h"

#include <filesystem>

#include "relume/cache_format/directory.h"
#include "relume/cache_format/format.h"
#include "relume/cache_format/reader.h"
#include "relume/core/error.h"
#include "relume/core/log.h"

namespace relume {

OutputState prepareOutputDirectory(const std::string& cacheDir, const OutputRequest& request,
                                   const BuildSettings& recorded) {
    namespace fs = std::filesystem;
    std::error_code ec;
    if (!fs::exists(cacheDir, ec)) {
        if (request.resume) throw IoError(cacheDir, "--resume: there is no cache to resume");
        return OutputState::Fresh;
    }
    const bool isCache = fs::exists(fs::path(cacheDir) / cache::kManifestFileName, ec);
    // Only relume's own temporary files, segments and lock: a first
    // build killed before its first manifest was in place.
    const bool leftovers = !isCache && cache::isInterruptedFirstBuild(cacheDir);
    if (request.force) {
        if (!isCache && !leftovers && fs::is_directory(cacheDir) && !fs::is_empty(cacheDir))
            throw IoError(cacheDir,
                          "exists and is not a relume cache; refusing to delete it even "
                          "with --force");
        if (fs::is_directory(cacheDir)) {
            // Emptied under the writers' lock (fails at once when a
            // writer is at work); the directory itself stays.
            cache::WriterLock lock = cache::WriterLock::acquire(cacheDir);
            for (const auto& entry : fs::directory_iterator(cacheDir)) {
                if (entry.path().filename() == cache::kLockFileName) continue;
                fs::remove_all(entry.path(), ec);
                if (ec) throw IoError(entry.path().string(), "cannot remove: " + ec.message());
            }
        } else {
            fs::remove_all(cacheDir, ec);
            if (ec) throw IoError(cacheDir, "cannot remove: " + ec.message());
        }
        return OutputState::Fresh;
    }
    if (isCache) {
        cache::CacheReader existing(cacheDir);
        const auto layers = static_cast<uint32_t>(existing.layers().size());
        // A shard's own layer: I of its N, after the cache's layers for an append.
        const uint32_t own = layers - request.shardCount + request.shardIndex;
        if (request.shardCount > 0 && layers >= request.shardCount &&
            existing.tilesDone(own) == existing.tileCount() &&
            buildSettingsFromJson(existing.manifest().layerSettings(own), cacheDir)
                .sameBuildAs(recorded))
            return OutputState::ShardComplete;
        if (existing.isComplete())
            throw IoError(cacheDir, "a complete cache already exists; use --force to rebuild it");
        cache::WriterLock::acquire(cacheDir);  // fails at once when a writer is at work
        return OutputState::Resume;
    }
    if (leftovers) {
        cache::WriterLock::acquire(cacheDir);  // fails at once when a writer is at work
        log::info(cacheDir +
                  ": holds only the leftovers of an interrupted first build; starting it afresh");
        return OutputState::Fresh;
    }
    if (!fs::is_directory(cacheDir) || !fs::is_empty(cacheDir))
        throw IoError(cacheDir, "exists and is not a relume cache; refusing to overwrite");
    return OutputState::Fresh;
}

}  // namespace relume
