// The paper's evaluation (evaluation.h): parts A–D and the report's text.
#include "evaluation.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <sstream>

#include <fmt/format.h>

#include "relume/cache_format/reader.h"
#include "relume/core/cli.h"
#include "relume/core/error.h"
#include "relume/core/file.h"
#include "relume/core/image.h"
#include "relume/core/log.h"
#include "relume/core/parse.h"
#include "relume/core/stopwatch.h"
#include "relume/player/player.h"
#include "relume/precompute/precompute.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/scene.h"
#include "relume/tools/compare.h"
#include "relume/tools/inspect.h"
#include "relume/tools/plot.h"
#include "relume/tools/reference.h"
#include "relume/transport/keys.h"

namespace relume::evaluation {
namespace {

namespace fs = std::filesystem;

// Builds a cache of `keys` and returns its precompute seconds.
double build(const Context& c, const std::string& dir, const std::vector<Key>& keys, uint64_t seed,
             bool dependent) {
    PrecomputeSettings s;
    s.width = c.width, s.height = c.height, s.seed = seed, s.dependent = dependent,
    s.threads = c.threads;
    s.quiet = true, s.syncToDisk = false;
    s.clampDistance = defaultClampDistance(c.scene);
    fs::remove_all(dir);
    Stopwatch t;
    BuildSettings recorded = recordedSettings(s, keys, c.scenePath);
    recorded.program = "relume-evaluate";
    runPrecompute(c.scene, c.camera, keys, s, dir, recorded, false);
    return t.seconds();
}

std::vector<Key> withTrees(std::vector<Key> keys, uint32_t trees) {
    for (auto& k : keys) k.trees = trees;
    return keys;
}

// Indirect layers of every key frame: reuse or no reuse.
std::vector<ImageRGB> play(const std::string& cacheDir, int threads, bool reuse) {
    PlayerOptions o;
    o.threads = threads;
    CachePlayer player(cacheDir, o);
    std::vector<ImageRGB> frames;
    std::vector<PunctualLight> keys = player.keyLights();
    for (uint32_t k = 0; k < keys.size(); ++k)
        frames.push_back(reuse ? player.render({keys[k]}).indirect
                               : player.renderNoReuse(k).indirect);
    return frames;
}

// The flicker of a against ref, per frame and its mean (relume-compare's).
FlickerSeries flicker(const std::vector<ImageRGB>& a, const std::vector<ImageRGB>& ref) {
    std::vector<const ImageRGB*> pa, pr;
    for (size_t i = 0; i < a.size(); ++i) pa.push_back(&a[i]), pr.push_back(&ref[i]);
    return flickerPerFrame(pa, pr);
}

std::vector<double> rmsePerFrame(const std::vector<ImageRGB>& a, const std::vector<ImageRGB>& ref) {
    std::vector<double> r;
    for (size_t i = 0; i < a.size(); ++i) r.push_back(compareImages(a[i], ref[i]).rmse);
    return r;
}

double mean(const std::vector<double>& v, size_t from = 0) {
    double s = 0;
    for (size_t i = from; i < v.size(); ++i) s += v[i];
    return v.size() > from ? s / static_cast<double>(v.size() - from) : 0.0;
}

// One line per variant: independent, dependent, reuse.
LinePlot variantPlot(const std::string& title, const std::string& yLabel, double xFirst,
                     const std::vector<double>& independent, const std::vector<double>& dependent,
                     const std::vector<double>& reuse) {
    LinePlot p;
    p.title = title, p.xLabel = "frame", p.yLabel = yLabel, p.xFirst = xFirst;
    p.series = {{"independent", "#cc1a1a", independent},
                {"dependent", "#1a66e6", dependent},
                {"reuse", "#1a991a", reuse}};
    return p;
}

// Frames side by side, rows of variants: one PNG strip.
void strip(const std::string& path, const std::vector<std::vector<ImageRGB>>& rows,
           const std::vector<size_t>& frames) {
    const int w = rows[0][0].width, h = rows[0][0].height;
    ImageRGB img(w * static_cast<int>(frames.size()), h * static_cast<int>(rows.size()));
    // One exposure for all: the reference's 99th percentile maps to 0.8.
    std::vector<float> lum;
    for (size_t f : frames)
        for (const auto& p : rows.back()[f].pixels)
            lum.push_back(std::max(p.x, std::max(p.y, p.z)));
    std::nth_element(lum.begin(), lum.begin() + static_cast<long>(lum.size() * 99 / 100),
                     lum.end());
    float scale = 0.8f / std::max(lum[lum.size() * 99 / 100], 1e-12f);
    for (size_t r = 0; r < rows.size(); ++r)
        for (size_t i = 0; i < frames.size(); ++i)
            for (int y = 0; y < h; ++y)
                for (int x = 0; x < w; ++x)
                    img.at(static_cast<int>(i) * w + x, static_cast<int>(r) * h + y) =
                        rows[r][frames[i]].at(x, y) * scale;
    writePngPreview(path, img, 0.0f);
}

std::string sig4(double v) {
    return fmt::format("{:.4g}", v);
}

// ---- Part D helpers.

ImageRGB sum(const ImageRGB& a, const ImageRGB& b) {
    ImageRGB out = a;
    for (size_t i = 0; i < out.pixels.size(); ++i) out.pixels[i] += b.pixels[i];
    return out;
}

// The pixels of the strongest edges of `image`: the top `fraction` by the
// magnitude of the luminance gradient (central differences, borders left out).
std::vector<bool> strongestEdges(const ImageRGB& image, double fraction) {
    const int w = image.width, h = image.height;
    auto lum = [&](int x, int y) {
        const glm::vec3& p = image.at(x, y);
        return 0.2126 * static_cast<double>(p.x) + 0.7152 * static_cast<double>(p.y) +
               0.0722 * static_cast<double>(p.z);
    };
    std::vector<double> g(image.pixels.size(), -1.0);
    for (int y = 1; y + 1 < h; ++y)
        for (int x = 1; x + 1 < w; ++x) {
            const double gx = lum(x + 1, y) - lum(x - 1, y), gy = lum(x, y + 1) - lum(x, y - 1);
            g[static_cast<size_t>(y) * static_cast<size_t>(w) + static_cast<size_t>(x)] =
                std::sqrt(gx * gx + gy * gy);
        }
    std::vector<double> sorted = g;
    const size_t count =
        std::max<size_t>(1, static_cast<size_t>(fraction * static_cast<double>(g.size())));
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(count - 1), sorted.end(),
                     std::greater<double>());
    const double threshold = sorted[count - 1];
    std::vector<bool> edge(g.size());
    for (size_t i = 0; i < g.size(); ++i) edge[i] = g[i] >= threshold && g[i] > 0.0;
    return edge;
}

// The mean over pixels and channels.
double meanOf(const ImageRGB& image) {
    double s = 0;
    for (const glm::vec3& p : image.pixels) s += static_cast<double>(p.x + p.y + p.z);
    return s / (3.0 * static_cast<double>(image.pixels.size()));
}

// RMSE over the pixels `mask` (all channels).
double maskedRmse(const ImageRGB& a, const ImageRGB& b, const std::vector<bool>& mask) {
    double s = 0;
    size_t n = 0;
    for (size_t i = 0; i < a.pixels.size(); ++i) {
        if (!mask[i]) continue;
        const glm::vec3 d = a.pixels[i] - b.pixels[i];
        s += static_cast<double>(d.x * d.x + d.y * d.y + d.z * d.z);
        n += 3;
    }
    return n ? std::sqrt(s / static_cast<double>(n)) : 0.0;
}

// relume-reference's frame at `spp`, from `dir` when an earlier run left it
// there (same scene file name, resolution, spp, seed and frame), else rendered
// and kept. Seconds: the render's (0 when read).
ReferenceImage referenceFrame(const Context& c, const RayTracer& tracer, const std::string& dir,
                              const PunctualLight& light, size_t frame, int spp, uint64_t seed,
                              int width, int height) {
    const std::string path =
        fmt::format("{}/{}-{}x{}-spp{}-seed{}-frame{:04d}.exr", dir,
                    fs::path(c.scenePath).stem().string(), width, height, spp, seed, frame);
    ReferenceImage r;
    if (fs::exists(path)) {
        auto layers = readExr(path);
        if (layers.count("direct") && layers.count("indirect") && layers["direct"].width == width &&
            layers["direct"].height == height) {
            r.direct = layers["direct"], r.indirect = layers["indirect"];
            r.combined = sum(r.direct, r.indirect);
            return r;
        }
    }
    ReferenceSettings rs;
    rs.width = width, rs.height = height, rs.samplesPerPixel = spp, rs.seed = seed;
    rs.threads = c.threads, rs.quiet = true;
    r = renderReference(c.scene, tracer, c.camera, light, rs);
    fs::create_directories(dir);
    writeExr(path, {{"", &r.combined}, {"direct", &r.direct}, {"indirect", &r.indirect}});
    return r;
}

}  // namespace

