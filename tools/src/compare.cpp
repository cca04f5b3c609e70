// relume-compare: RMSE, relative MSE, maximum error and temporal flicker
// between EXR images or sequences (compare.h has the definitions).
#include "relume/tools/compare.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <set>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "relume/core/cli.h"
#include "relume/core/error.h"
#include "relume/core/frame_path.h"

namespace relume {
namespace {

void requireSameSize(const ImageRGB& a, const ImageRGB& b) {
    if (a.width != b.width || a.height != b.height)
        throw std::invalid_argument(std::to_string(a.width) + "x" + std::to_string(a.height) +
                                    " against " + std::to_string(b.width) + "x" +
                                    std::to_string(b.height));
}

std::string layerLabel(const std::string& name) {
    return name.empty() ? "combined" : name;
}

struct LayerPair {
    std::string name;
    const ImageRGB* a;
    const ImageRGB* b;
};

// The layers present in both files (in the order: combined, then by name),
// optionally restricted to `wanted` (labels: "combined", "direct", ...).
std::vector<LayerPair> commonLayers(const std::map<std::string, ImageRGB>& a,
                                    const std::string& pathA,
                                    const std::map<std::string, ImageRGB>& b,
                                    const std::string& pathB,
                                    const std::vector<std::string>& wanted) {
    std::vector<LayerPair> out;
    for (const auto& [name, image] : a) {
        auto it = b.find(name);
        if (it == b.end()) continue;
        if (!wanted.empty() &&
            std::find(wanted.begin(), wanted.end(), layerLabel(name)) == wanted.end())
            continue;
        if (image.width != it->second.width || image.height != it->second.height)
            throw IoError(pathA, "layer " + layerLabel(name) + ": size " +
                                     std::to_string(image.width) + "x" +
                                     std::to_string(image.height) + " differs from " + pathB +
                                     "'s " + std::to_string(it->second.width) + "x" +
                                     std::to_string(it->second.height));
        out.push_back({name, &image, &it->second});
    }
    for (const std::string& w : wanted) {
        bool found = false;
        for (const auto& p : out) found = found || layerLabel(p.name) == w;
        if (!found)
            throw UsageError("--layers",
                             "layer '" + w + "' is not in both " + pathA + " and " + pathB);
    }
    if (out.empty()) throw IoError(pathA, "layers: none in common with " + pathB);
    return out;
}

std::vector<std::string> splitList(const std::string& text) {
    std::vector<std::string> items;
    size_t start = 0;
    while (start <= text.size()) {
        size_t comma = text.find(',', start);
        if (comma == std::string::npos) comma = text.size();
        if (comma > start) items.push_back(text.substr(start, comma - start));
        start = comma + 1;
    }
    return items;
}

std::map<std::string, ImageRGB> readImage(const std::string& path) {
    if (!std::filesystem::exists(path)) throw IoError(path, "file: cannot open (no such file)");
    return readExr(path);
}

nlohmann::json metricsJson(const ImageMetrics& m) {
    return {{"rmse", m.rmse},
            {"relativeMse", m.relativeMse},
            {"maxError", m.maxError},
            {"maxAt", {m.maxX, m.maxY}},
            {"worstShare0p1", m.worstShare0p1},
            {"worstShare1", m.worstShare1},
            {"meanRatio", m.meanRatio}};
}

void printHeader(bool sequence) {
    std::printf(
        "| %slayer | RMSE | relative MSE | max error | at pixel | worst 0.1 %% | worst 1 %% "
        "| mean ratio |\n",
        sequence ? "frame | " : "");
    std::printf("| %s--- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n",
                sequence ? "---: | " : "");
}

void printRow(const std::string& frame, const std::string& layer, const ImageMetrics& m) {
    std::printf("| %s%s | %.6e | %.6e | %.6e | %d,%d | %.4f | %.4f | %.5f |\n",
                frame.empty() ? "" : (frame + " | ").c_str(), layer.c_str(), m.rmse, m.relativeMse,
                m.maxError, m.maxX, m.maxY, m.worstShare0p1, m.worstShare1, m.meanRatio);
}

}  // namespace

ImageMetrics compareImages(const ImageRGB& a, const ImageRGB& b, double epsilon) {
    requireSameSize(a, b);
    ImageMetrics m;
    double squared = 0, relative = 0, sumA = 0, sumB = 0;
    std::vector<double> perPixel(a.pixels.size(), 0.0);
    for (int y = 0; y < a.height; ++y)
        for (int x = 0; x < a.width; ++x) {
            const glm::vec3& pa = a.at(x, y);
            const glm::vec3& pb = b.at(x, y);
            for (int c = 0; c < 3; ++c) {
                const double ref = static_cast<double>(pb[c]);
                const double d = static_cast<double>(pa[c]) - ref;
                squared += d * d;
                perPixel[static_cast<size_t>(y) * static_cast<size_t>(a.width) +
                         static_cast<size_t>(x)] += d * d;
                sumA += static_cast<double>(pa[c]), sumB += ref;
                relative += d * d / (ref * ref + epsilon);
                if (std::abs(d) > m.maxError || std::isnan(d)) {
                    m.maxError = std::isnan(d) ? std::nan("") : std::abs(d);
                    m.maxX = x, m.maxY = y;
                }
            }
        }
    const double n = 3.0 * static_cast<double>(a.pixels.size());
    if (n > 0) {
        m.rmse = std::sqrt(squared / n);
        m.relativeMse = relative / n;
    }
    if (sumB != 0) m.meanRatio = sumA / sumB;
    if (squared > 0 && !perPixel.empty()) {
        std::sort(perPixel.begin(), perPixel.end(), std::greater<double>());
        auto share = [&](double fraction) {
            const size_t count = std::max<size_t>(
                1, static_cast<size_t>(fraction * static_cast<double>(perPixel.size())));
            double top = 0;
            for (size_t i = 0; i < count; ++i) top += perPixel[i];
            return top / squared;
        };
        m.worstShare0p1 = share(0.001);
        m.worstShare1 = share(0.01);
    }
    return m;
}

void FlickerAccumulator::add(const ImageRGB& a, const ImageRGB& b) {
    requireSameSize(a, b);
    if (frames_ > 0 && (a.width != width_ || a.height != height_))
        throw std::invalid_argument(std::to_string(a.width) + "x" + std::to_string(a.height) +
                                    " after " + std::to_string(width_) + "x" +
                                    std::to_string(height_));
    std::vector<glm::vec3> error(a.pixels.size());
    for (size_t i = 0; i < error.size(); ++i) error[i] = a.pixels[i] - b.pixels[i];
    if (frames_ > 0) {
        double sum = 0;
        for (size_t i = 0; i < error.size(); ++i)
            for (int c = 0; c < 3; ++c)
                sum += std::abs(static_cast<double>(error[i][c]) -
                                static_cast<double>(previous_[i][c]));
        perFrame_.push_back(sum / (3.0 * static_cast<double>(error.size())));
    }
    width_ = a.width, height_ = a.height;
    previous_ = std::move(error);
    ++frames_;
}

double FlickerAccumulator::mean() const {
    if (perFrame_.empty()) return 0.0;
    double sum = 0;
    for (double f : perFrame_) sum += f;
    return sum / static_cast<double>(perFrame_.size());
}

FlickerSeries flickerPerFrame(const std::vector<const ImageRGB*>& a,
                              const std::vector<const ImageRGB*>& b) {
    if (a.size() != b.size())
        throw std::invalid_argument("temporalFlicker: sequences differ in length");
    FlickerAccumulator acc;
    for (size_t f = 0; f < a.size(); ++f) acc.add(*a[f], *b[f]);
    return {acc.perFrame(), acc.mean()};
}

double temporalFlicker(const std::vector<const ImageRGB*>& a,
                       const std::vector<const ImageRGB*>& b) {
    return flickerPerFrame(a, b).mean;
}

std::vector<int> framesOnDisk(const std::string& pattern) {
    if (!hasFrameField(pattern))
        throw UsageError(pattern, "not a frame pattern: it needs one field such as %04d");
    // The field's place in the file name: format a number no padding reaches.
    namespace fs = std::filesystem;
    const std::string probe = "987654321";
    const fs::path probePath = formatFramePath(pattern, 987654321);
    const std::string probeName = probePath.filename().string();
    const size_t at = probeName.find(probe);
    if (at == std::string::npos)
        throw UsageError(pattern, "the frame field must be in the file name, not a directory");
    const std::string prefix = probeName.substr(0, at),
                      suffix = probeName.substr(at + probe.size());
    const fs::path dir = probePath.parent_path().empty() ? fs::path(".") : probePath.parent_path();
    std::set<int> frames;
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(dir, ec)) {
        const std::string name = entry.path().filename().string();
        if (name.size() <= prefix.size() + suffix.size() ||
            name.compare(0, prefix.size(), prefix) != 0 ||
            name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0)
            continue;
        std::string digits =
            name.substr(prefix.size(), name.size() - prefix.size() - suffix.size());
        const size_t first = digits.find_first_not_of(' ');
        if (first == std::string::npos || digits.size() > 9 ||
            digits.find_first_not_of("0123456789", first) != std::string::npos)
            continue;
        const int frame = std::stoi(digits.substr(first));
        if (fs::path(formatFramePath(pattern, frame)).filename() == name) frames.insert(frame);
    }
    if (frames.empty())
        throw IoError(pattern,
                      ec ? "cannot list " + dir.string() + ": " + ec.message()
                         : "no frames: no file in " + dir.string() + " matches the pattern");
    return {frames.begin(), frames.end()};
}

