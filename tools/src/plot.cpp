// SVG line plots (plot.h).
#include "relume/tools/plot.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "relume/core/error.h"
#include "relume/core/file.h"

namespace relume {
namespace {

// Coordinates with two decimals: exact enough for any screen, short text.
std::string num(double v) {
    return fmt::format("{:.2f}", v);
}

std::string tickLabel(double v) {
    return fmt::format("{:g}", std::abs(v) < 1e-300 ? 0.0 : v);
}

}  // namespace

std::string xmlEscape(const std::string& text) {
    std::string out;
    out.reserve(text.size());
    for (char c : text) {
        switch (c) {
            case '&':
                out += "&amp;";
                break;
            case '<':
                out += "&lt;";
                break;
            case '>':
                out += "&gt;";
                break;
            case '"':
                out += "&quot;";
                break;
            case '\'':
                out += "&apos;";
                break;
            default:
                out += c;
        }
    }
    return out;
}

std::vector<double> niceTicks(double lo, double hi, int maxTicks) {
    if (!(hi > lo) || !std::isfinite(lo) || !std::isfinite(hi)) return {lo};
    const double raw = (hi - lo) / std::max(1, maxTicks);
    const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
    const double r = raw / magnitude;
    const double step = (r <= 1 ? 1 : r <= 2 ? 2 : r <= 5 ? 5 : 10) * magnitude;
    std::vector<double> ticks;
    for (double k = std::ceil(lo / step - 1e-9); k <= std::floor(hi / step + 1e-9); k += 1)
        ticks.push_back(k * step);
    return ticks;
}

std::string svgLinePlot(const LinePlot& plot) {
    const PlotLayout& l = plot.layout;
    size_t n = 0;
    double yLo = 0, yHi = 0;
    for (const PlotSeries& s : plot.series) {
        n = std::max(n, s.values.size());
        for (double v : s.values)
            if (std::isfinite(v)) yLo = std::min(yLo, v), yHi = std::max(yHi, v);
    }
    if (!(yHi > yLo)) yHi = yLo + 1;
    const double xLo = plot.xFirst, xHi = plot.xFirst + static_cast<double>(n > 0 ? n - 1 : 0);
    const double areaW = l.areaRight() - l.areaLeft(), areaH = l.areaBottom() - l.areaTop();
    auto px = [&](double x) {
        return xHi > xLo ? l.areaLeft() + areaW * (x - xLo) / (xHi - xLo) : l.areaLeft();
    };
    auto py = [&](double y) { return l.areaBottom() - areaH * (y - yLo) / (yHi - yLo); };

    std::string svg = fmt::format(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
        "<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 {0} {1}\" width=\"{0}\" "
        "height=\"{1}\" font-family=\"sans-serif\" font-size=\"12\">\n"
        "<title>{2}</title>\n"
        "<rect x=\"0\" y=\"0\" width=\"{0}\" height=\"{1}\" fill=\"white\"/>\n"
        "<text class=\"title\" x=\"{3}\" y=\"{4}\" font-size=\"16\" "
        "font-weight=\"bold\">{2}</text>\n",
        num(l.width), num(l.height), xmlEscape(plot.title), num(l.areaLeft()),
        num(l.areaTop() - 14));

    // Grid lines and tick labels: y at nice values, x at nice whole numbers.
    std::vector<double> yTicks = niceTicks(yLo, yHi, 6), xTicks;
    for (double x : niceTicks(xLo, xHi, 10))
        if (x == std::round(x)) xTicks.push_back(x);
    if (xTicks.empty()) xTicks.push_back(xLo);
    svg += "<g class=\"grid\" stroke=\"#e6e6e6\" stroke-width=\"1\">\n";
    for (double y : yTicks)
        svg += fmt::format("<line x1=\"{0}\" y1=\"{1}\" x2=\"{2}\" y2=\"{1}\"/>\n",
                           num(l.areaLeft()), num(py(y)), num(l.areaRight()));
    svg += "</g>\n<g class=\"axes\" stroke=\"#404040\" stroke-width=\"1\">\n";
    svg += fmt::format("<line x1=\"{0}\" y1=\"{1}\" x2=\"{0}\" y2=\"{2}\"/>\n", num(l.areaLeft()),
                       num(l.areaTop()), num(l.areaBottom()));
    svg += fmt::format("<line x1=\"{0}\" y1=\"{2}\" x2=\"{1}\" y2=\"{2}\"/>\n", num(l.areaLeft()),
                       num(l.areaRight()), num(l.areaBottom()));
    for (double y : yTicks)
        svg += fmt::format("<line x1=\"{0}\" y1=\"{2}\" x2=\"{1}\" y2=\"{2}\"/>\n",
                           num(l.areaLeft() - 5), num(l.areaLeft()), num(py(y)));
    for (double x : xTicks)
        svg += fmt::format("<line x1=\"{0}\" y1=\"{1}\" x2=\"{0}\" y2=\"{2}\"/>\n", num(px(x)),
                           num(l.areaBottom()), num(l.areaBottom() + 5));
    svg += "</g>\n<g class=\"y-ticks\" fill=\"#404040\" text-anchor=\"end\">\n";
    for (double y : yTicks)
        svg += fmt::format("<text x=\"{}\" y=\"{}\">{}</text>\n", num(l.areaLeft() - 8),
                           num(py(y) + 4), tickLabel(y));
    svg += "</g>\n<g class=\"x-ticks\" fill=\"#404040\" text-anchor=\"middle\">\n";
    for (double x : xTicks)
        svg += fmt::format("<text x=\"{}\" y=\"{}\">{}</text>\n", num(px(x)),
                           num(l.areaBottom() + 19), tickLabel(x));
    svg += "</g>\n";
    svg += fmt::format(
        "<text class=\"x-label\" x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>\n",
        num((l.areaLeft() + l.areaRight()) / 2), num(l.areaBottom() + 40), xmlEscape(plot.xLabel));
    const double yLabelX = 18, yLabelY = (l.areaTop() + l.areaBottom()) / 2;
    svg += fmt::format(
        "<text class=\"y-label\" x=\"{0}\" y=\"{1}\" text-anchor=\"middle\" "
        "transform=\"rotate(-90 {0} {1})\">{2}</text>\n",
        num(yLabelX), num(yLabelY), xmlEscape(plot.yLabel));

    // The series, then the legend beside the plot area.
    for (const PlotSeries& s : plot.series) {
        std::string points;
        for (size_t i = 0; i < s.values.size(); ++i) {
            if (!std::isfinite(s.values[i])) continue;
            if (!points.empty()) points += ' ';
            points += num(px(xLo + static_cast<double>(i))) + "," + num(py(s.values[i]));
        }
        svg += fmt::format(
            "<polyline class=\"series\" data-name=\"{}\" fill=\"none\" stroke=\"{}\" "
            "stroke-width=\"1.5\" stroke-linejoin=\"round\" points=\"{}\"/>\n",
            xmlEscape(s.name), xmlEscape(s.colour), points);
    }
    svg += "<g class=\"legend\">\n";
    double legendY = l.areaTop() + 10;
    for (const PlotSeries& s : plot.series) {
        const double x = l.areaRight() + 16;
        svg += fmt::format(
            "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{}\" stroke-width=\"2\"/>\n",
            num(x), num(legendY), num(x + 22), num(legendY), xmlEscape(s.colour));
        svg += fmt::format("<text x=\"{}\" y=\"{}\">{}</text>\n", num(x + 28), num(legendY + 4),
                           xmlEscape(s.name));
        legendY += 20;
    }
    svg += "</g>\n</svg>\n";
    return svg;
}

void writeSvgLinePlot(const std::string& path, const LinePlot& plot) {
    // A temporary created exclusively, renamed: never through a link at PATH
    // (relume/core/file.h).
    writeFileAtomically(path, svgLinePlot(plot));
}

}  // namespace relume
