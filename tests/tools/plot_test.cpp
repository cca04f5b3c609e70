// The SVG line plots of relume-evaluate: structure, labels and the mapping of
// values into the plot area.
#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <glm/glm.hpp>

#include "relume/tools/plot.h"

using namespace relume;

namespace {

size_t count(const std::string& text, const std::string& what) {
    size_t n = 0;
    for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
    return n;
}

// The "points" attribute of every polyline, parsed.
std::vector<std::vector<glm::dvec2>> polylines(const std::string& svg) {
    std::vector<std::vector<glm::dvec2>> lines;
    for (size_t at = svg.find("<polyline"); at != std::string::npos;
         at = svg.find("<polyline", at + 1)) {
        const size_t begin = svg.find("points=\"", at) + 8, end = svg.find('"', begin);
        std::vector<glm::dvec2> points;
        const std::string text = svg.substr(begin, end - begin);
        size_t i = 0;
        while (i < text.size()) {
            size_t used = 0;
            const double x = std::stod(text.substr(i), &used);
            i += used + 1;  // the comma
            const double y = std::stod(text.substr(i), &used);
            i += used + 1;  // the space
            points.emplace_back(x, y);
        }
        lines.push_back(points);
    }
    return lines;
}

LinePlot examplePlot() {
    LinePlot p;
    p.title = "RMSE per frame";
    p.xLabel = "frame";
    p.yLabel = "RMSE of the indirect layer";
    p.series = {{"independent", "#cc1a1a", {0.5, 0.2, 0.8, 0.4, 0.3}},
                {"reuse", "#1a991a", {0.1, 0.05, 0.1, 0.02, 0.04}}};
    return p;
}

}  // namespace

TEST(SvgPlot, HasTitleAxesLabelsAndAViewBox) {
    const LinePlot p = examplePlot();
    const std::string svg = svgLinePlot(p);
    EXPECT_EQ(svg.rfind("<?xml", 0), 0u);
    EXPECT_EQ(count(svg, "<svg "), 1u);
    EXPECT_EQ(svg.substr(svg.size() - 7), "</svg>\n");
    EXPECT_NE(svg.find("viewBox=\"0 0 760.00 380.00\""), std::string::npos);
    EXPECT_NE(svg.find(">RMSE per frame</text>"), std::string::npos);
    EXPECT_NE(svg.find(">frame</text>"), std::string::npos);
    EXPECT_NE(svg.find(">RMSE of the indirect layer</text>"), std::string::npos);
    // Tick labels are numbers drawn as text: 0 at the bottom, frames 1..5 along x.
    EXPECT_NE(svg.find(">0</text>"), std::string::npos);
    EXPECT_NE(svg.find(">0.8</text>"), std::string::npos);
    for (const char* frame : {">1</text>", ">3</text>", ">5</text>"})
        EXPECT_NE(svg.find(frame), std::string::npos) << frame;
    // The legend names every series.
    EXPECT_NE(svg.find(">independent</text>"), std::string::npos);
    EXPECT_NE(svg.find(">reuse</text>"), std::string::npos);
    // Balanced elements.
    EXPECT_EQ(count(svg, "<text"), count(svg, "</text>"));
    EXPECT_EQ(count(svg, "<g "), count(svg, "</g>"));
}

TEST(SvgPlot, OnePolylinePerSeriesWithEveryPoint) {
    const LinePlot p = examplePlot();
    const auto lines = polylines(svgLinePlot(p));
    ASSERT_EQ(lines.size(), p.series.size());
    for (size_t s = 0; s < lines.size(); ++s)
        EXPECT_EQ(lines[s].size(), p.series[s].values.size()) << s;
}

