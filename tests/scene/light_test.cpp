// Emission profiles and power, checked by numerical integration in double.
#include <cmath>

#include <gtest/gtest.h>

#include "relume/scene/light.h"

using namespace relume;

TEST(Spot, FalloffFollowsKhrLightsPunctual) {
    PunctualLight l;
    l.type = PunctualLight::Type::Spot;
    l.innerConeRad = 0.2f;
    l.outerConeRad = 0.5f;
    EXPECT_FLOAT_EQ(l.spotAttenuation(std::cos(0.1f)), 1.0f);
    EXPECT_FLOAT_EQ(l.spotAttenuation(std::cos(0.6f)), 0.0f);
    float c = std::cos(0.35f);
    float t = (c - std::cos(0.5f)) / (std::cos(0.2f) - std::cos(0.5f));
    EXPECT_NEAR(l.spotAttenuation(c), t * t, 1e-6f);
}

TEST(Power, PointAndSpotPowerMatchNumericalIntegration) {
    for (auto cones : {std::pair<float, float>{0.0f, 0.785398f},
                       {0.3f, 0.6f},
                       {0.5f, 0.5005f},
                       {1.2f, 1.5707963f}}) {
        PunctualLight l;
        l.type = PunctualLight::Type::Spot;
        l.innerConeRad = cones.first;
        l.outerConeRad = cones.second;
        // ∫ I(ω) dω = 2π ∫_{-1}^{1} att(c) dc, midpoint rule in double.
        const int n = 2000000;
        double sum = 0.0;
        for (int i = 0; i < n; ++i) {
            double c = -1.0 + (i + 0.5) * 2.0 / n;
            sum += static_cast<double>(l.spotAttenuation(static_cast<float>(c)));
        }
        double numeric = 2.0 * 3.141592653589793 * sum * 2.0 / n;
        EXPECT_NEAR(l.totalPowerWatts().x, numeric, 1e-4 * numeric + 1e-6)
            << cones.first << " " << cones.second;
    }
    PunctualLight point;
    point.intensityWattsPerSr = glm::vec3(2.0f);
    EXPECT_NEAR(point.totalPowerWatts().x, 8.0f * 3.14159265f, 1e-5f);
}
