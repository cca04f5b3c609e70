#include "relume/estimator/records.h"

#include <string>

#include "relume/scene/emission.h"
#include "relume/scene/limits.h"

namespace relume::estimator {

// The reader refuses what the scene library would refuse (docs/scenes.md, "Limits").
static_assert(cache::kMaxCoordinate == kMaxCoordinate,
              "one coordinate bound for records and lights");
static_assert(cache::kMaxKeyPowerWatts >= 4.0 * 3.14159265358979323846 * kMaxIntensity,
              "a key of the largest allowed intensity fits the records' power bound");

namespace {

void copy3(float* out, const glm::vec3& v) {
    out[0] = v.x, out[1] = v.y, out[2] = v.z;
}

glm::vec3 load3(const float* v) {
    return {v[0], v[1], v[2]};
}

}  // namespace

cache::CameraRecord cameraRecord(const Camera& c) {
    cache::CameraRecord r{};
    copy3(r.eyeWorld, c.eyeWorld);
    for (int col = 0; col < 3; ++col)
        for (int row = 0; row < 3; ++row)
            r.worldFromCamera[col * 3 + row] = c.worldFromCamera[col][row];
    r.yfovRad = c.yfovRad;
    return r;
}

Camera cameraFromRecord(const cache::CameraRecord& r) {
    Camera c;
    c.name = "cache camera";
    c.eyeWorld = load3(r.eyeWorld);
    for (int col = 0; col < 3; ++col)
        for (int row = 0; row < 3; ++row)
            c.worldFromCamera[col][row] = r.worldFromCamera[col * 3 + row];
    c.yfovRad = r.yfovRad;
    return c;
}

cache::KeyRecord keyRecord(const Key& k) {
    cache::KeyRecord r{};
    copy3(r.positionWorld, k.light.positionWorld);
    copy3(r.directionWorld, k.light.directionWorld);
    const bool spot = k.light.type == PunctualLight::Type::Spot;
    r.profile =
        static_cast<uint32_t>(spot ? cache::EmissionProfile::Spot : cache::EmissionProfile::Point);
    r.treesShot = k.trees;
    r.innerConeRad = spot ? k.light.innerConeRad : 0.0f;
    r.outerConeRad = spot ? k.light.outerConeRad : 0.0f;
    r.densityPeakPerSr = static_cast<float>(1.0 / emissionSolidAngle(k.light));
    copy3(r.powerWatts, k.light.totalPowerWatts());
    return r;
}

Key keyFromRecord(const cache::KeyRecord& r, uint32_t index) {
    Key k;
    PunctualLight& l = k.light;
    l.name = "key " + std::to_string(index + 1);
    l.positionWorld = load3(r.positionWorld);
    l.directionWorld = load3(r.directionWorld);
    if (r.profile == static_cast<uint32_t>(cache::EmissionProfile::Spot)) {
        l.type = PunctualLight::Type::Spot;
        l.innerConeRad = r.innerConeRad;
        l.outerConeRad = r.outerConeRad;
    }
    // Peak intensity = power × pl along the axis (power / 4π for a point).
    l.intensityWattsPerSr = load3(r.powerWatts) * r.densityPeakPerSr;
    k.trees = r.treesShot;
    return k;
}

std::vector<Key> keysFromRecords(cache::Span<cache::KeyRecord> records) {
    std::vector<Key> keys;
    keys.reserve(records.size());
    for (uint32_t k = 0; k < records.size(); ++k) keys.push_back(keyFromRecord(records[k], k));
    return keys;
}

cache::TreeRecord treeRecord(const TreeFirstHit& t) {
    cache::TreeRecord r{};
    r.keyIndex = t.key;
    r.flags = t.hit ? 0 : cache::kTreeFlagMissed;
    copy3(r.x1World, t.x1);
    copy3(r.n1World, t.n1);
    copy3(r.rho1, t.rho1);
    r.denominator = t.denominator;
    return r;
}

TreeFirstHit treeFromRecord(const cache::TreeRecord& r) {
    TreeFirstHit t;
    t.key = r.keyIndex;
    t.hit = !(r.flags & cache::kTreeFlagMissed);
    t.x1 = load3(r.x1World);
    t.n1 = load3(r.n1World);
    t.rho1 = load3(r.rho1);
    t.denominator = r.denominator;
    return t;
}

std::vector<TreeFirstHit> treesFromRecords(cache::Span<cache::TreeRecord> records) {
    std::vector<TreeFirstHit> trees;
    trees.reserve(records.size());
    for (const cache::TreeRecord& r : records) trees.push_back(treeFromRecord(r));
    return trees;
}

std::vector<cache::GBufferSample> gbufferRecords(const GBuffer& g) {
    std::vector<cache::GBufferSample> out(g.samples.size());
    for (size_t i = 0; i < g.samples.size(); ++i) {
        const GBufferSample& s = g.samples[i];
        copy3(out[i].positionWorld, s.position);
        copy3(out[i].normalWorld, s.normal);
        copy3(out[i].albedo, s.albedo);
        out[i].flags = s.valid() ? cache::kGBufferFlagHit : 0;
    }
    return out;
}

}  // namespace relume::estimator