// Part D: writes REPORT/equal-time.md.
void equalTime(const Context& c, const PartD& d) {
    const SceneLight& light = c.scene.light();
    const QualityPreset& final = *qualityPreset("final");
    std::vector<Key> keys = keysFromAnimation(light, light.frameTimes(), final.treesPerKey);
    std::vector<size_t> frames = d.frames;
    if (frames.empty()) frames = {1, (keys.size() + 1) / 2, keys.size()};
    for (size_t f : frames)
        if (f < 1 || f > keys.size())
            throw UsageError("--d-frames", fmt::format("frame {} is not among the animation's {}",
                                                       f, keys.size()));
    // relume: the whole animation, precompute, playback and file writing, timed together.
    std::printf("D: relume-precompute --quality final of %zu keys at %dx%d...\n", keys.size(),
                d.width, d.height);
    PrecomputeSettings s;
    s.width = d.width, s.height = d.height, s.threads = c.threads, s.quiet = true;
    s.samplesPerPixel = final.samplesPerPixel;
    s.clampDistance = final.clampFraction * c.scene.bounds.diagonal();
    s.compensationRays = final.compensationRays;
    s.stratified = final.stratified;
    s.discontinuity = final.discontinuity;
    const std::string cacheDir = c.scratch + "/d", framesDir = c.scratch + "/d-frames";
    fs::remove_all(cacheDir);
    fs::remove_all(framesDir);
    fs::create_directories(framesDir);
    BuildSettings recorded = recordedSettings(s, keys, c.scenePath);
    recorded.program = "relume-evaluate";
    recorded.directSamplesPerPixel = final.directSamplesPerPixel;
    const Stopwatch start;
    runPrecompute(c.scene, c.camera, keys, s, cacheDir, recorded, false);
    const double precomputeSeconds = start.seconds();
    std::vector<Frame> measured(frames.size());
    std::vector<std::vector<float>> measuredWeights(frames.size());
    {
        PlayerOptions o;
        o.threads = c.threads;
        CachePlayer player(cacheDir, o);
        const std::vector<PunctualLight> lights = player.keyLights();
        for (size_t i = 0; i < frames.size(); ++i)
            measuredWeights[i] = player.weights({lights[frames[i] - 1]});
        for (size_t k = 0; k < lights.size(); ++k) {
            Frame f = player.render({lights[k]});
            const ImageRGB combined = sum(f.direct, f.indirect);
            writeExr(fmt::format("{}/frame_{:04d}.exr", framesDir, k + 1),
                     {{"", &combined}, {"direct", &f.direct}, {"indirect", &f.indirect}});
            for (size_t i = 0; i < frames.size(); ++i)
                if (frames[i] == k + 1) measured[i] = std::move(f);
        }
    }
    const double totalSeconds = start.seconds();
    const double playSeconds = totalSeconds - precomputeSeconds;
    // The indirect mean's standard error from the trees' spread (outside the
    // timing): the mean is Σ_s m_s, m_s = W(s)·e(s) / (3 · pixels), and a key's
    // trees are independent draws of one distribution, so Var = Σ_k n_k · var_k,
    // var_k the sample variance of key k's m_s (stratified keys' trees are
    // negatively correlated: then this bounds it from above).
    std::vector<double> meanStandardError(frames.size(), 0.0);
    {
        PlayerOptions o;
        o.threads = c.threads;
        CachePlayer player(cacheDir, o);
        const std::vector<float> energies = player.measureTreeEnergies();
        const auto trees = player.reader().trees();
        const double pixels = 3.0 * static_cast<double>(d.width) * static_cast<double>(d.height);
        for (size_t i = 0; i < frames.size(); ++i) {
            const std::vector<float>& w = measuredWeights[i];
            std::vector<double> sum1(keys.size(), 0.0), sum2(keys.size(), 0.0);
            std::vector<uint64_t> count(keys.size(), 0);
            for (size_t t = 0; t < trees.size(); ++t) {
                double m = 0;
                for (size_t ch = 0; ch < 3; ++ch)
                    m += static_cast<double>(w[3 * t + ch]) *
                         static_cast<double>(energies[3 * t + ch]) / pixels;
                const uint32_t k = trees[t].keyIndex;
                sum1[k] += m, sum2[k] += m * m, ++count[k];
            }
            double variance = 0;
            for (size_t k = 0; k < keys.size(); ++k) {
                if (count[k] < 2) continue;
                const double n = static_cast<double>(count[k]);
                variance += n * std::max(0.0, sum2[k] - sum1[k] * sum1[k] / n) / (n - 1.0);
            }
            meanStandardError[i] = std::sqrt(variance);
        }
    }
    fs::remove_all(cacheDir);
    fs::remove_all(framesDir);

    RayTracer tracer(c.scene);
    std::ostringstream md;
    md << "# Final quality at equal time: " << fs::path(c.scenePath).filename().string()
       << "\n\nCommand: `" << d.command << "`"
       << "\n\n"
       << "relume: `relume-precompute --quality final` (" << keys.size() << " keys × "
       << final.treesPerKey << " trees, " << final.samplesPerPixel
       << " G-buffer samples per pixel, clamp " << 100.0 * static_cast<double>(final.clampFraction)
       << " % of the diagonal with " << final.compensationRays
       << " compensation rays, stratified emission, " << final.directSamplesPerPixel
       << " direct samples per pixel) of the whole animation at " << d.width << "×" << d.height
       << ", every frame played and written as EXR: **" << fmt::format("{:.1f}", totalSeconds)
       << " s** in all (precompute " << fmt::format("{:.1f}", precomputeSeconds)
       << " s, playback and writing " << fmt::format("{:.1f}", playSeconds) << " s for "
       << keys.size() << " frames), on " << (c.threads > 0 ? std::to_string(c.threads) : "all")
       << " threads.\n\n"
       << "Errors are against relume-reference at " << d.referenceSpp
       << " samples per pixel (seed 1); the path tracer's own rows are independent renders "
          "(seed 2) at fewer samples, with their times per frame. RMSE of the combined frame "
          "(W/(sr·m²), all channels); \"worst 0.1 %\" is the share of the indirect layer's "
          "squared error held by its worst 0.1 % of pixels; \"edges\" is the RMSE on the 10 % "
          "of pixels with the strongest gradient of the reference, over the frame's RMSE; the "
          "indirect mean's ± is one standard error of relume's estimate from the spread of its "
          "trees.\n\n"
       << "| frame | relume RMSE | relume direct RMSE | relume indirect RMSE | worst 0.1 % | "
          "indirect mean / reference | edges |";
    for (int spp : d.tracerSpp) md << " path tracer " << spp << " spp: RMSE (s) |";
    md << "\n| ---: | ---: | ---: | ---: | ---: | ---: | ---: |";
    for (size_t i = 0; i < d.tracerSpp.size(); ++i) md << " ---: |";
    md << "\n";
    bool rmseGoal = true, spotGoal = true, meanGoal = true;
    const bool has1024 =
        std::find(d.tracerSpp.begin(), d.tracerSpp.end(), 1024) != d.tracerSpp.end();
    double worstShare = 0, worstMean = 0;
    for (size_t i = 0; i < frames.size(); ++i) {
        const size_t f = frames[i];
        const PunctualLight& l = keys[f - 1].light;
        std::printf("D: frame %zu: reference at %d spp...\n", f, d.referenceSpp);
        const ReferenceImage ref =
            referenceFrame(c, tracer, d.referenceDir, l, f, d.referenceSpp, 1, d.width, d.height);
        const ImageRGB relume = sum(measured[i].direct, measured[i].indirect);
        const ImageMetrics all = compareImages(relume, ref.combined),
                           direct = compareImages(measured[i].direct, ref.direct),
                           indirect = compareImages(measured[i].indirect, ref.indirect);
        const std::vector<bool> edges = strongestEdges(ref.combined, 0.10);
        md << "| " << f << " | **" << sig4(all.rmse) << "** | " << sig4(direct.rmse) << " | "
           << sig4(indirect.rmse) << " | " << sig4(indirect.worstShare0p1) << " | "
           << fmt::format("{:.4f} ± {:.4f}", indirect.meanRatio,
                          meanStandardError[i] / meanOf(ref.indirect))
           << " | " << sig4(maskedRmse(relume, ref.combined, edges) / all.rmse) << " |";
        worstShare = std::max(worstShare, indirect.worstShare0p1);
        worstMean = std::max(worstMean, std::abs(indirect.meanRatio - 1.0));
        spotGoal = spotGoal && indirect.worstShare0p1 <= 0.03;
        meanGoal = meanGoal && std::abs(indirect.meanRatio - 1.0) <= 0.005;
        for (int spp : d.tracerSpp) {
            std::printf("D: frame %zu: path tracer at %d spp...\n", f, spp);
            ReferenceSettings rs;
            rs.width = d.width, rs.height = d.height, rs.samplesPerPixel = spp, rs.seed = 2;
            rs.threads = c.threads, rs.quiet = true;
            const ReferenceImage pt = renderReference(c.scene, tracer, c.camera, l, rs);
            const double e = compareImages(pt.combined, ref.combined).rmse;
            md << " " << sig4(e) << " (" << fmt::format("{:.2f}", pt.seconds) << ") |";
            if (spp == 1024 && all.rmse > e) rmseGoal = false;
        }
        md << "\n";
    }
    md << "\nGoals: the animation in under 80 s (" << fmt::format("{:.1f}", totalSeconds)
       << " s: " << (totalSeconds < 80.0 ? "met" : "not met")
       << "); every measured frame's RMSE no larger than the path tracer's at 1024 spp ("
       << (!has1024   ? "not measured: no 1024-spp row"
           : rmseGoal ? "met"
                      : "not met")
       << "); the worst 0.1 % of pixels hold at most 3 % of the indirect squared error (worst "
       << fmt::format("{:.1f}", 100.0 * worstShare) << " %: " << (spotGoal ? "met" : "not met")
       << "); the indirect mean within 0.5 % of the reference's (worst "
       << fmt::format("{:.2f}", 100.0 * worstMean) << " % off: " << (meanGoal ? "met" : "not met")
       << ").\n";
    writeFileAtomically(c.out + "/equal-time.md", md.str());  // never through a link there
    std::printf("wrote %s/equal-time.md\n", c.out.c_str());
}

