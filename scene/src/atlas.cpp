#include "relume/scene/atlas.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>
#include <tuple>
#include <utility>

#include <fmt/format.h>

#include "relume/scene/lightmap.h"
#include "relume/scene/scene.h"

namespace relume {

namespace {

using glm::dvec2;
using glm::dvec3;

constexpr uint32_t kNone = 0xFFFFFFFFu;
constexpr uint32_t kTile = 32;  // both atlas sides are multiples of this

// The bits of f with −0 made +0, so that equal values weld.
uint32_t bitsOf(float f) {
    f += 0.0f;
    uint32_t b;
    std::memcpy(&b, &f, sizeof b);
    return b;
}

// A vertex's weld key: position bits, then UV bits (0 when UVs are not compared).
using Key = std::array<uint32_t, 5>;

// Welded vertex ids: vertices with equal keys get the same id.
std::vector<uint32_t> weld(const std::vector<Key>& keys) {
    std::vector<uint32_t> order(keys.size());
    std::iota(order.begin(), order.end(), 0u);
    std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) {
        return keys[a] < keys[b] || (keys[a] == keys[b] && a < b);
    });
    std::vector<uint32_t> id(keys.size());
    uint32_t next = 0;
    for (size_t i = 0; i < order.size(); ++i) {
        if (i > 0 && keys[order[i]] != keys[order[i - 1]]) ++next;
        id[order[i]] = next;
    }
    return id;
}

// Triangles sharing an edge of welded vertices (non-manifold edges link all
// their triangles), as compressed rows: the neighbours of t are
// tris[start[t] .. start[t + 1]).
struct Adjacency {
    std::vector<uint32_t> start, tris;
};

Adjacency adjacencyOf(const std::vector<uint32_t>& vertexId, uint32_t triangles) {
    std::vector<std::pair<uint64_t, uint32_t>> edges;  // (lower id << 32 | higher id, triangle)
    edges.reserve(3 * static_cast<size_t>(triangles));
    for (uint32_t t = 0; t < triangles; ++t)
        for (int e = 0; e < 3; ++e) {
            const uint32_t a = vertexId[3 * static_cast<size_t>(t) + e];
            const uint32_t b = vertexId[3 * static_cast<size_t>(t) + (e + 1) % 3];
            if (a == b) continue;  // a collapsed edge connects nothing
            edges.emplace_back(static_cast<uint64_t>(std::min(a, b)) << 32 | std::max(a, b), t);
        }
    std::sort(edges.begin(), edges.end());
    std::vector<std::pair<uint32_t, uint32_t>> links;
    for (size_t i = 0; i < edges.size();) {
        size_t j = i;
        while (j < edges.size() && edges[j].first == edges[i].first) ++j;
        for (size_t a = i; a < j; ++a)
            for (size_t b = i; b < j; ++b)
                if (edges[a].second != edges[b].second)
                    links.emplace_back(edges[a].second, edges[b].second);
        i = j;
    }
    std::sort(links.begin(), links.end());
    links.erase(std::unique(links.begin(), links.end()), links.end());
    Adjacency adj;
    adj.start.assign(static_cast<size_t>(triangles) + 1, 0);
    for (const auto& l : links) ++adj.start[l.first + 1];
    for (uint32_t t = 0; t < triangles; ++t) adj.start[t + 1] += adj.start[t];
    adj.tris.reserve(links.size());
    for (const auto& l : links) adj.tris.push_back(l.second);  // sorted by first: in row order
    return adj;
}

std::string num(double v) {
    return fmt::format("{:g}", v);
}

// Convex hull (counter-clockwise, no repeated points) of `points`: Andrew's
// monotone chain.
std::vector<dvec2> convexHull(std::vector<dvec2> points) {
    std::sort(points.begin(), points.end(), [](const dvec2& a, const dvec2& b) {
        return a.x < b.x || (a.x == b.x && a.y < b.y);
    });
    points.erase(std::unique(points.begin(), points.end()), points.end());
    if (points.size() < 3) return points;
    auto turn = [](const dvec2& o, const dvec2& a, const dvec2& b) {
        return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
    };
    std::vector<dvec2> hull(2 * points.size());
    size_t k = 0;
    for (size_t i = 0; i < points.size(); ++i) {
        while (k >= 2 && turn(hull[k - 2], hull[k - 1], points[i]) <= 0) --k;
        hull[k++] = points[i];
    }
    for (size_t i = points.size() - 1, lower = k + 1; i-- > 0;) {
        while (k >= lower && turn(hull[k - 2], hull[k - 1], points[i]) <= 0) --k;
        hull[k++] = points[i];
    }
    hull.resize(k - 1);
    return hull;
}

