// relume-precompute: its flags parsed into the settings of runPrecompute(),
// appendLayer() or appendShard(), and their report.
#include <climits>
#include <csignal>
#include <cstdio>
#include <optional>

#include <fmt/format.h>

#include "relume/cache_format/reader.h"
#include "relume/core/cli.h"
#include "relume/core/error.h"
#include "relume/core/frame_path.h"
#include "relume/core/log.h"
#include "relume/core/memory.h"
#include "relume/precompute/append_settings.h"
#include "relume/precompute/dry_run.h"
#include "relume/precompute/options.h"
#include "relume/precompute/output_directory.h"
#include "relume/precompute/precompute.h"
#include "relume/scene/camera.h"
#include "relume/scene/gbuffer.h"
#include "relume/scene/scene.h"
#include "relume/scene/scene_options.h"
#include "relume/transport/surface.h"

namespace relume {
namespace {

extern "C" void onInterrupt(int) {
    gPrecomputeInterrupt.store(true);
    std::signal(SIGINT, SIG_DFL);  // a second Ctrl-C ends the process at once
}

}  // namespace

namespace {

// --surface: the atlas' size becomes the image's (one sample per texel). A
// fresh build takes --texel-size or --texel-budget (default: the
// resolution's pixels); an append keeps the cache's (inherited in `s`).
void chooseSurfaceAtlas(const cli::Args& args, const Scene& scene, const QualityPreset& preset,
                        bool appending, PrecomputeSettings& s) {
    for (const char* flag : {"--texel-size", "--texel-budget"})
        if (args.has(flag) && !args.has("--surface") && !appending)
            throw UsageError(flag, "only applies with --surface");
    if (appending) {
        // The cache's own atlas (inherited in s): flags may only repeat it.
        const char* flag = args.has("--texel-size")     ? "--texel-size"
                           : args.has("--texel-budget") ? "--texel-budget"
                                                        : "--surface";
        if (!s.surface)
            throw UsageError(flag, "the cache is a screen cache: an append keeps its kind");
        if (args.has("--texel-size") && args.number("--texel-size", 0.0) != s.texelSize)
            throw UsageError("--texel-size",
                             fmt::format("the cache's atlas has {:g} (texel budget {}): an append "
                                         "keeps it",
                                         s.texelSize, s.texelBudget));
        if (args.has("--texel-budget") &&
            static_cast<uint64_t>(args.integer("--texel-budget", 0, 0, 1L << 28)) != s.texelBudget)
            throw UsageError("--texel-budget",
                             fmt::format("the cache's atlas has a texel budget of {} (texel size "
                                         "{:g}): an append keeps it",
                                         s.texelBudget, s.texelSize));
    }
    if (!s.surface) {
        if (args.has("--spp") && s.samplesPerPixel != 1)
            throw UsageError("--spp", "a surface cache gathers one sample per texel");
        if (s.samplesPerPixel > 1)
            log::info("--surface: the " + std::string(preset.name) +
                      " preset's G-buffer samples do not apply (a surface cache gathers one "
                      "sample per texel)");
        s.surface = true;
        if (args.has("--texel-size")) {
            s.texelSize = args.number("--texel-size", 0.0);
            if (!(s.texelSize > 0.0) || !(s.texelSize <= 1e6))
                throw UsageError("--texel-size", "must be above 0 scene units (and at most 1e6)");
        } else {
            const uint64_t pixels =
                static_cast<uint64_t>(s.width) * static_cast<uint64_t>(s.height);
            s.texelBudget =
                args.has("--texel-budget")
                    ? static_cast<uint64_t>(args.integer("--texel-budget", 0, 1024, 1L << 28))
                    : std::max<uint64_t>(pixels, 1024);
        }
    }
    SurfaceTexels surface;
    try {
        surface = makeSurfaceTexels(scene, s.texelSize, s.texelBudget);
    } catch (const std::invalid_argument& e) {
        throw UsageError(args.has("--texel-size") ? "--texel-size" : "--texel-budget", e.what());
    }
    s.width = static_cast<int>(surface.atlas.width);
    s.height = static_cast<int>(surface.atlas.height);
    s.samplesPerPixel = 1;
    log::info(fmt::format(
        "surface atlas {}x{} texels ({}), {} charts, {:g} scene units per texel; "
        "{} texels on surfaces, {} at their edges, {} padding",
        s.width, s.height, surface.uvsFromFile ? "the file's TEXCOORD_1" : "relume's charts",
        surface.atlas.chartCount, surface.texelSizeWorld,
        surface.texels.covered + surface.texels.smallClaimed, surface.texels.overlapClaimed,
        surface.texels.padded));
    if (surface.texels.overlapping > 0)
        log::warn(
            fmt::format("{}: {} texel centres lie in two or more charts (overlapping "
                        "lightmap UVs); the lowest triangle keeps each",
                        scene.sourcePath, surface.texels.overlapping));
}

}  // namespace

int precomputeMain(int argc, const char* const* argv) {
    return cli::guardedMain("relume-precompute", [&]() -> int {
        cli::Args args("relume-precompute",
                       "Shoots light-path trees from every key of a glTF scene, gathers each "
                       "tree's indirect image\n"
                       "with Embree and writes a resumable cache for relume-player.");
        declarePrecomputeOptions(args);
        if (!args.parse(argc, argv)) return 0;
        if (!args.has("-o") && !args.has("--dry-run"))
            throw UsageError("-o", "a cache directory is required");

        const QualityPreset* preset = qualityPreset("preview");
        if (args.has("--quality")) {
            preset = qualityPreset(args.get("--quality"));
            if (!preset)
                throw UsageError("--quality",
                                 "expected preview or final, got '" + args.get("--quality") + "'");
            if (args.has("--append") || args.has("--append-to"))
                throw UsageError("--quality", "an append keeps the cache's own settings");
        }
        PrecomputeSettings s;
        if (args.has("--resolution")) parseResolution(args.get("--resolution"), s.width, s.height);
        // The reader's limit: a cache the player would refuse is never written.
        s.samplesPerPixel = static_cast<int>(
            args.integer("--spp", preset->samplesPerPixel, 1,
                         static_cast<long>(cache::ReaderLimits{}.maxSamplesPerPixel)));
        auto treesPerKey = static_cast<uint32_t>(
            args.integer("--trees-per-key", static_cast<long>(preset->treesPerKey), 1, 1000000));
        s.split = static_cast<uint32_t>(args.integer("--split", 10, 1, 100000));
        s.maxDepth = static_cast<uint32_t>(args.integer("--max-depth", 0, 0, 1000000));
        s.discontinuity =
            static_cast<int>(args.integer("--discontinuity", preset->discontinuity, 0, 8));
        if (s.discontinuity == 1) s.discontinuity = 0;
        if (s.discontinuity > 0 && kTileSize % s.discontinuity != 0)
            throw UsageError("--discontinuity", "N must divide the 32-pixel tile: 2, 4 or 8");
        s.compensationRays = static_cast<uint32_t>(
            args.integer("--compensation", static_cast<long>(preset->compensationRays), 0, 64));
        s.seed = static_cast<uint64_t>(args.integer("--seed", 1, 0, LONG_MAX));
        s.threads = static_cast<int>(args.integer("--threads", 0, 0, 1024));
        s.dependent = args.has("--dependent");
        s.stratified = args.has("--stratify") || preset->stratified;
        s.quiet = args.has("--quiet");
        s.syncToDisk = !args.has("--no-sync");
        s.segmentBytes = static_cast<uint64_t>(args.integer("--segment-mb", 64, 1, 1 << 20)) << 20;
        if (s.quiet) log::setVerbose(false);
        if (args.has("--shard")) {
            parseShard(args.get("--shard"), s.shardIndex, s.shardCount);
            if (args.has("--append"))
                throw UsageError("--shard",
                                 "cannot be combined with --append: a distributed append is "
                                 "--shard I/N --append-to CACHE -o SHARD_DIR");
        }
        if (args.has("--append-to") && s.shardCount == 0)
            throw UsageError("--append-to",
                             "only applies with --shard I/N (one machine: --append)");
        // An append builds with what the cache records (append_settings.h).
        std::optional<AppendBase> appendTo;
        LoadOptions loadOptions = loadOptionsFromArgs(args);
        int directSpp = static_cast<int>(
            args.integer("--direct-spp", preset->directSamplesPerPixel, 0,
                         static_cast<long>(cache::ReaderLimits{}.maxSamplesPerPixel)));
        const char* appendFlag = args.has("--append-to") ? "--append-to" : "--append";
        if (args.has(appendFlag)) {
            for (const char* flag : {"--force", "--resume", "--dry-run"})
                if (args.has(flag))
                    throw UsageError(appendFlag, std::string("cannot be combined with ") + flag);
            appendTo = readAppendBase(args.get(args.has("--append-to") ? "--append-to" : "-o"),
                                      appendFlag);
            inheritAppendSettings(args, *appendTo, s, loadOptions, directSpp);
        }
        // The G-buffer in memory and as cache records, and the tile images in flight.
        const uint64_t samples = static_cast<uint64_t>(s.width) * static_cast<uint64_t>(s.height) *
                                 static_cast<uint64_t>(s.samplesPerPixel);
        requireMemory(samples * (sizeof(GBufferSample) + sizeof(cache::GBufferSample)),
                      args.has("--spp") ? "--spp" : "--resolution",
                      fmt::format("a {}x{} G-buffer at {} samples per pixel", s.width, s.height,
                                  s.samplesPerPixel));

        Scene scene = loadGltf(args.positionals()[0], loadOptions);
        if (args.has("--surface") || args.has("--texel-size") || args.has("--texel-budget") ||
            s.surface)
            chooseSurfaceAtlas(args, scene, *preset, appendTo.has_value(), s);
        Camera camera =
            appendTo ? appendCamera(scene, args, *appendTo) : cameraFromArgs(scene, args);
        KeyChoice keys = chooseKeys(scene, args, treesPerKey);
        requireTreeBudget(args, keys, treesPerKey, s);
        const double clamp =
            appendTo
                ? appendTo->settings.clampDistance
                : clampFromArgs(
                      args, static_cast<double>(preset->clampFraction * scene.bounds.diagonal()));
        s.clampDistance = static_cast<float>(clamp);  // 0: no clamp
        if (s.compensationRays > 0 && !(s.clampDistance > 0.0))
            throw UsageError("--compensation",
                             "compensates the clamp: it needs a clamp distance above 0");

        if (args.has("--dry-run")) {
            std::fputs(dryRunText(modelDryRun(scene, camera, keys.keys, s)).c_str(), stdout);
            return 0;
        }

        BuildSettings recorded = recordedSettings(s, keys.keys, args.positionals()[0]);
        recorded.clampDistance = clamp;  // as given, not rounded to float
        recorded.keys = keys.source;
        recorded.albedoOverride = loadOptions.albedoOverride;
        recorded.shardIndex = s.shardIndex;
        recorded.shardCount = s.shardCount;
        recorded.directSamplesPerPixel = directSpp;
        const std::string cacheDir = args.get("-o");
        bool resume = false;
        if (!appendTo || args.has("--append-to")) {
            // appendLayer checks the scene, the settings and an interrupted append.
            OutputRequest request;
            request.force = args.has("--force");
            request.resume = args.has("--resume");
            request.shardIndex = s.shardIndex, request.shardCount = s.shardCount;
            const OutputState state = prepareOutputDirectory(cacheDir, request, recorded);
            if (state == OutputState::ShardComplete) {
                // Resubmitting every shard of a bake is safe: a finished one is kept.
                std::fprintf(stderr,
                             "relume-precompute: %s: shard %u/%u is already complete; "
                             "nothing to do\n",
                             cacheDir.c_str(), s.shardIndex, s.shardCount);
                return 0;
            }
            resume = state == OutputState::Resume;
        }

        createParentDirectory(cacheDir);
        std::signal(SIGINT, onInterrupt);
        std::signal(SIGTERM, onInterrupt);
        log::info("scene " + scene.sourcePath + ": " + std::to_string(scene.triangleCount()) +
                  " triangles; " + std::to_string(keys.keys.size()) + " keys x " +
                  std::to_string(treesPerKey) + " trees, split " + std::to_string(s.split) + ", " +
                  std::to_string(s.width) + "x" + std::to_string(s.height) + " at " +
                  std::to_string(s.samplesPerPixel) + " spp" + (resume ? " (resuming)" : "") +
                  (appendTo ? " (appended to the cache as a new layer)" : ""));
        PrecomputeReport r =
            args.has("--append-to") ? appendShard(scene, camera, keys.keys, s,
                                                  args.get("--append-to"), cacheDir, recorded)
            : appendTo              ? appendLayer(scene, camera, keys.keys, s, cacheDir, recorded)
                       : runPrecompute(scene, camera, keys.keys, s, cacheDir, recorded, resume);
        if (r.interrupted) {
            std::fprintf(stderr,
                         "relume-precompute: interrupted; the tiles committed so far are kept in "
                         "%s. Run the same "
                         "command again to resume.\n",
                         cacheDir.c_str());
            return 130;
        }
        printReport(stderr, r, cacheDir, s.compensationRays,
                    static_cast<uint64_t>(s.width) * static_cast<uint64_t>(s.height) *
                        static_cast<uint64_t>(s.samplesPerPixel));
        return 0;
    });
}

}  // namespace relume