std::vector<long> positiveList(const char* flag, const std::string& text) {
    std::vector<long> out;
    std::stringstream in(text);
    std::string item;
    while (std::getline(in, item, ',')) {
        char* end = nullptr;
        const long v = std::strtol(item.c_str(), &end, 10);
        if (item.empty() || *end != '\0' || v < 1 || v > 1000000)
            throw UsageError(flag,
                             "expected a comma-separated list of positive integers, "
                             "got '" +
                                 text + "'");
        out.push_back(v);
    }
    if (out.empty()) throw UsageError(flag, "expected at least one value");
    return out;
}

namespace {

// `count` keys spread evenly along the light's animation, one tree each.
std::vector<Key> keysAlong(const SceneLight& light, size_t count) {
    return keysAlongAnimation(light, count, 1);
}

}  // namespace

void writeReportHeader(const Context& c, size_t frames, uint32_t refTrees, int seeds,
                       std::ostream& md) {
    md << "# relume evaluation: " << fs::path(c.scenePath).filename().string() << "\n\n"
       << "Command: `relume-evaluate " << c.scenePath << " -o " << c.out << " --resolution "
       << c.width << "x" << c.height << " --frames " << frames << " --reference-trees " << refTrees
       << " --seeds " << seeds << "`. "
       << "All errors are on the indirect layer (the direct layer is computed exactly on the "
          "G-buffer in every "
          "variant), in W/(sr·m²), at "
       << c.width << "×" << c.height
       << " with 1 G-buffer sample per pixel, split 10, the default clamp.\n\n";
}

