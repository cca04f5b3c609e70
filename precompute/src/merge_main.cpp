#include "relume/precompute/merge.h"

#include <cstdio>
#include <map>

#include <fmt/format.h>

#include "relume/cache_format/reader.h"
#include "relume/core/cli.h"
#include "relume/core/error.h"
#include "relume/core/log.h"
#include "relume/core/memory.h"
#include "relume/core/stopwatch.h"
#include "relume/estimator/build_settings.h"

namespace relume {

cache::MergeReport mergeShardDirectories(const std::vector<std::string>& shardDirs,
                                         const std::string& output,
                                         const cache::MergeOptions& options) {
    struct Shard {
        std::string dir;
        BuildSettings settings;
    };
    std::map<uint32_t, Shard> byIndex;
    uint32_t count = 0;
    std::string countFrom;
    BuildSettings first;
    for (const std::string& dir : shardDirs) {
        cache::ReaderOptions quick;
        quick.verifyChecksums = false;
        quick.adviseSequential = false;
        cache::CacheReader reader(dir, quick);
        // Its shard: the layer its segments hold (every shard has every layer's settings).
        const cache::ManifestView& m = reader.manifest();
        if (m.segments.size() == 0)
            throw FileError(dir, "segments",
                            "none: the shard has no tile built yet (resume it with its command)");
        BuildSettings s = buildSettingsFromJson(m.layerSettings(m.segments[0].layerIndex), dir);
        if (s.shardCount == 0)
            throw FileError(dir, "settings",
                            "is not a shard (built without relume-precompute --shard I/N)");
        if (count == 0) {
            count = s.shardCount, countFrom = dir, first = s;
        } else if (s.shardCount != count) {
            throw FileError(dir, "settings.shard",
                            fmt::format("is shard {}/{}, but {} is a shard of {}: shards of "
                                        "another build",
                                        s.shardIndex, s.shardCount, countFrom, count));
        } else if (!s.sameBuildApartFromShard(first)) {
            throw FileError(dir, "settings",
                            "differ from " + countFrom + "'s (another build's shard): " +
                                toJson(s) + " against " + toJson(first));
        }
        auto [at, fresh] = byIndex.emplace(s.shardIndex, Shard{dir, s});
        if (!fresh)
            throw FileError(dir, "settings.shard",
                            fmt::format("is shard {}/{}, and so is {}: a shard given twice",
                                        s.shardIndex, count, at->second.dir));
    }
    std::vector<std::string> ordered;
    for (uint32_t i = 0; i < count; ++i) {
        auto it = byIndex.find(i);
        if (it == byIndex.end())
            throw FileError(output, "shards",
                            fmt::format("shard {}/{} is missing: {} of the {} shards were given", i,
                                        count, byIndex.size(), count));
        ordered.push_back(it->second.dir);
    }
    return cache::CacheWriter::mergeShards(ordered, output, options);
}

int mergeMain(int argc, const char* const* argv) {
    return cli::guardedMain("relume-merge", [&]() -> int {
        cli::Args args("relume-merge",
                       "Joins the shards of a distributed build (relume-precompute --shard I/N, "
                       "one directory each) into one cache: the frames of a single-machine "
                       "build with the same settings and seed. The shards' segment files are "
                       "hard-linked, not copied, so the merge costs metadata, not bytes; the "
                       "shards stay as they were.");
        args.positional("SHARD", "a shard's directory; give all N, in any order");
        args.lastPositionalRepeats();
        args.value("-o", "CACHE", "the merged cache's directory (new, or empty)");
        args.flag("--copy",
                  "copy the segment files instead of hard-linking them (shards on another "
                  "file system)");
        args.flag("--no-sync", "skip fsync (faster; a crash may then lose the merge)");
        args.flag("--quiet", "no summary");
        if (!args.parse(argc, argv)) return 0;
        if (!args.has("-o")) throw UsageError("-o", "the merged cache's directory is required");
        cache::MergeOptions options;
        options.copy = args.has("--copy");
        options.syncToDisk = !args.has("--no-sync");
        const Stopwatch start;
        const cache::MergeReport r =
            mergeShardDirectories(args.positionals(), args.get("-o"), options);
        // The merged cache as a reader opens it (metadata and every segment's index).
        cache::CacheReader merged(args.get("-o"));
        const double seconds = start.seconds();
        if (!merged.isComplete())
            throw IoError(args.get("-o"), "the merged cache is incomplete (a bug: please report)");
        if (!args.has("--quiet"))
            std::fprintf(
                stderr,
                "relume-merge: wrote %s: %u shards, %llu trees, %llu segments (%s %s), "
                "manifest %s, in %.3f s\n",
                args.get("-o").c_str(), r.shards, static_cast<unsigned long long>(r.trees),
                static_cast<unsigned long long>(r.segments),
                humanBytes(static_cast<double>(options.copy ? r.bytesCopied : r.bytesLinked))
                    .c_str(),
                options.copy ? "copied" : "hard-linked",
                humanBytes(static_cast<double>(r.manifestBytes)).c_str(), seconds);
        return 0;
    });
}

}  // namespace relume
