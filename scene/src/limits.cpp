#include "relume/scene/limits.h"

#include <cmath>

#include <fmt/format.h>

#include "relume/scene/light.h"
#include "relume/scene/scene.h"

namespace relume {

std::string outsideSceneRegion(const Scene& scene, const glm::vec3& p) {
    const glm::vec3 margin(kSceneRegionGrowth * std::max(scene.bounds.diagonal(), 1e-3f));
    const glm::vec3 lo = scene.bounds.min - margin, hi = scene.bounds.max + margin;
    const bool inside = p.x >= lo.x && p.y >= lo.y && p.z >= lo.z && p.x <= hi.x && p.y <= hi.y &&
                        p.z <= hi.z;  // false for NaN
    if (inside) return "";
    return fmt::format(
        "({:.6g}, {:.6g}, {:.6g}) lies outside the scene's region ({:.4g}, {:.4g}, "
        "{:.4g})..({:.4g}, "
        "{:.4g}, {:.4g}), its bounds grown by {} diagonals",
        p.x, p.y, p.z, lo.x, lo.y, lo.z, hi.x, hi.y, hi.z, kSceneRegionGrowth);
}

std::string unusableLight(const PunctualLight& l, const Scene* scene) {
    const glm::vec3& p = l.positionWorld;
    for (int c = 0; c < 3; ++c)
        if (!(std::abs(static_cast<double>(p[c])) <= kMaxCoordinate))
            return fmt::format("position ({:g}, {:g}, {:g}) is beyond ±{:g} scene units", p.x, p.y,
                               p.z, kMaxCoordinate);
    if (scene) {
        std::string outside = outsideSceneRegion(*scene, p);
        if (!outside.empty()) return "position " + outside;
    }
    const glm::vec3& i = l.intensityWattsPerSr;
    for (int c = 0; c < 3; ++c)
        if (!(i[c] >= 0.0f && static_cast<double>(i[c]) <= kMaxIntensity))
            return fmt::format(
                "intensity ({:g}, {:g}, {:g}) W/sr must be within [0, {:g}] per channel", i.x, i.y,
                i.z, kMaxIntensity);
    if (l.type == PunctualLight::Type::Spot) {
        const glm::vec3& d = l.directionWorld;
        if (!(std::abs(glm::length(d) - 1.0f) < 1e-3f))
            return fmt::format("spot axis ({:g}, {:g}, {:g}) is not a unit vector", d.x, d.y, d.z);
        const float inner = glm::degrees(l.innerConeRad), outer = glm::degrees(l.outerConeRad);
        if (!(inner >= 0.0f && inner < outer && outer <= 90.0f + 1e-4f))
            return fmt::format(
                "spot cones must satisfy 0 <= inner < outer <= 90 degrees, got inner {:g}, outer "
                "{:g}",
                inner, outer);
    }
    return "";
}

}  // namespace relume
