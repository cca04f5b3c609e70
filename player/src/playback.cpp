#include "relume/player/playback.h"

#include <algorithm>
#include <array>
#include <cstdio>
#include <optional>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "relume/cache_format/compact.h"
#include "relume/cache_format/format.h"
#include "relume/core/cli.h"
#include "relume/core/error.h"
#include "relume/core/frame_path.h"
#include "relume/core/log.h"
#include "relume/core/progress.h"
#include "relume/core/stopwatch.h"
#include "relume/core/write_queue.h"
#include "relume/player/trajectory.h"
#include "relume/scene/limits.h"
#include "relume/scene/scene.h"

namespace relume {

ImageRGB combinedImage(const Frame& frame, bool direct, bool indirect) {
    ImageRGB combined(frame.direct.width, frame.direct.height);
    for (size_t i = 0; i < combined.pixels.size(); ++i)
        combined.pixels[i] = (direct ? frame.direct.pixels[i] : glm::vec3(0.0f)) +
                             (indirect ? frame.indirect.pixels[i] : glm::vec3(0.0f));
    return combined;
}

std::string lightsAttribute(const std::vector<PunctualLight>& lights) {
    nlohmann::json set = nlohmann::json::array();
    for (const PunctualLight& l : lights) set.push_back(lightToJson(l));
    return set.dump();
}

FrameImages frameImages(Frame&& frame, bool direct, bool indirect) {
    FrameImages images;
    images.combined = combinedImage(frame, direct, indirect);
    images.direct = std::move(frame.direct);
    images.indirect = std::move(frame.indirect);
    images.hasDirect = direct;
    images.hasIndirect = indirect;
    return images;
}

std::vector<ExrLayer> frameLayers(const FrameImages& images) {
    std::vector<ExrLayer> layers = {{"", &images.combined}};
    if (images.hasDirect) layers.push_back({"direct", &images.direct});
    if (images.hasIndirect) layers.push_back({"indirect", &images.indirect});
    return layers;
}

std::map<std::string, std::string> frameAttributes(const std::string& renderer,
                                                   const std::string& cacheDir,
                                                   const std::vector<PunctualLight>& lights) {
    return {{"relume:renderer", renderer},
            {"relume:cache", cacheDir},
            {"relume:lights", lightsAttribute(lights)}};
}

std::string describeLight(const PunctualLight& l) {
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

std::vector<std::vector<PunctualLight>> framesToPlay(const CachePlayer& player,
                                                     const std::vector<std::string>& lightSpecs,
                                                     const std::string& trajectoryPath,
                                                     const std::string& cacheDir) {
    std::vector<std::vector<PunctualLight>> frames;
    if (!lightSpecs.empty()) {
        std::vector<PunctualLight> lights;
        if (lightSpecs.size() > kMaxLightsPerFrame)
            throw UsageError("--light", "at most " + std::to_string(kMaxLightsPerFrame) +
                                            " lights, got " + std::to_string(lightSpecs.size()));
        for (const auto& spec : lightSpecs) {
            lights.push_back(parseLightSpec(spec, "--light"));
            const std::string why = unusableLight(lights.back(), &player.scene());
            if (!why.empty()) throw UsageError("--light", why);
        }
        frames.push_back(lights);
        return frames;
    }
    if (!trajectoryPath.empty())
        frames = loadTrajectoryFrames(trajectoryPath);
    else
        for (const PunctualLight& l : player.keyLights()) frames.push_back({l});
    for (size_t i = 0; i < frames.size(); ++i)
        for (size_t j = 0; j < frames[i].size(); ++j) {
            const std::string why = unusableLight(frames[i][j], &player.scene());
            if (!why.empty())
                throw FileError(trajectoryPath.empty() ? cacheDir : trajectoryPath,
                                "frame " + std::to_string(i + 1) +
                                    (frames[i].size() > 1 ? " light " + std::to_string(j + 1) : ""),
                                why);
        }
    return frames;
}

namespace {

void logWhatPlays(const CachePlayer& player, const std::string& cacheDir,
                  const std::string& viewDescription) {
    const Camera& camera = player.camera();
    if (!viewDescription.empty())
        log::info(viewDescription);
    else
        log::info(
            fmt::format("{}: playing the cache's own camera (eye {:.4g}, {:.4g}, {:.4g}; "
                        "{:.3g} degrees vertical field of view); the scene file's cameras "
                        "are not used",
                        cacheDir, camera.eyeWorld.x, camera.eyeWorld.y, camera.eyeWorld.z,
                        glm::degrees(camera.yfovRad)));
    if (player.playsCompact()) {
        const cache::CompactHeader& h = player.compactFile()->view().header;
        log::info(fmt::format(
            "{}: playing the compact part (tolerance {:.3g} per tile; {} key frames checked: "
            "indirect RMSE at most {:.2g} of the mean); --exact for the full combine",
            player.compactFile()->path(), h.tolerance, h.checkFrames, h.checkWorstRelativeRmse));
    }
}

}  // namespace

PlaybackReport playFrames(const std::function<CachePlayer&()>& current,
                          const std::vector<std::vector<PunctualLight>>& frames,
                          const PlaybackOptions& options, const FrameRenderer& render) {
    const size_t first = options.first;
    const size_t last = options.last == 0 ? frames.size() : options.last;
    const std::string& output = options.output;
    const bool pattern = hasFrameField(output);
    if (last > first && !pattern)
        throw UsageError(
            "-o", "several frames need a pattern with one %d field, e.g. out/frame_%04d.exr");
    createParentDirectory(pattern ? formatFramePath(output, 0) : output);
    logWhatPlays(current(), options.cacheDir, options.viewDescription);

    const FrameRenderer renderFrame =
        render ? render : [&](size_t f, const std::vector<PunctualLight>& lights) {
            CachePlayer& player = current();
            if (options.noReuse) return player.renderNoReuse(static_cast<uint32_t>(f - 1));
            if (options.progressive) {
                ProgressiveOptions po;
                po.seed = f;  // each frame its own sample
                po.budgetSeconds = 1e-3 * options.budgetMs;
                return player.renderProgressive(lights, po);
            }
            return player.render(lights);
        };
    const size_t n = last - first + 1;
    // A bar on a terminal in place of the per-frame lines (which would
    // scroll it away); logs keep the per-frame lines.
    const bool bar = !options.quiet && n > 1 && cli::stderrIsTerminal();
    std::optional<Progress> progress;
    if (bar) progress.emplace("relume-player", n, "frames");
    setExrThreads(options.exrThreads);
    double total[4] = {0, 0, 0, 0}, writeSeconds = 0;
    uint64_t chunks = 0;
    double worstCoverage = 1.0;
    double fractionSum = 0, worstFraction = 1.0;  // weight fraction read (--budget-ms)
    size_t exactFrames = 0;
    const Stopwatch loop;
    // Frames are written in order by the queue's thread (or, with
    // --write-queue 0, here) while the next one renders.
    WriteQueue writer(options.queueDepth);
    for (size_t f = first; f <= last; ++f) {
        Frame frame = renderFrame(f, frames[f - 1]);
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
                log::warn("frame " + std::to_string(f) + ": light " + std::to_string(l + 1) + " (" +
                          describeLight(frames[f - 1][l]) + ") has only " +
                          fmt::format("{:.1f}", 100.0 * frame.coverage[l]) +
                          " % coverage: part of its light falls where no key could have shot "
                          "it, and is missing");
        }
        std::string path = pattern ? formatFramePath(output, static_cast<int>(f)) : output;
        std::map<std::string, std::string> attributes =
            frameAttributes(options.noReuse ? "relume-player (no reuse)" : "relume-player",
                            options.cacheDir, frames[f - 1]);
        attributes["relume:frame"] = std::to_string(f);
        attributes["relume:coverage"] = coverage;
        std::string progressLine;
        if (options.progressive) {
            attributes["relume:weight-fraction"] = fmt::format("{:.9g}", pass.weightFraction);
            attributes["relume:passes"] = std::to_string(pass.index + 1);
            progressLine = fmt::format(
                ", {} pass{}, read {:.1f} % of the weight mass ({} of {} trees){}", pass.index + 1,
                pass.index ? "es" : "", 100.0 * pass.weightFraction, pass.treesRead,
                pass.treesWeighted, pass.final ? ", exact" : ", the rest estimated");
        }
        if (!bar)
            log::info(fmt::format(
                "frame {} -> {}: {:.2f} ms (visibility {:.2f}, direct {:.2f}, "
                "combine {:.2f}, coverage {:.2f}), coverage {}{}",
                f, path,
                1e3 * (frame.timing.visibility + frame.timing.direct + frame.timing.combine +
                       frame.timing.coverage),
                1e3 * frame.timing.visibility, 1e3 * frame.timing.direct,
                1e3 * frame.timing.combine, 1e3 * frame.timing.coverage, coverage, progressLine));
        // The job owns its images: the next frame renders into new ones.
        auto images = std::make_shared<FrameImages>(
            frameImages(std::move(frame), options.useDirect, options.useIndirect));
        CachePlayer* player = &current();
        writer.push([&, f, player, images, path = std::move(path),
                     attributes = std::move(attributes)] {
            const Stopwatch write;
            const std::vector<ExrLayer> layers = frameLayers(*images);
            ExrWriteStats stats;
            if (options.queueDepth > 0)
                player->runInPool([&] { stats = writeExr(path, layers, attributes, options.exr); });
            else
                stats = writeExr(path, layers, attributes, options.exr);
            if (stats.clampedToHalfMax > 0)
                log::warn(
                    fmt::format("frame {}: {} value(s) beyond the half range clamped to "
                                "±65504 in {}",
                                f, stats.clampedToHalfMax, path));
            if (options.png)
                writePngPreview(withExtension(path, ".png"), images->combined, options.exposure);
            writeSeconds += write.seconds();
            if (progress) progress->advance();
        });
    }
    writer.finish();
    if (progress) progress->finish();
    const double loopSeconds = loop.seconds();
    PlaybackReport report;
    report.frames = n;
    report.worstCoverage = worstCoverage;
    report.firstPath = pattern ? formatFramePath(output, static_cast<int>(first)) : output;
    report.lastPath = pattern ? formatFramePath(output, static_cast<int>(last)) : output;
    std::fprintf(stderr, "relume-player: wrote %zu frame(s): %s%s%s\n", n, report.firstPath.c_str(),
                 n > 1 ? (" ... " + report.lastPath).c_str() : "",
                 options.png ? " (and .png previews)" : "");
    const CachePlayer& player = current();
    double compute = total[0] + total[1] + total[2] + total[3];
    const std::string combineText =
        player.playsCompact()
            ? std::string("combine from the compact part")
            : fmt::format("combine read {:.2f} GB/s",
                          total[2] > 0
                              ? static_cast<double>(chunks) * cache::kChunkBytes / total[2] * 1e-9
                              : 0.0);
    const std::string overlap =
        options.queueDepth > 0
            ? fmt::format("beside rendering, which waited {:.2f} s for it", writer.waitedSeconds())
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
        options.exr.half ? "half" : "float", exrCompressionName(options.exr.compression),
        overlap.c_str(), loopSeconds, 100.0 * worstCoverage);
    if (options.progressive)
        std::fprintf(stderr,
                     "relume-player: progressive, budget %.6g ms per frame: read %.1f %% of "
                     "the weight mass on average, %.1f %% at least; %zu of %zu frame(s) "
                     "exact\n",
                     options.budgetMs, 100.0 * fractionSum / static_cast<double>(n),
                     100.0 * worstFraction, exactFrames, n);
    return report;
}

}  // namespace relume