uint64_t roundUpToTile(uint64_t v) {
    return (std::max<uint64_t>(v, 1) + kTile - 1) / kTile * kTile;
}

// Charts packed at one texel size.
struct Packing {
    uint64_t width = 0, height = 0;               // texels, multiples of kTile
    std::vector<std::array<uint64_t, 2>> origin;  // per chart, its rectangle's top-left texel
    bool fitsSides() const { return width <= kMaxLightmapSide && height <= kMaxLightmapSide; }
    double texels() const { return static_cast<double>(width) * static_cast<double>(height); }
};

// Shelf packing of the charts' rectangles, ceil(extent / texelSize) (at least 1)
// + 2 · padding texels a side, tallest first, into the most compact of a
// few widths around √(total rectangle area): the atlas about square.
Packing pack(const std::vector<dvec2>& extent, double texelSize, uint32_t padding) {
    const size_t charts = extent.size();
    const double margin = 2.0 * padding;
    constexpr double kHuge = 1e12;  // texels: far beyond any side, no overflow below
    std::vector<std::array<uint64_t, 2>> size(charts);
    double area = 0;  // texels²
    uint64_t widest = 0;
    for (size_t c = 0; c < charts; ++c) {
        for (int a = 0; a < 2; ++a) {
            const double texels =
                std::min(std::max(std::ceil(extent[c][a] / texelSize), 1.0), kHuge);
            size[c][a] = static_cast<uint64_t>(texels + margin);
        }
        area += static_cast<double>(size[c][0]) * static_cast<double>(size[c][1]);
        widest = std::max(widest, size[c][0]);
    }
    std::vector<uint32_t> order(charts);
    std::iota(order.begin(), order.end(), 0u);
    std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) {
        if (size[a][1] != size[b][1]) return size[a][1] > size[b][1];
        if (size[a][0] != size[b][0]) return size[a][0] > size[b][0];
        return a < b;
    });
    auto shelves = [&](uint64_t width, std::vector<std::array<uint64_t, 2>>* origin) {
        uint64_t x = 0, y = 0, shelf = 0;
        for (const uint32_t c : order) {
            if (x + size[c][0] > width) {
                y += shelf;
                x = 0;
                shelf = 0;
            }
            if (origin) (*origin)[c] = {x, y};
            x += size[c][0];
            shelf = std::max(shelf, size[c][1]);  // the shelf's first chart: its tallest
        }
        return y + shelf;
    };
    Packing best;
    bool found = false;
    const double side = std::min(std::sqrt(area), kHuge);
    for (int step = 0; step <= 15; ++step) {
        const double f = 0.75 + 0.05 * step;
        const uint64_t width =
            roundUpToTile(std::max<uint64_t>(widest, static_cast<uint64_t>(std::ceil(f * side))));
        const uint64_t height = roundUpToTile(shelves(width, nullptr));
        Packing p;
        p.width = width;
        p.height = height;
        // Better: within the sides, then sides at most 3 : 2, then the smaller
        // area, then the squarer.
        auto rank = [](const Packing& q) {
            const uint64_t longer = std::max(q.width, q.height),
                           shorter = std::min(q.width, q.height);
            return std::make_tuple(!q.fitsSides(), 2 * longer > 3 * shorter, q.texels(),
                                   longer - shorter);
        };
        if (!found || rank(p) < rank(best)) {
            best = p;
            found = true;
        }
    }
    best.origin.resize(charts);
    shelves(best.width, &best.origin);
    return best;
}

bool within(const Packing& p, uint64_t budget) {
    return p.fitsSides() && p.texels() <= static_cast<double>(budget);
}