void figures(const Context& c, const SceneLight& light, std::ostream& md) {
    std::printf("A: 10-key animation...\n");
    auto keys = keysAlong(light, 10);
    build(c, c.scratch + "/a1", keys, 1, false);
    build(c, c.scratch + "/a100", withTrees(keys, 100), 2, false);
    auto noReuse = play(c.scratch + "/a1", c.threads, false);
    auto reuse = play(c.scratch + "/a1", c.threads, true);
    auto reference = play(c.scratch + "/a100", c.threads, false);
    std::vector<size_t> all(10);
    for (size_t i = 0; i < 10; ++i) all[i] = i;
    strip(c.out + "/figure-4-6-strip.png", {noReuse, reuse, reference}, all);
    auto r0 = rmsePerFrame(noReuse, reference), r1 = rmsePerFrame(reuse, reference);
    md << "## A. The paper's figures 4–6: 10 keys, one tree per key\n\n"
       << "![rows: no reuse, reuse, reference (100 trees per key, no reuse); columns: "
          "frames 1–10]"
          "(figure-4-6-strip.png)\n\nRows: without reuse, with reuse, the reference of 100 "
          "trees per key. "
          "One exposure for all.\n\n| frame | RMSE without reuse | RMSE with reuse | ratio "
          "|\n| --- | --- | --- | --- |\n";
    for (size_t i = 0; i < 10; ++i)
        md << "| " << i + 1 << " | " << sig4(r0[i]) << " | " << sig4(r1[i]) << " | "
           << sig4(r1[i] / r0[i]) << " |\n";
    md << "| mean | " << sig4(mean(r0)) << " | " << sig4(mean(r1)) << " | **"
       << sig4(mean(r1) / mean(r0)) << "** |\n\n";
}