int compareMain(int argc, const char* const* argv) {
    return cli::guardedMain("relume-compare", [&]() -> int {
        cli::Args args("relume-compare",
                       "Error of EXR image A against reference B, per layer present in both: RMSE, "
                       "relative MSE\n"
                       "(ε = 1e-4 by default) and maximum absolute error. With frame patterns "
                       "(a_%04d.exr) it\n"
                       "compares sequences frame by frame and adds the temporal flicker of A "
                       "against B: the mean\n"
                       "absolute frame-to-frame change of the error A − B.");
        args.positional("A", "the EXR measured (or a frame pattern such as out/frame_%04d.exr)");
        args.positional("B", "the reference EXR (or a frame pattern)");
        args.value("--layers", "LIST",
                   "only these layers: combined,direct,indirect (default: all in both)");
        args.value("--epsilon", "E", "ε of the relative MSE, (A−B)²/(B²+ε) (default 1e-4)");
        args.flag("--json", "print JSON instead of tables");
        if (!args.parse(argc, argv)) return 0;
        const std::string pathA = args.positionals()[0], pathB = args.positionals()[1];
        const double epsilon = args.number("--epsilon", kRelativeMseEpsilon);
        if (!(epsilon > 0)) throw UsageError("--epsilon", "must be > 0");
        const std::vector<std::string> wanted = splitList(args.get("--layers"));
        const bool json = args.has("--json");
        const bool sequenceA = hasFrameField(pathA), sequenceB = hasFrameField(pathB);
        if (sequenceA != sequenceB)
            throw UsageError(sequenceA ? pathB : pathA,
                             "give two frame patterns or two images, not one of each");

        if (!sequenceA) {
            const auto a = readImage(pathA);
            const auto b = readImage(pathB);
            nlohmann::json out = {{"a", pathA},
                                  {"b", pathB},
                                  {"epsilon", epsilon},
                                  {"layers", nlohmann::json::object()}};
            if (!json) printHeader(false);
            for (const LayerPair& p : commonLayers(a, pathA, b, pathB, wanted)) {
                ImageMetrics m = compareImages(*p.a, *p.b, epsilon);
                if (json)
                    out["layers"][layerLabel(p.name)] = metricsJson(m);
                else
                    printRow("", layerLabel(p.name), m);
            }
            if (json) std::printf("%s\n", out.dump(2).c_str());
            return 0;
        }

        const std::vector<int> frames = framesOnDisk(pathA);
        struct LayerTotals {
            double rmse = 0, relativeMse = 0, maxError = 0;
            FlickerAccumulator flicker;
        };
        std::map<std::string, LayerTotals> totals;
        std::vector<std::string> order;
        nlohmann::json out = {
            {"a", pathA}, {"b", pathB}, {"epsilon", epsilon}, {"frames", nlohmann::json::array()}};
        if (!json) printHeader(true);
        for (int f : frames) {
            const std::string fa = formatFramePath(pathA, f), fb = formatFramePath(pathB, f);
            if (!std::filesystem::exists(fb))
                throw IoError(fb, "frame " + std::to_string(f) + ": missing (" + fa + " has it)");
            const auto a = readImage(fa);
            const auto b = readImage(fb);
            const auto layers = commonLayers(a, fa, b, fb, wanted);
            if (order.empty())
                for (const auto& p : layers) order.push_back(p.name);
            if (layers.size() != order.size())
                throw IoError(fa, "layers: frame " + std::to_string(f) +
                                      " has other layers than frame " +
                                      std::to_string(frames.front()));
            nlohmann::json row = {{"frame", f}, {"layers", nlohmann::json::object()}};
            for (const LayerPair& p : layers) {
                ImageMetrics m = compareImages(*p.a, *p.b, epsilon);
                LayerTotals& t = totals[p.name];
                t.rmse += m.rmse, t.relativeMse += m.relativeMse,
                    t.maxError = std::max(t.maxError, m.maxError);
                try {
                    t.flicker.add(*p.a, *p.b);
                } catch (const std::invalid_argument& e) {
                    throw IoError(fa, "layer " + layerLabel(p.name) +
                                          ": size differs from earlier frames: " + e.what());
                }
                if (json)
                    row["layers"][layerLabel(p.name)] = metricsJson(m);
                else
                    printRow(std::to_string(f), layerLabel(p.name), m);
            }
            if (json) out["frames"].push_back(row);
        }
        const double n = static_cast<double>(frames.size());
        if (!json) {
            std::printf("\n%zu frames (%d..%d)\n\n", frames.size(), frames.front(), frames.back());
            std::printf("| layer | mean RMSE | mean relative MSE | max error | flicker |\n");
            std::printf("| --- | ---: | ---: | ---: | ---: |\n");
        }
        for (const std::string& name : order) {
            const LayerTotals& t = totals[name];
            if (json)
                out["summary"][layerLabel(name)] = {{"meanRmse", t.rmse / n},
                                                    {"meanRelativeMse", t.relativeMse / n},
                                                    {"maxError", t.maxError},
                                                    {"flicker", t.flicker.mean()}};
            else
                std::printf("| %s | %.6e | %.6e | %.6e | %.6e |\n", layerLabel(name).c_str(),
                            t.rmse / n, t.relativeMse / n, t.maxError, t.flicker.mean());
        }
        if (json) std::printf("%s\n", out.dump(2).c_str());
        return 0;
    });
}

}  // namespace relume