// The texel size (float-representable, scene units per texel) with the most
// texels whose packing fits `budget` and kMaxLightmapSide: from `start`,
// doubled until it fits, then shrunk in steps of 3 % while it still fits.
// The caller has checked that the charts at their smallest fit.
double fitTexelSize(const std::vector<dvec2>& extent, uint32_t padding, uint64_t budget,
                    double start) {
    auto asFloat = [](double v) { return static_cast<double>(static_cast<float>(v)); };
    double ts = std::max(asFloat(start), static_cast<double>(std::numeric_limits<float>::min()));
    for (int i = 0; i < 200 && !within(pack(extent, ts, padding), budget); ++i)
        ts = asFloat(ts * 2.0);
    for (int i = 0; i < 400; ++i) {
        const double smaller = asFloat(ts / 1.03);
        if (!(smaller > 0) || !within(pack(extent, smaller, padding), budget)) break;
        ts = smaller;
    }
    return ts;
}

}  // namespace

// Whether two triangles of a plane overlap with positive area: no separating
// axis among their six edge normals, with a margin of `eps` (scene units) so
// that triangles that only touch (a shared edge or vertex) do not count.
bool interiorsOverlap(const dvec2 a[3], const dvec2 b[3], double eps) {
    auto separatedBy = [eps](const dvec2 p[3], const dvec2 q[3]) {
        for (int e = 0; e < 3; ++e) {
            const dvec2 d = p[(e + 1) % 3] - p[e];
            const dvec2 n(-d.y, d.x);
            const double length = glm::length(n);
            if (!(length > 0)) continue;
            double pLo = 1e300, pHi = -1e300, qLo = 1e300, qHi = -1e300;
            for (int k = 0; k < 3; ++k) {
                const double x = glm::dot(n, p[k]) / length, y = glm::dot(n, q[k]) / length;
                pLo = std::min(pLo, x), pHi = std::max(pHi, x);
                qLo = std::min(qLo, y), qHi = std::max(qHi, y);
            }
            if (pHi <= qLo + eps || qHi <= pLo + eps) return true;
        }
        return false;
    };
    return !separatedBy(a, b) && !separatedBy(b, a);
}

// The triangles that give up their chart because their flattened image
// overlaps an earlier (lower-index) triangle's of the same chart: found
// through a grid of about one triangle per cell over each chart's rectangle.
std::vector<uint32_t> selfOverlaps(const std::vector<uint32_t>& chartStart,
                                   const std::vector<uint32_t>& chartTris,
                                   const std::vector<dvec2>& local) {
    std::vector<uint32_t> given;
    std::vector<std::pair<uint64_t, uint32_t>> cells;  // (cell, position in the chart)
    std::vector<uint8_t> out;
    for (size_t c = 0; c + 1 < chartStart.size(); ++c) {
        const uint32_t* tris = &chartTris[chartStart[c]];
        const uint32_t count = chartStart[c + 1] - chartStart[c];
        if (count < 2) continue;
        dvec2 lo(1e300), hi(-1e300);
        for (uint32_t i = 0; i < count; ++i)
            for (int k = 0; k < 3; ++k) {
                lo = glm::min(lo, local[3 * static_cast<size_t>(tris[i]) + k]);
                hi = glm::max(hi, local[3 * static_cast<size_t>(tris[i]) + k]);
            }
        const double side = std::max(hi.x - lo.x, hi.y - lo.y);
        if (!(side > 0)) continue;
        const double eps = 1e-7 * side;
        const auto n = static_cast<uint64_t>(std::ceil(std::sqrt(static_cast<double>(count))));
        const double cell = side / static_cast<double>(n) * (1 + 1e-9);
        cells.clear();
        for (uint32_t i = 0; i < count; ++i) {
            dvec2 a(1e300), b(-1e300);
            for (int k = 0; k < 3; ++k) {
                a = glm::min(a, local[3 * static_cast<size_t>(tris[i]) + k]);
                b = glm::max(b, local[3 * static_cast<size_t>(tris[i]) + k]);
            }
            const auto x0 = static_cast<uint64_t>((a.x - lo.x) / cell),
                       x1 = std::min(n - 1, static_cast<uint64_t>((b.x - lo.x) / cell));
            const auto y0 = static_cast<uint64_t>((a.y - lo.y) / cell),
                       y1 = std::min(n - 1, static_cast<uint64_t>((b.y - lo.y) / cell));
            for (uint64_t y = y0; y <= y1; ++y)
                for (uint64_t x = x0; x <= x1; ++x) cells.emplace_back(y * n + x, i);
        }
        std::sort(cells.begin(), cells.end());
        out.assign(count, 0);
        for (size_t begin = 0; begin < cells.size();) {
            size_t end = begin;
            while (end < cells.size() && cells[end].first == cells[begin].first) ++end;
            for (size_t u = begin; u < end; ++u)
                for (size_t w = u + 1; w < end; ++w) {
                    const uint32_t i = cells[u].second, j = cells[w].second;  // i < j
                    if (out[i] || out[j]) continue;
                    dvec2 p[3], q[3];
                    for (int k = 0; k < 3; ++k) {
                        p[k] = local[3 * static_cast<size_t>(tris[i]) + k];
                        q[k] = local[3 * static_cast<size_t>(tris[j]) + k];
                    }
                    if (interiorsOverlap(p, q, eps)) out[j] = 1;
                }
            begin = end;
        }
        for (uint32_t i = 0; i < count; ++i)
            if (out[i]) given.push_back(tris[i]);
    }
    return given;
}

