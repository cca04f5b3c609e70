// Line plots as SVG text (relume-evaluate's RMSE and flicker per frame): axes
// with numeric ticks, a title, axis labels, a legend and one <polyline> per
// series. Labels are <text> elements (the viewer draws them), and the root
// element has a viewBox, so the plot scales to any size.
//
// Coordinates: x runs over the sample index, from xFirst (the x value of
// values[0]) to xFirst + n − 1 for the longest series; y runs from 0 (the
// bottom of the plot area) to the largest finite value over all series (its
// top). Non-finite values are left out of their polyline. Pure functions.
#pragma once

#include <string>
#include <vector>

namespace relume {

struct PlotSeries {
    std::string name;
    std::string colour;  // an SVG colour: "#cc1a1a"
    std::vector<double> values;
};

// The drawing's size (SVG user units, the viewBox) and the plot area's margins.
struct PlotLayout {
    double width = 760, height = 380;
    double left = 80, right = 150, top = 40, bottom = 56;  // the legend sits in the right margin
    double areaLeft() const { return left; }
    double areaRight() const { return width - right; }
    double areaTop() const { return top; }
    double areaBottom() const { return height - bottom; }
};

struct LinePlot {
    std::string title, xLabel, yLabel;
    std::vector<PlotSeries> series;
    double xFirst = 1;  // the x value of every series' first sample
    PlotLayout layout;
};

// The whole SVG document.
std::string svgLinePlot(const LinePlot& plot);

// Writes svgLinePlot(plot) to `path`; throws IoError.
void writeSvgLinePlot(const std::string& path, const LinePlot& plot);

// "Nice" tick values (1, 2 or 5 × 10^k apart) in [lo, hi], at most about
// `maxTicks` of them; lo and hi themselves only when they fall on the step.
std::vector<double> niceTicks(double lo, double hi, int maxTicks = 6);

// Escapes &, <, >, " and ' for SVG/XML text and attribute values.
std::string xmlEscape(const std::string& text);

}  // namespace relume