void equalPrecomputeTime(const Context& c, const SceneLight& light, size_t frames,
                         uint32_t refTrees, std::ostream& md) {
    std::printf("B: %zu-frame comparison...\n", frames);
    auto keys = keysAlong(light, frames);
    double tIndependent = build(c, c.scratch + "/b-ind", keys, 11, false);
    double tDependent = build(c, c.scratch + "/b-dep", keys, 12, true);
    double tReference = build(c, c.scratch + "/b-ref", withTrees(keys, refTrees), 13, false);
    auto independent = play(c.scratch + "/b-ind", c.threads, false);
    auto dependent = play(c.scratch + "/b-dep", c.threads, false);
    auto reuse = play(c.scratch + "/b-ind", c.threads, true);
    // The reference combines all its trees with reuse: unbiased (part C
    // checks it), and with refTrees × frames trees far less noisy than
    // a no-reuse reference of refTrees per frame, whose own
    // frame-to-frame noise would otherwise dominate the flicker.
    auto reference = play(c.scratch + "/b-ref", c.threads, true);
    fs::remove_all(c.scratch + "/b-ref");
    auto ri = rmsePerFrame(independent, reference), rd = rmsePerFrame(dependent, reference),
         rr = rmsePerFrame(reuse, reference);
    const FlickerSeries fi = flicker(independent, reference), fd = flicker(dependent, reference),
                        fr = flicker(reuse, reference);
    writeSvgLinePlot(c.out + "/rmse-per-frame.svg",
                     variantPlot("RMSE per frame", "RMSE of the indirect layer", 1, ri, rd, rr));
    writeSvgLinePlot(c.out + "/flicker-per-frame.svg",
                     variantPlot("Flicker per frame", "mean |e(f) − e(f−1)|", 2, fi.perFrame,
                                 fd.perFrame, fr.perFrame));
    std::vector<size_t> some;
    for (size_t i = 0; i < frames; i += std::max<size_t>(1, frames / 8)) some.push_back(i);
    strip(c.out + "/comparison-strip.png", {independent, dependent, reuse, reference}, some);
    const double flI = fi.mean, flD = fd.mean, flR = fr.mean;
    md << "## B. " << frames << " frames at equal precompute time\n\n"
       << "One tree per key for every variant (independent and reuse share one cache; "
          "dependent sampling has its "
          "own, of the same size). Precompute seconds: independent "
       << sig4(tIndependent) << ", dependent " << sig4(tDependent) << "; the reference ("
       << refTrees << " trees per key, all " << refTrees * frames
       << " trees combined with reuse, which part C checks for bias) " << sig4(tReference)
       << ".\n\n"
       << "| variant | mean RMSE | RMSE / independent | flicker | flicker / independent "
          "|\n| --- | --- | --- | --- | --- |\n"
       << "| independent sampling | " << sig4(mean(ri)) << " | 1 | " << sig4(flI) << " | 1 |\n"
       << "| dependent sampling | " << sig4(mean(rd)) << " | " << sig4(mean(rd) / mean(ri)) << " | "
       << sig4(flD) << " | " << sig4(flD / flI) << " |\n"
       << "| reuse | " << sig4(mean(rr)) << " | **" << sig4(mean(rr) / mean(ri)) << "** | "
       << sig4(flR) << " | **" << sig4(flR / flI) << "** |\n\n"
       << "Goals: reuse's RMSE at most a third of independent sampling's ("
       << (mean(rr) / mean(ri) <= 1.0 / 3.0 ? "met" : "not met")
       << "), its flicker at most a tenth (" << (flR / flI <= 0.1 ? "met" : "not met") << ").\n\n"
       << "![RMSE per frame](rmse-per-frame.svg)\n\n![flicker per "
          "frame](flicker-per-frame.svg)\n\n"
       << "![rows: independent, dependent, reuse, reference](comparison-strip.png)\n\n"
       << "Rows of the strip: independent, dependent, reuse, reference; every "
       << std::max<size_t>(1, frames / 8) << "th frame.\n\n";
}