LightmapAtlas makeLightmapAtlas(const Scene& scene, const AtlasOptions& options) {
    const bool fromBudget = options.texelSize == 0.0f;
    if (!fromBudget && !(std::isfinite(options.texelSize) && options.texelSize > 0))
        throw std::invalid_argument("atlas texelSize " +
                                    num(static_cast<double>(options.texelSize)) +
                                    ": must be a finite number > 0 (scene units per texel)");
    if (fromBudget && options.texelBudget == 0)
        throw std::invalid_argument(
            "atlas texelSize 0 and texelBudget 0: give a texel size (scene units per texel) or a "
            "texel budget");
    if (fromBudget && options.texelBudget < uint64_t{kTile} * kTile)
        throw std::invalid_argument("atlas texelBudget " + std::to_string(options.texelBudget) +
                                    ": at least 1024 texels (one 32×32 tile)");
    if (options.paddingTexels > 64)
        throw std::invalid_argument("atlas paddingTexels " + std::to_string(options.paddingTexels) +
                                    ": at most 64");
    if (!(options.maxChartAngleDeg >= 0.0f && options.maxChartAngleDeg < 90.0f))
        throw std::invalid_argument("atlas maxChartAngleDeg " +
                                    num(static_cast<double>(options.maxChartAngleDeg)) +
                                    ": must be in [0, 90) degrees");
    const auto triangles = static_cast<uint32_t>(scene.triangleCount());
    if (scene.positionsWorld.size() != 3 * static_cast<size_t>(triangles))
        throw std::invalid_argument(
            scene.sourcePath + ": " + std::to_string(scene.positionsWorld.size()) +
            " vertices for " + std::to_string(triangles) + " triangles: 3 per triangle needed");
    const uint32_t padding = options.paddingTexels;
    const std::vector<glm::vec3>& pos = scene.positionsWorld;
    auto vertex = [&](uint32_t t, int k) { return dvec3(pos[3 * static_cast<size_t>(t) + k]); };

    // Per triangle: cross(p1 − p0, p2 − p0) (length = 2 · area, scene units²)
    // and the unit normal; zero-area (or non-finite) triangles are degenerate.
    std::vector<dvec3> crossOf(triangles), normal(triangles);
    std::vector<uint8_t> degenerate(triangles);
    double totalArea = 0;
    for (uint32_t t = 0; t < triangles; ++t) {
        crossOf[t] = glm::cross(vertex(t, 1) - vertex(t, 0), vertex(t, 2) - vertex(t, 0));
        const double len = glm::length(crossOf[t]);
        degenerate[t] = !(len > 0 && std::isfinite(len));
        if (degenerate[t]) continue;
        normal[t] = crossOf[t] / len;
        totalArea += 0.5 * len;
    }

    std::vector<Key> keys(pos.size());
    for (size_t v = 0; v < pos.size(); ++v)
        keys[v] = {bitsOf(pos[v].x), bitsOf(pos[v].y), bitsOf(pos[v].z), 0, 0};
    const Adjacency adj = adjacencyOf(weld(keys), triangles);

    // Charts grown breadth-first from the lowest-index free triangle (the
    // seed) over shared edges: a neighbour joins when dot(n, n_seed) ≥
    // cos(maxChartAngleDeg) (less a rounding allowance). Round by round: a
    // chart whose flattened image overlaps itself (not a height field over
    // its plane) gives up the triangles that overlap earlier ones, which grow
    // charts of their own in the next round.
    LightmapAtlas atlas;
    atlas.chartOfTriangle.assign(triangles, kNone);
    std::vector<uint32_t>& chartOf = atlas.chartOfTriangle;
    const double cosLimit =
        std::cos(static_cast<double>(options.maxChartAngleDeg) * (3.14159265358979323846 / 180.0)) -
        1e-9;
    uint32_t charts = 0;
    std::vector<uint32_t> queue;
    auto growCharts = [&] {
        for (uint32_t seed = 0; seed < triangles; ++seed) {
            if (degenerate[seed] || chartOf[seed] != kNone) continue;
            const uint32_t c = charts++;
            chartOf[seed] = c;
            queue.assign(1, seed);
            for (size_t q = 0; q < queue.size(); ++q)
                for (uint32_t i = adj.start[queue[q]]; i < adj.start[queue[q] + 1]; ++i) {
                    const uint32_t n = adj.tris[i];
                    if (degenerate[n] || chartOf[n] != kNone ||
                        !(glm::dot(normal[n], normal[seed]) >= cosLimit))
                        continue;
                    chartOf[n] = c;
                    queue.push_back(n);
                }
        }
    };
    std::vector<uint32_t> chartStart, chartTris(triangles);
    auto chartRows = [&] {
        chartStart.assign(static_cast<size_t>(charts) + 1, 0);
        for (uint32_t t = 0; t < triangles; ++t)
            if (chartOf[t] != kNone) ++chartStart[chartOf[t] + 1];
        for (uint32_t c = 0; c < charts; ++c) chartStart[c + 1] += chartStart[c];
        std::vector<uint32_t> fill(chartStart.begin(), chartStart.end() - 1);
        for (uint32_t t = 0; t < triangles; ++t)
            if (chartOf[t] != kNone) chartTris[fill[chartOf[t]]++] = t;
    };
    // Flattening, in scene units: the projection onto the plane ⟂ the chart's
    // area-weighted mean normal m = normalize(Σ cross), rotated so that its
    // bounding rectangle (aligned with a hull edge) is smallest and no taller
    // than wide, moved so that its minimum corner is (0, 0).
    std::vector<dvec2> local(pos.size(), dvec2(0.0));
    std::vector<dvec2> extent;
    std::vector<dvec2> points;
    auto flatten = [&](uint32_t c) {
        const uint32_t* tris = &chartTris[chartStart[c]];
        const uint32_t count = chartStart[c + 1] - chartStart[c];
        dvec3 m(0.0);
        for (uint32_t i = 0; i < count; ++i)
            if (!degenerate[tris[i]]) m += crossOf[tris[i]];
        m = glm::normalize(m);  // ≠ 0: every normal is within 90° of the seed's
        // e1, e2: an orthonormal basis of the plane, from the axis least along m.
        const dvec3 am = glm::abs(m);
        const dvec3 axis = am.x <= am.y && am.x <= am.z ? dvec3(1, 0, 0)
                           : am.y <= am.z               ? dvec3(0, 1, 0)
                                                        : dvec3(0, 0, 1);
        const dvec3 e1 = glm::normalize(glm::cross(axis, m));
        const dvec3 e2 = glm::cross(m, e1);
        const dvec3 origin = vertex(tris[0], 0);
        points.clear();
        for (uint32_t i = 0; i < count; ++i)
            for (int k = 0; k < 3; ++k) {
                const size_t v = 3 * static_cast<size_t>(tris[i]) + k;
                const dvec3 d = dvec3(pos[v]) - origin;
                local[v] = dvec2(glm::dot(d, e1), glm::dot(d, e2));
                points.push_back(local[v]);
            }
        // Smallest bounding rectangle over the hull's edge directions (at most
        // 1024 of them tried).
        const std::vector<dvec2> hull = convexHull(points);
        dvec2 bestDir(1.0, 0.0);
        double bestArea = std::numeric_limits<double>::infinity();
        const size_t stride = std::max<size_t>(1, hull.size() / 1024);
        for (size_t e = 0; hull.size() >= 2 && e < hull.size(); e += stride) {
            const dvec2 d = hull[(e + 1) % hull.size()] - hull[e];
            const double len = glm::length(d);
            if (!(len > 0)) continue;
            const dvec2 u = d / len, w(-u.y, u.x);
            double lo[2] = {1e300, 1e300}, hi[2] = {-1e300, -1e300};
            for (const dvec2& h : hull) {
                const double a = glm::dot(h, u), b = glm::dot(h, w);
                lo[0] = std::min(lo[0], a), hi[0] = std::max(hi[0], a);
                lo[1] = std::min(lo[1], b), hi[1] = std::max(hi[1], b);
            }
            const double area = (hi[0] - lo[0]) * (hi[1] - lo[1]);
            if (area < bestArea) {
                bestArea = area;
                bestDir = u;
            }
        }
        dvec2 u = bestDir, w(-bestDir.y, bestDir.x);
        dvec2 lo(1e300), hi(-1e300);
        for (const dvec2& h : hull) {
            const dvec2 r(glm::dot(h, u), glm::dot(h, w));
            lo = glm::min(lo, r);
            hi = glm::max(hi, r);
        }
        if (hi.y - lo.y > hi.x - lo.x) {  // a quarter turn: wider than tall
            std::swap(u, w);
            u = -u;
            lo = dvec2(1e300);
            hi = dvec2(-1e300);
            for (const dvec2& h : hull) {
                const dvec2 r(glm::dot(h, u), glm::dot(h, w));
                lo = glm::min(lo, r);
                hi = glm::max(hi, r);
            }
        }
        for (uint32_t i = 0; i < count; ++i)
            for (int k = 0; k < 3; ++k) {
                dvec2& l = local[3 * static_cast<size_t>(tris[i]) + k];
                l = glm::max(dvec2(glm::dot(l, u), glm::dot(l, w)) - lo, dvec2(0.0));
            }
        extent[c] = hi - lo;
    };
    constexpr int kOverlapRounds = 8;
    for (int round = 0;; ++round) {
        growCharts();
        chartRows();
        extent.assign(charts, dvec2(0.0));
        for (uint32_t c = 0; c < charts; ++c) flatten(c);
        if (round == kOverlapRounds) break;  // what still overlaps is counted by the rasteriser
        const std::vector<uint32_t> given = selfOverlaps(chartStart, chartTris, local);
        if (given.empty()) break;
        for (uint32_t t : given) chartOf[t] = kNone;
        // Chart numbers stay dense: those left empty are removed.
        std::vector<uint32_t> renumber(charts, kNone);
        uint32_t kept = 0;
        for (uint32_t t = 0; t < triangles; ++t)
            if (chartOf[t] != kNone && renumber[chartOf[t]] == kNone) renumber[chartOf[t]] = kept++;
        for (uint32_t t = 0; t < triangles; ++t)
            if (chartOf[t] != kNone) chartOf[t] = renumber[chartOf[t]];
        charts = kept;
    }
    // Degenerate triangles join a chart they share an edge with (breadth-first
    // from every charted triangle); isolated ones get a chart each.
    queue.clear();
    for (uint32_t t = 0; t < triangles; ++t)
        if (chartOf[t] != kNone) queue.push_back(t);
    for (size_t q = 0; q < queue.size(); ++q)
        for (uint32_t i = adj.start[queue[q]]; i < adj.start[queue[q] + 1]; ++i) {
            const uint32_t n = adj.tris[i];
            if (chartOf[n] != kNone) continue;
            chartOf[n] = chartOf[queue[q]];
            queue.push_back(n);
        }
    const uint32_t projectedCharts = charts;
    for (uint32_t t = 0; t < triangles; ++t)
        if (chartOf[t] == kNone) chartOf[t] = charts++;
    atlas.chartCount = charts;
    // The charts flattened again with their degenerate triangles (an
    // isolated one has no plane: its footprint is placed below).
    chartRows();
    extent.assign(charts, dvec2(0.0));
    for (uint32_t c = 0; c < projectedCharts; ++c) flatten(c);

    // The texel size, and the packing at it.
    double texelSize = static_cast<double>(options.texelSize);
    if (fromBudget) {
        const Packing smallest = pack(extent, std::numeric_limits<double>::infinity(), padding);
        if (!within(smallest, options.texelBudget))
            throw std::invalid_argument(
                "atlas texelBudget " + std::to_string(options.texelBudget) + ": too small for " +
                std::to_string(charts) + " charts with " + std::to_string(padding) +
                " texels of padding (at least " + std::to_string(smallest.width * smallest.height) +
                " texels, " + std::to_string(smallest.width) + "×" +
                std::to_string(smallest.height) + ")");
        const double start =
            totalArea > 0 ? std::sqrt(totalArea / static_cast<double>(options.texelBudget)) : 1.0;
        texelSize = fitTexelSize(extent, padding, options.texelBudget, start);
    }
    const Packing packing = pack(extent, texelSize, padding);
    if (!packing.fitsSides()) {
        const uint64_t most = uint64_t{kMaxLightmapSide} * kMaxLightmapSide;
        const Packing smallest = pack(extent, std::numeric_limits<double>::infinity(), padding);
        const std::string fit =
            within(smallest, most)
                ? fmt::format("texelSize {} would fit",  // the float itself, not rounded
                              static_cast<float>(fitTexelSize(extent, padding, most, texelSize)))
                : "no texelSize fits its " + std::to_string(charts) + " charts";
        throw std::invalid_argument("atlas texelSize " + num(texelSize) + ": the atlas would be " +
                                    std::to_string(packing.width) + "×" +
                                    std::to_string(packing.height) +
                                    " texels, a side beyond kMaxLightmapSide (" +
                                    std::to_string(kMaxLightmapSide) + "); " + fit);
    }

    // UVs: texel position = rectangle origin + padding + local / texelSize
    // (an isolated degenerate triangle: its 1-texel footprint's centre), over (W, H).
    atlas.width = static_cast<uint32_t>(packing.width);
    atlas.height = static_cast<uint32_t>(packing.height);
    atlas.texelSize = static_cast<float>(texelSize);
    atlas.texcoords.resize(pos.size());
    const dvec2 size(atlas.width, atlas.height);
    for (uint32_t t = 0; t < triangles; ++t) {
        const uint32_t c = chartOf[t];
        const dvec2 corner = dvec2(packing.origin[c][0], packing.origin[c][1]) + dvec2(padding);
        for (int k = 0; k < 3; ++k) {
            const size_t v = 3 * static_cast<size_t>(t) + k;
            const dvec2 texel =
                c < projectedCharts ? corner + local[v] / texelSize : corner + dvec2(0.5);
            atlas.texcoords[v] = glm::vec2(glm::clamp(texel / size, dvec2(0.0), dvec2(1.0)));
        }
    }
    return atlas;
}

