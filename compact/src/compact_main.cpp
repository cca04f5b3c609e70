// relume-compact CACHE: builds the cache's compact part (compact.rlc), which
// relume-player then uses by default (docs/player.md, "Compact combine").
#include <cstdio>
#include <optional>

#include <fmt/format.h>

#include "relume/cache_format/format.h"
#include "relume/cache_format/reader.h"
#include "relume/compact/compact.h"
#include "relume/core/cli.h"
#include "relume/core/log.h"
#include "relume/core/progress.h"
#include "relume/player/player.h"

namespace relume {

namespace {
std::string mib(uint64_t bytes) {
    return fmt::format("{:.1f} MiB", static_cast<double>(bytes) / (1 << 20));
}
}  // namespace

int compactMain(int argc, const char* const* argv) {
    return cli::guardedMain("relume-compact", [&]() -> int {
        cli::Args args("relume-compact",
                       "Builds a cache's compact part (compact.rlc): per tile, a low-rank "
                       "factorisation of the\ntree images within a tolerance, so that "
                       "relume-player combines a frame at a cost that\nbarely grows with the "
                       "tree count. The player uses it by default; --exact ignores it.");
        args.positional("CACHE", "a complete cache written by relume-precompute");
        args.value("--tolerance", "T",
                   "per tile, ||A - A_compact||_F <= T ||A||_F (0.002 to 0.5; default 0.01)");
        args.value("--max-rank", "R",
                   "at most R ranks per tile (1 to 3072; default: as many as the tolerance needs)");
        args.value("--check-frames", "N",
                   "key frames played exact and compact to measure the error (0 to 1000; "
                   "default 4)");
        args.value("--scene", "FILE",
                   "the scene the cache was built from (default: the path the cache records)");
        args.value("--threads", "T", "worker threads (default: all cores)");
        args.value("--seed", "S", "seed of the random sketches (default 1)");
        args.flag("--quiet", "no progress bar or summary");
        if (!args.parse(argc, argv)) return 0;
        CompactBuildOptions options;
        options.tolerance = args.number("--tolerance", 0.01, 0.002, 0.5);
        options.maxRank = static_cast<uint32_t>(
            args.integer("--max-rank", 0, 1, static_cast<long>(cache::kCompactMaxRank)));
        options.checkFrames = static_cast<uint32_t>(args.integer("--check-frames", 4, 0, 1000));
        options.seed = static_cast<uint64_t>(args.integer("--seed", 1, 0, 1L << 62));
        const bool quiet = args.has("--quiet");
        if (quiet) log::setVerbose(false);
        PlayerOptions po;
        po.scenePath = args.get("--scene");
        po.threads = static_cast<int>(args.integer("--threads", 0, 0, 1024));
        po.useCompact = false;  // replaced, never read
        const std::string cacheDir = args.positionals()[0];
        CachePlayer player(cacheDir, po);
        std::optional<Progress> progress;
        progress.emplace("relume-compact", player.reader().tileCount(), "tiles", quiet);
        options.progress = [&](uint32_t, uint32_t) { progress->advance(); };
        const CompactBuildReport r = buildCompact(player, cacheDir, options);
        progress->finish();
        if (!quiet) {
            std::printf(
                "%s/%s: %u tiles, rank mean %.1f (max %u), %s = 1/%.1f of the %s of RGBE "
                "chunks\n",
                cacheDir.c_str(), cache::kCompactFileName, r.tiles, r.meanRank, r.maxRankUsed,
                mib(r.compactBytes).c_str(),
                static_cast<double>(r.rgbeBytes) /
                    static_cast<double>(std::max<uint64_t>(1, r.compactBytes)),
                mib(r.rgbeBytes).c_str());
            std::printf(
                "residual per tile at most %.4f of the tile's norm (tolerance %.4g), %.4f over "
                "the whole cache\n",
                r.worstTileResidual, options.tolerance, r.overallResidual);
            if (r.checkFrames > 0)
                std::printf(
                    "%u key frames played exact and compact: indirect RMSE at most %.4f of the "
                    "mean, mean within %.4f\n",
                    r.checkFrames, r.checkWorstRelativeRmse, r.checkWorstMeanError);
            std::printf("%.2f s; relume-player now uses it (--exact for the full combine)\n",
                        r.seconds);
        }
        if (r.compactBytes >= r.rgbeBytes)
            log::warn(fmt::format(
                "{}: the compact part ({}) is not smaller than the images it replaces ({}): with "
                "{} trees the ranks the tolerance needs are close to the tree count, so playing "
                "it saves little; it pays off from a few hundred trees per tile",
                cacheDir, mib(r.compactBytes), mib(r.rgbeBytes), player.reader().trees().size()));
        if (r.tilesCapped > 0)
            log::warn(
                fmt::format("{} tiles reached --max-rank {} above the tolerance (worst "
                            "residual {:.4f})",
                            r.tilesCapped, options.maxRank, r.worstTileResidual));
        return 0;
    });
}

}  // namespace relume
