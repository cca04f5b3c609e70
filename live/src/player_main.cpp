// relume-player: plays a cache for the keys' own animation, another
// trajectory, or any set of lights, into multi-layer EXR (and PNG) frames.
#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <deque>
#include <map>
#include <memory>
#include <optional>
#include <sstream>

#include <fmt/format.h>

#include "relume/cache_format/compact.h"
#include "relume/cache_format/errors.h"
#include "relume/cache_format/format.h"
#include "relume/cache_format/reader.h"
#include "relume/core/cli.h"
#include "relume/core/error.h"
#include "relume/core/frame_path.h"
#include "relume/core/image.h"
#include "relume/core/log.h"
#include "relume/core/parse.h"
#include "relume/core/progress.h"
#include "relume/core/write_queue.h"
#include "relume/live/growth.h"
#include "relume/live/player_main.h"
#include "relume/player/player.h"
#include "relume/player/trajectory.h"
#include "relume/scene/limits.h"
#include "relume/scene/scene.h"

namespace relume {
namespace {

std::string describe(const PunctualLight& l) {
    std::string s =
        fmt::format("pos={:.6g},{:.6g},{:.6g} intensity={:.6g},{:.6g},{:.6g}", l.positionWorld.x,
                    l.positionWorld.y, l.positionWorld.z, l.intensityWattsPerSr.x,
                    l.intensityWattsPerSr.y, l.intensityWattsPerSr.z);
    if (l.type == PunctualLight::Type::Spot)
        s += fmt::format(" spot={:.4g},{:.4g},{:.4g},{:.4g},{:.4g}", l.directionWorld.x,
                         l.directionWorld.y, l.directionWorld.z, glm::degrees(l.innerConeRad),
                         glm::degrees(l.outerConeRad));
    return s;
}

}  // namespace

int playerMain(int argc, const char* const* argv) {
    return cli::guardedMain("relume-player", [&]() -> int {
        cli::Args args(
            "relume-player",
            "Plays a relume cache: the keys' own animation (default), another trajectory, or one "
            "frame lit by\n"
            "any set of lights, combining the cached tree images with balance-heuristic weights.");
        args.positional("CACHE", "a cache directory written by relume-precompute");
        args.value("-o", "OUT",
                   "output EXR, a pattern such as out/frame_%04d.exr for several frames");
        args.value("--scene", "FILE",
                   "the scene the cache was built from (default: the path the cache records)");
        args.value("--trajectory", "FILE",
                   "play another path: CSV (x,y,z[,r,g,b][,I]), JSON {\"frames\": [...]} or a "
                   "glTF's light animation");
        args.value("--light", "SPEC",
                   "one frame lit by this light \"pos=x,y,z [color=r,g,b] [intensity=W/sr] "
                   "[spot=dx,dy,dz,inner,outer]\"",
                   true);
        args.value("--frames", "A:B", "only frames A..B (1-based, inclusive)");
        args.flag("--png", "also write tone-mapped sRGB PNG previews");
        args.value("--exposure", "STOPS", "PNG exposure in stops (default 0)");
        args.value("--layers", "LIST",
                   "layers summed into the combined image: direct,indirect (default both)");
        args.flag("--no-reuse",
                  "the paper's baseline at key frames: each frame uses only its own key's trees");
        args.value("--threads", "T", "worker threads (default: all cores)");
        args.value("--coverage-probes", "N",
                   "probe rays per light for the coverage estimate (default 256)");
        args.value("--direct-spp", "N",
                   "camera samples per pixel of the direct layer, traced when the cache opens "
                   "(antialiased edges; default: the cache's recorded choice, else the G-buffer's "
                   "samples; 0: the G-buffer's)");
        args.value("--budget-ms", "B",
                   "progressive combine: per frame, stop refining once B milliseconds are spent "
                   "(0.001 to 3600000; the first pass is always shown) and report the weight "
                   "fraction read");
        args.flag("--exact",
                  "the full combine of every tree's image even where the cache has a compact part "
                  "(compact.rlc, built by relume-compact)");
        args.flag("--no-verify", "skip chunk checksum verification (benchmarks)");
        args.flag("--half", "16-bit half channels (finite values beyond ±65504 are clamped to it)");
        args.value("--exr-compression", "NAME",
                   "none, rle, zips, zip, piz (lossless), pxr24, b44, b44a, dwaa, dwab (lossy); "
                   "default none: compressing float frames costs more than rendering them, "
                   "docs/player->md");
        args.value("--exr-threads", "T",
                   "OpenEXR's threads compressing each file (default 0: the writer thread alone)");
        args.value("--write-queue", "N",
                   "frames waiting to be written while the next renders (default 2 with "
                   "compression, 0 without; 0 writes each frame before rendering the next)");
        args.flag("--online",
                  "grow the cache while playing (the paper's online mode): a frame whose light is "
                  "covered under --online-coverage gets trees shot from that light's position "
                  "(relume-precompute --append), and is rendered again from the grown cache");
        declareGrowthFlags(args, "--online", "relume-player", true);
        args.value("--window", "N",
                   "with --online: the paper's sliding window; every frame's light position is a "
                   "key (shot when new) and frames weight only the trees of the last N positions' "
                   "keys, balanced over those keys alone (1: no reuse)");
        args.flag("--quiet", "no per-frame lines or progress bar");
        if (!args.parse(argc, argv)) return 0;
        if (!args.has("-o")) throw UsageError("-o", "an output file or pattern is required");
        if (args.has("--light") && args.has("--trajectory"))
            throw UsageError("--light", "give --light (one frame) or --trajectory, not both");
        if (args.has("--no-reuse") && (args.has("--light") || args.has("--trajectory")))
            throw UsageError("--no-reuse", "only applies to the cache's own key frames");
        bool useDirect = true, useIndirect = true;
        if (args.has("--layers")) {
            useDirect = useIndirect = false;
            std::stringstream list(args.get("--layers"));
            std::string item;
            while (std::getline(list, item, ',')) {
                if (item == "direct")
                    useDirect = true;
                else if (item == "indirect")
                    useIndirect = true;
                else
                    throw UsageError("--layers",
                                     "unknown layer '" + item + "' (expected direct, indirect)");
            }
        }
        PlayerOptions options;
        options.scenePath = args.get("--scene");
        options.threads = static_cast<int>(args.integer("--threads", 0, 0, 1024));
        options.verifyChecksums = !args.has("--no-verify");
        // The progressive combine refines towards the exact frame: it reads the images.
        options.useCompact = !args.has("--exact") && !args.has("--budget-ms");
        options.coverageProbes =
            static_cast<int>(args.integer("--coverage-probes", 256, 1, 1 << 20));
        if (args.has("--direct-spp"))
            options.directSamplesPerPixel = static_cast<int>(args.integer(
                "--direct-spp", 0, 0, static_cast<long>(cache::ReaderLimits{}.maxSamplesPerPixel)));
        float exposure = static_cast<float>(args.number("--exposure", 0.0, -64.0, 64.0));
        const bool progressive = args.has("--budget-ms");
        if (progressive && args.has("--no-reuse"))
            throw UsageError("--budget-ms", "the progressive combine does not apply to --no-reuse");
        const double budgetMs = args.number("--budget-ms", 0.0, 1e-3, 3.6e6);
        ExrWriteOptions exr;
        exr.half = args.has("--half");
        exr.compression =
            parseExrCompression(args.get("--exr-compression", "none"), "--exr-compression");
        const int exrThreads = static_cast<int>(args.integer("--exr-threads", 0, 0, 256));
        // Uncompressed writing is a copy into the page cache: overlapping it with
        // rendering only takes a thread from the render (docs/benchmarks.md).
        // --online swaps the player between frames: no write may still use its pool.
        const auto queueDepth =
            args.has("--online")
                ? size_t{0}
                : static_cast<size_t>(args.integer(
                      "--write-queue", exr.compression == ExrCompression::None ? 0 : 2, 0, 64));
        const bool online = args.has("--online");
        GrowthOptions growthOptions = growthOptionsFromArgs(args, online, "--online");
        if (args.has("--window") && !online)
            throw UsageError("--window", "only applies with --online");
        if (online && (args.has("--no-reuse") || args.has("--budget-ms")))
            throw UsageError("--online",
                             std::string("cannot be combined with ") +
                                 (args.has("--no-reuse") ? "--no-reuse" : "--budget-ms"));
        const auto window = static_cast<size_t>(args.integer("--window", 0, 1, 1 << 20));
        std::deque<uint32_t> windowKeys;  // the last N positions' keys, oldest first
        // The append runs with the player's threads unless told otherwise.
        if (!args.has("--grow-threads")) growthOptions.threads = options.threads;
        const std::string cacheDir = args.positionals()[0];
        std::unique_ptr<CacheGrowth> growth;
        if (online)
            growth = std::make_unique<CacheGrowth>(cacheDir, options, growthOptions,
                                                   "relume-player", "--online");
        const bool quiet = args.has("--quiet");
        if (quiet) log::setVerbose(false);

        std::shared_ptr<CachePlayer> player = std::make_shared<CachePlayer>(cacheDir, options);
        auto appendAndReopen = [&](const std::vector<PunctualLight>& keys, uint32_t treesPerKey) {
            const std::string error = growth->append(*player, keys, treesPerKey);
            if (!error.empty()) throw FileError(cacheDir, "--online", error);
            player.reset();
            player = growth->reopen();
        };
        if (online) {
            uint32_t n = 0;
            const std::vector<PunctualLight> unfinished =
                CacheGrowth::interruptedLayer(*player, &n);
            if (!unfinished.empty()) {
                log::info(cacheDir + ": finishing its interrupted layer first");
                appendAndReopen(unfinished, n);
            }
        }
        // Frames: each a set of lights.
        std::vector<std::vector<PunctualLight>> frames;
        if (args.has("--light")) {
            std::vector<PunctualLight> lights;
            if (args.all("--light").size() > kMaxLightsPerFrame)
                throw UsageError("--light", "at most " + std::to_string(kMaxLightsPerFrame) +
                                                " lights, got " +
                                                std::to_string(args.all("--light").size()));
            for (const auto& spec : args.all("--light")) {
                lights.push_back(parseLightSpec(spec, "--light"));
                const std::string why = unusableLight(lights.back(), &player->scene());
                if (!why.empty()) throw UsageError("--light", why);
            }
            frames.push_back(lights);
        } else {
            frames = args.has("--trajectory") ? loadTrajectoryFrames(args.get("--trajectory"))
                                              : std::vector<std::vector<PunctualLight>>();
            if (!args.has("--trajectory"))
                for (const PunctualLight& l : player->keyLights()) frames.push_back({l});
            for (size_t i = 0; i < frames.size(); ++i)
                for (size_t j = 0; j < frames[i].size(); ++j) {
                    const std::string why = unusableLight(frames[i][j], &player->scene());
                    if (!why.empty())
                        throw FileError(
                            args.has("--trajectory") ? args.get("--trajectory") : cacheDir,
                            "frame " + std::to_string(i + 1) +
                                (frames[i].size() > 1 ? " light " + std::to_string(j + 1) : ""),
                            why);
                }
        }
        size_t first = 1, last = frames.size();
        if (args.has("--frames")) {
            const parse::InclusiveRange range = parse::inclusiveRange(
                args.get("--frames"), "--frames", 1, static_cast<long>(frames.size()));
            first = static_cast<size_t>(range.first);
            last = static_cast<size_t>(range.last);
        }
        const std::string output = args.get("-o");
        const bool pattern = hasFrameField(output);
        if (last > first && !pattern)
            throw UsageError(
                "-o", "several frames need a pattern with one %d field, e.g. out/frame_%04d.exr");
        createParentDirectory(pattern ? formatFramePath(output, 0) : output);

        const Camera& camera = player->camera();
        log::info(
            fmt::format("{}: playing the cache's own camera (eye {:.4g}, {:.4g}, {:.4g}; "
                        "{:.3g} degrees vertical field of view); the scene file's cameras "
                        "are not used",
                        cacheDir, camera.eyeWorld.x, camera.eyeWorld.y, camera.eyeWorld.z,
                        glm::degrees(camera.yfovRad)));
        if (player->playsCompact()) {
            const cache::CompactHeader& h = player->compactFile()->view().header;
            log::info(fmt::format(
                "{}: playing the compact part (tolerance {:.3g} per tile; {} key frames checked: "
                "indirect RMSE at most {:.2g} of the mean); --exact for the full combine",
                player->compactFile()->path(), h.tolerance, h.checkFrames,
                h.checkWorstRelativeRmse));
        }
        const size_t n = last - first + 1;
        // A bar on a terminal in place of the per-frame lines (which would
        // scroll it away); logs keep the per-frame lines.
        const bool bar = !quiet && n > 1 && cli::stderrIsTerminal();
        std::optional<Progress> progress;
        if (bar) progress.emplace("relume-player", n, "frames");
        setExrThreads(exrThreads);
        double total[4] = {0, 0, 0, 0}, writeSeconds = 0;
        uint64_t chunks = 0;
        double worstCoverage = 1.0;
        double fractionSum = 0, worstFraction = 1.0;  // weight fraction read (--budget-ms)
        size_t exactFrames = 0;
        const auto loopStart = std::chrono::steady_clock::now();
        // Frames are written in order by the queue's thread (or, with
        // --write-queue 0, here) while the next one renders.
        WriteQueue writer(queueDepth);
        for (size_t f = first; f <= last; ++f) {
            Frame frame;
            if (args.has("--no-reuse")) {
                frame = player->renderNoReuse(static_cast<uint32_t>(f - 1));
            } else if (progressive) {
                ProgressiveOptions po;
                po.seed = f;  // each frame its own sample
                po.budgetSeconds = 1e-3 * budgetMs;
                frame = player->renderProgressive(frames[f - 1], po);
            } else if (window > 0) {
                // --window: each light's position is a key (the nearest within 1 %
                // of the scene's diagonal; else shot now), the window its last N.
                std::vector<PunctualLight> missing;
                for (const PunctualLight& l : frames[f - 1])
                    if (CacheGrowth::keyNear(*player, l.positionWorld) < 0) {
                        PunctualLight key;
                        key.positionWorld = l.positionWorld;
                        missing.push_back(key);
                    }
                if (!missing.empty()) appendAndReopen(missing, growthOptions.treesPerKey);
                for (const PunctualLight& l : frames[f - 1]) {
                    const long k = CacheGrowth::keyNear(*player, l.positionWorld);
                    if (k < 0)
                        throw FileError(cacheDir, "--window",
                                        "no key at the frame's light "
                                        "after growing the cache");
                    const auto key = static_cast<uint32_t>(k);
                    windowKeys.erase(std::remove(windowKeys.begin(), windowKeys.end(), key),
                                     windowKeys.end());
                    windowKeys.push_back(key);
                    while (windowKeys.size() > window) windowKeys.pop_front();
                }
                frame = player->renderWindow(
                    frames[f - 1], std::vector<uint32_t>(windowKeys.begin(), windowKeys.end()));
            } else {
                frame = player->render(frames[f - 1]);
                // --online: where this frame's lights are poorly covered, shoot
                // trees from them, then render it again from the grown cache.
                const std::vector<PunctualLight> poor =
                    online ? growth->poorlyCovered(*player, frames[f - 1], frame.coverage)
                           : std::vector<PunctualLight>();
                if (!poor.empty()) {
                    const auto t0 = std::chrono::steady_clock::now();
                    const double before = frame.coverage[0];
                    appendAndReopen(poor, growthOptions.treesPerKey);
                    frame = player->render(frames[f - 1]);
                    log::info(fmt::format(
                        "frame {}: grew the cache by {} trees at {} position(s) in {:.2f} s "
                        "(coverage of light 1: {:.1f} % before, {:.1f} % now; {} trees in all)",
                        f, growthOptions.treesPerKey * poor.size(), poor.size(),
                        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0)
                            .count(),
                        100.0 * before, 100.0 * frame.coverage[0],
                        player->reader().trees().size()));
                }
            }
            const ProgressivePass& pass = frame.progress;
            fractionSum += pass.weightFraction;
            worstFraction = std::min(worstFraction, pass.weightFraction);
            exactFrames += pass.final;
            total[0] += frame.timing.visibility, total[1] += frame.timing.direct,
                total[2] += frame.timing.combine, total[3] += frame.timing.coverage;
            chunks += frame.timing.chunksRead;
            std::string coverage;
            for (size_t l = 0; l < frame.coverage.size(); ++l) {
                worstCoverage = std::min(worstCoverage, frame.coverage[l]);
                coverage += fmt::format("{}{:.1f}%", l ? "," : "", 100.0 * frame.coverage[l]);
                if (frame.coverage[l] < 0.99)
                    log::warn("frame " + std::to_string(f) + ": light " + std::to_string(l + 1) +
                              " (" + describe(frames[f - 1][l]) + ") has only " +
                              fmt::format("{:.1f}", 100.0 * frame.coverage[l]) +
                              " % coverage: part of its light falls where no key could have shot "
                              "it, and is missing");
            }
            ImageRGB combined(player->width(), player->height());
            for (size_t i = 0; i < combined.pixels.size(); ++i)
                combined.pixels[i] = (useDirect ? frame.direct.pixels[i] : glm::vec3(0.0f)) +
                                     (useIndirect ? frame.indirect.pixels[i] : glm::vec3(0.0f));
            std::string path = pattern ? formatFramePath(output, static_cast<int>(f)) : output;
            std::string lights;
            for (const auto& l : frames[f - 1])
                lights += (lights.empty() ? "" : "; ") + describe(l);
            std::map<std::string, std::string> attributes = {
                {"relume:renderer",
                 args.has("--no-reuse") ? "relume-player (no reuse)" : "relume-player"},
                {"relume:cache", cacheDir},
                {"relume:frame", std::to_string(f)},
                {"relume:lights", lights},
                {"relume:coverage", coverage}};
            std::string progressLine;
            if (progressive) {
                attributes["relume:weight-fraction"] = fmt::format("{:.9g}", pass.weightFraction);
                attributes["relume:passes"] = std::to_string(pass.index + 1);
                progressLine =
                    fmt::format(", {} pass{}, read {:.1f} % of the weight mass ({} of {} trees){}",
                                pass.index + 1, pass.index ? "es" : "", 100.0 * pass.weightFraction,
                                pass.treesRead, pass.treesWeighted,
                                pass.final ? ", exact" : ", the rest estimated");
            }
            if (!bar)
                log::info(
                    fmt::format("frame {} -> {}: {:.2f} ms (visibility {:.2f}, direct {:.2f}, "
                                "combine {:.2f}, coverage {:.2f}), coverage {}{}",
                                f, path,
                                1e3 * (frame.timing.visibility + frame.timing.direct +
                                       frame.timing.combine + frame.timing.coverage),
                                1e3 * frame.timing.visibility, 1e3 * frame.timing.direct,
                                1e3 * frame.timing.combine, 1e3 * frame.timing.coverage, coverage,
                                progressLine));
            // The job owns its images: the next frame renders into new ones.
            auto images = std::make_shared<std::array<ImageRGB, 3>>(std::array<ImageRGB, 3>{
                std::move(combined), std::move(frame.direct), std::move(frame.indirect)});
            writer.push([&, f, images, path = std::move(path), attributes = std::move(attributes)] {
                auto t = std::chrono::steady_clock::now();
                std::vector<ExrLayer> layers = {{"", &(*images)[0]}};
                if (useDirect) layers.push_back({"direct", &(*images)[1]});
                if (useIndirect) layers.push_back({"indirect", &(*images)[2]});
                ExrWriteStats stats;
                if (queueDepth > 0)
                    player->runInPool([&] { stats = writeExr(path, layers, attributes, exr); });
                else
                    stats = writeExr(path, layers, attributes, exr);
                if (stats.clampedToHalfMax > 0)
                    log::warn(
                        fmt::format("frame {}: {} value(s) beyond the half range clamped to "
                                    "±65504 in {}",
                                    f, stats.clampedToHalfMax, path));
                if (args.has("--png"))
                    writePngPreview(withExtension(path, ".png"), (*images)[0], exposure);
                writeSeconds +=
                    std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
                if (progress) progress->advance();
            });
        }
        writer.finish();
        if (progress) progress->finish();
        const double loopSeconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - loopStart).count();
        std::string firstPath = pattern ? formatFramePath(output, static_cast<int>(first)) : output;
        std::string lastPath = pattern ? formatFramePath(output, static_cast<int>(last)) : output;
        std::fprintf(stderr, "relume-player: wrote %zu frame(s): %s%s%s\n", n, firstPath.c_str(),
                     n > 1 ? (" ... " + lastPath).c_str() : "",
                     args.has("--png") ? " (and .png previews)" : "");
        double compute = total[0] + total[1] + total[2] + total[3];
        const std::string combineText =
            player->playsCompact()
                ? std::string("combine from the compact part")
                : fmt::format("combine read {:.2f} GB/s",
                              total[2] > 0 ? static_cast<double>(chunks) * cache::kChunkBytes /
                                                 total[2] * 1e-9
                                           : 0.0);
        const std::string overlap =
            queueDepth > 0 ? fmt::format("beside rendering, which waited {:.2f} s for it",
                                         writer.waitedSeconds())
                           : std::string("each before the next frame rendered");
        std::fprintf(
            stderr,
            "relume-player: %zu frame(s): %.2f ms per frame (visibility %.2f, direct %.2f, combine "
            "%.2f, coverage %.2f), "
            "%.0f frames/s before writing; %s; writing files %.2f s (%s, %s, "
            "%s); %.2f s in all; worst coverage %.1f %%\n",
            n, 1e3 * compute / static_cast<double>(n), 1e3 * total[0] / static_cast<double>(n),
            1e3 * total[1] / static_cast<double>(n), 1e3 * total[2] / static_cast<double>(n),
            1e3 * total[3] / static_cast<double>(n),
            compute > 0 ? static_cast<double>(n) / compute : 0.0, combineText.c_str(), writeSeconds,
            exr.half ? "half" : "float", exrCompressionName(exr.compression), overlap.c_str(),
            loopSeconds, 100.0 * worstCoverage);
        if (progressive)
            std::fprintf(stderr,
                         "relume-player: progressive, budget %.6g ms per frame: read %.1f %% of "
                         "the weight mass on average, %.1f %% at least; %zu of %zu frame(s) "
                         "exact\n",
                         budgetMs, 100.0 * fractionSum / static_cast<double>(n),
                         100.0 * worstFraction, exactFrames, n);
        return 0;
    });
}

}  // namespace relume