std::vector<uint32_t> chartsOfTexcoords(const Scene& scene,
                                        const std::vector<glm::vec2>& texcoords) {
    const std::vector<glm::vec3>& pos = scene.positionsWorld;
    if (texcoords.size() != pos.size())
        throw std::invalid_argument(scene.sourcePath + ": " + std::to_string(texcoords.size()) +
                                    " lightmap UVs for " + std::to_string(pos.size()) +
                                    " vertices: one per vertex needed");
    const auto triangles = static_cast<uint32_t>(pos.size() / 3);
    std::vector<Key> keys(3 * static_cast<size_t>(triangles));
    for (size_t v = 0; v < keys.size(); ++v)
        keys[v] = {bitsOf(pos[v].x), bitsOf(pos[v].y), bitsOf(pos[v].z), bitsOf(texcoords[v].x),
                   bitsOf(texcoords[v].y)};
    const Adjacency adj = adjacencyOf(weld(keys), triangles);
    // Connected components, numbered in the order of their lowest triangle.
    std::vector<uint32_t> chartOf(triangles, kNone), queue;
    uint32_t charts = 0;
    for (uint32_t seed = 0; seed < triangles; ++seed) {
        if (chartOf[seed] != kNone) continue;
        chartOf[seed] = charts;
        queue.assign(1, seed);
        for (size_t q = 0; q < queue.size(); ++q)
            for (uint32_t i = adj.start[queue[q]]; i < adj.start[queue[q] + 1]; ++i)
                if (chartOf[adj.tris[i]] == kNone) {
                    chartOf[adj.tris[i]] = charts;
                    queue.push_back(adj.tris[i]);
                }
        ++charts;
    }
    return chartOf;
}

}  // namespace relume