TEST(SvgPlot, ValuesScaleIntoThePlotArea) {
    const LinePlot p = examplePlot();
    const PlotLayout& l = p.layout;
    const auto lines = polylines(svgLinePlot(p));
    ASSERT_EQ(lines.size(), 2u);
    // The largest value (0.8, third point of the first series) is at the top,
    // 0 would be at the bottom, and the others in proportion between.
    EXPECT_NEAR(lines[0][2].y, l.areaTop(), 0.01);
    EXPECT_NEAR(lines[0][3].y, l.areaBottom() - 0.5 * (l.areaBottom() - l.areaTop()), 0.01);
    for (const auto& line : lines)
        for (const glm::dvec2& q : line) {
            EXPECT_GE(q.y, l.areaTop() - 0.01);
            EXPECT_LE(q.y, l.areaBottom() + 0.01);
            EXPECT_GE(q.x, l.areaLeft() - 0.01);
            EXPECT_LE(q.x, l.areaRight() + 0.01);
        }
    // The first sample on the left edge, the last on the right, evenly spaced.
    EXPECT_NEAR(lines[0].front().x, l.areaLeft(), 0.01);
    EXPECT_NEAR(lines[0].back().x, l.areaRight(), 0.01);
    EXPECT_NEAR(lines[0][1].x - lines[0][0].x, (l.areaRight() - l.areaLeft()) / 4, 0.01);
    // Inside the viewBox.
    EXPECT_GT(l.areaTop(), 0);
    EXPECT_LT(l.areaBottom(), l.height);
    EXPECT_LT(l.areaRight(), l.width);
}

TEST(SvgPlot, NonFiniteValuesAreLeftOutAndTextIsEscaped) {
    LinePlot p;
    p.title = "a < b & \"c\"";
    p.xFirst = 2;
    p.series = {{"x<y", "#000000", {1.0, std::nan(""), 2.0, INFINITY}}};
    const std::string svg = svgLinePlot(p);
    EXPECT_NE(svg.find(">a &lt; b &amp; &quot;c&quot;</text>"), std::string::npos) << svg;
    EXPECT_NE(svg.find(">x&lt;y</text>"), std::string::npos);
    const auto lines = polylines(svg);
    ASSERT_EQ(lines.size(), 1u);
    ASSERT_EQ(lines[0].size(), 2u);
    EXPECT_NEAR(lines[0][1].y, p.layout.areaTop(), 0.01);  // 2 is the largest finite value
    // x runs from xFirst = 2: ticks 2..5, no 1.
    const size_t xTicks = svg.find("class=\"x-ticks\"");
    ASSERT_NE(xTicks, std::string::npos);
    const std::string x = svg.substr(xTicks, svg.find("</g>", xTicks) - xTicks);
    EXPECT_NE(x.find(">2</text>"), std::string::npos) << x;
    EXPECT_NE(x.find(">5</text>"), std::string::npos) << x;
    EXPECT_EQ(x.find(">1</text>"), std::string::npos) << x;
}

TEST(SvgPlot, AllZeroAndEmptySeriesStillMakeAPlot) {
    LinePlot p;
    p.series = {{"zero", "#000000", {0.0, 0.0, 0.0}}, {"empty", "#000000", {}}};
    const auto lines = polylines(svgLinePlot(p));
    ASSERT_EQ(lines.size(), 2u);
    for (const glm::dvec2& q : lines[0]) EXPECT_NEAR(q.y, p.layout.areaBottom(), 0.01);
    EXPECT_TRUE(lines[1].empty());
}

TEST(SvgPlot, NiceTicks) {
    auto expectTicks = [](const std::vector<double>& got, const std::vector<double>& want) {
        ASSERT_EQ(got.size(), want.size());
        for (size_t i = 0; i < got.size(); ++i) EXPECT_NEAR(got[i], want[i], 1e-12) << i;
    };
    expectTicks(niceTicks(0, 1, 5), {0, 0.2, 0.4, 0.6, 0.8, 1});
    expectTicks(niceTicks(1, 100, 10), {10, 20, 30, 40, 50, 60, 70, 80, 90, 100});
    expectTicks(niceTicks(0, 0.0035, 6), {0, 0.001, 0.002, 0.003});
    expectTicks(niceTicks(3, 3), {3});
}