void biasCheck(const Context& c, const SceneLight& light, size_t frames, int seeds, bool pathTracer,
               std::ostream& md) {
    std::printf("C: bias check...\n");
    auto keys = keysAlong(light, frames);
    std::vector<size_t> checkFrames = {0, frames / 4, frames / 2};
    std::vector<double> reuseMean(checkFrames.size(), 0.0), reuseSquares(checkFrames.size(), 0.0),
        noReuseMean(checkFrames.size(), 0.0), tracedMean(checkFrames.size(), 0.0);
    auto energy = [](const ImageRGB& img) {
        double s = 0;
        for (const auto& p : img.pixels) s += static_cast<double>(p.x + p.y + p.z);
        return s / (3.0 * static_cast<double>(img.pixels.size()));
    };
    for (int s = 0; s < seeds; ++s) {
        build(c, c.scratch + "/c", keys, 100 + static_cast<uint64_t>(s), false);
        PlayerOptions o;
        o.threads = c.threads;
        CachePlayer player(c.scratch + "/c", o);
        auto lights = player.keyLights();
        for (size_t i = 0; i < checkFrames.size(); ++i) {
            double e = energy(player.render({lights[checkFrames[i]]}).indirect);
            reuseMean[i] += e / seeds;
            reuseSquares[i] += e * e / seeds;
        }
    }
    std::vector<Key> refKeys;
    for (size_t f : checkFrames) refKeys.push_back(keys[f]);
    build(c, c.scratch + "/c-ref", withTrees(refKeys, 400), 7, false);
    {
        PlayerOptions o;
        o.threads = c.threads;
        CachePlayer player(c.scratch + "/c-ref", o);
        for (size_t i = 0; i < checkFrames.size(); ++i)
            noReuseMean[i] = energy(player.renderNoReuse(static_cast<uint32_t>(i)).indirect);
    }
    const bool traced = pathTracer;
    if (traced) {
        RayTracer tracer(c.scene);
        ReferenceSettings rs;
        rs.width = c.width, rs.height = c.height, rs.samplesPerPixel = 256, rs.quiet = true,
        rs.threads = c.threads;
        for (size_t i = 0; i < checkFrames.size(); ++i)
            tracedMean[i] =
                energy(renderReference(c.scene, tracer, c.camera, keys[checkFrames[i]].light, rs)
                           .indirect);
    }
    md << "## C. Bias check\n\nMean indirect radiance of the image: reuse (1 tree per key, "
          "averaged over "
       << seeds
       << " seeds, ± one standard error of that mean: single reuse estimates are "
          "heavy-tailed), no reuse (400 trees "
          "at that key), and relume-reference's path-traced indirect layer (256 spp; it "
          "has no clamp, which the VPL "
          "estimates have: the default clamp removes about 0.3 % in "
          "cornell-moving-light).\n\n"
          "| frame | reuse | no reuse | path tracer | reuse / no reuse | no reuse / path "
          "tracer |\n"
          "| --- | --- | --- | --- | --- | --- |\n";
    for (size_t i = 0; i < checkFrames.size(); ++i) {
        double se =
            std::sqrt(std::max(0.0, reuseSquares[i] - reuseMean[i] * reuseMean[i]) / (seeds - 1));
        md << "| " << checkFrames[i] + 1 << " | " << sig4(reuseMean[i]) << " ± " << sig4(se)
           << " | " << sig4(noReuseMean[i]) << " | " << (traced ? sig4(tracedMean[i]) : "—")
           << " | " << sig4(reuseMean[i] / noReuseMean[i]) << " | "
           << (traced ? sig4(noReuseMean[i] / tracedMean[i]) : "—") << " |\n";
    }
    md << "\n";
}

}  // namespace relume::evaluation
