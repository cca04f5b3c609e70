// The estimator of docs/estimator.md, formula by formula: D(s) against brute
// force, W(s) against the no-reuse weight at a key, the partition of unity,
// a grown key set, coverage, the record conversions, the build settings, and
// the precompute and the player agreeing on D and W bit for bit.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "relume/cache_format/parse.h"
#include "relume/cache_format/reader.h"
#include "relume/core/error.h"
#include "relume/estimator/build_settings.h"
#include "relume/estimator/estimator.h"
#include "relume/estimator/records.h"
#include "relume/player/player.h"
#include "relume/precompute/precompute.h"
#include "relume/scene/emission.h"
#include "relume/scene/gltf_writer.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/sampling.h"
#include "relume/scene/scene.h"
#include "test_support.h"

using namespace relume;

namespace {

constexpr double kPi = 3.141592653589793;

PunctualLight spot(const glm::vec3& z, const glm::vec3& axis, float innerDeg, float outerDeg,
                   float intensity) {
    PunctualLight l;
    l.type = PunctualLight::Type::Spot;
    l.positionWorld = z;
    l.directionWorld = glm::normalize(axis);
    l.innerConeRad = glm::radians(innerDeg);
    l.outerConeRad = glm::radians(outerDeg);
    l.intensityWattsPerSr = glm::vec3(intensity);
    return l;
}

PunctualLight point(const glm::vec3& z, float intensity) {
    PunctualLight l;
    l.positionWorld = z;
    l.intensityWattsPerSr = glm::vec3(intensity);
    return l;
}

// The bundled Cornell box ([0, 2]³ m, open towards −z; blocks on the floor)
// with keys of both profiles, all inside the room and outside the blocks.
class Estimator : public ::testing::Test {
  protected:
    void SetUp() override {
        defaultCornellScene(8).write(dir_.file("box.gltf"));
        scene_ = loadGltf(dir_.file("box.gltf"));
        tracer_ = std::make_unique<RayTracer>(scene_);
        keys_ = {{point({1.0f, 1.5f, 1.0f}, 2.0f), 3, 0.0},
                 {spot({0.6f, 1.8f, 0.8f}, {0.2f, -1.0f, 0.1f}, 20.0f, 45.0f, 5.0f), 4, 0.0},
                 {point({1.5f, 0.3f, 0.4f}, 1.0f), 2, 0.0},
                 {spot({1.5f, 1.2f, 0.5f}, {-1.0f, -0.3f, 0.4f}, 0.0f, 30.0f, 3.0f), 3, 0.0}};
        many_ = keys_;
        for (Key& k : many_) k.trees *= 16;  // 192 trees: enough first hits everywhere
    }

    // n_k shots from every key (a miss is still one), their first hits with D.
    std::vector<TreeFirstHit> shoot(const std::vector<Key>& keys, uint64_t seed) const {
        std::vector<TreeFirstHit> trees;
        Rng rng(seed, 1);
        for (uint32_t k = 0; k < keys.size(); ++k)
            for (uint32_t j = 0; j < keys[k].trees; ++j) {
                TreeFirstHit t;
                t.key = k;
                const glm::vec3 z = keys[k].light.positionWorld;
                const glm::vec3 dir =
                    sampleEmission(keys[k].light, rng.uniform(), rng.uniform(), rng.uniform());
                const Hit h = tracer_->intersect(z, dir);
                if (h.found) {
                    t.hit = true;
                    t.x1 = z + h.t * dir;
                    t.n1 = glm::dot(h.geometricNormal, dir) < 0.0f ? h.geometricNormal
                                                                   : -h.geometricNormal;
                    t.rho1 = scene_.albedo(h.triangle, h.b1, h.b2);
                }
                trees.push_back(t);
            }
        std::vector<double> d = estimator::denominators(trees, keys, *tracer_);
        for (size_t i = 0; i < trees.size(); ++i) trees[i].denominator = d[i];
        return trees;
    }

    test::TempDir dir_;
    Scene scene_;
    std::unique_ptr<RayTracer> tracer_;
    std::vector<Key> keys_;  // 12 trees (the cache test)
    std::vector<Key> many_;  // the same keys, 16× the trees
};

// D(s) = Σ_k n_k pl_k(ω_{z_k→x1}) g_{z_k}(s), written out in double with its
// own visibility test (RayTracer::visible), one key at a time.
double bruteForceDenominator(const RayTracer& tracer, const TreeFirstHit& t,
                             const std::vector<Key>& keys) {
    if (!t.hit) return 0.0;
    double sum = 0.0;
    for (const Key& k : keys) {
        const glm::dvec3 toKey = glm::dvec3(k.light.positionWorld) - glm::dvec3(t.x1);
        const double d2 = glm::dot(toKey, toKey);
        const double cosTheta = glm::dot(glm::dvec3(t.n1), toKey) / std::sqrt(d2);
        if (cosTheta <= 0.0 || !tracer.visible(t.x1, t.n1, k.light.positionWorld)) continue;
        const glm::vec3 omega = glm::vec3(-toKey / std::sqrt(d2));  // leaving the key
        const double pl = emissionDensity(k.light, omega);
        sum += k.trees * pl * cosTheta / d2;
    }
    return sum;
}

TEST_F(Estimator, DenominatorEqualsBruteForceForPointAndSpotKeys) {
    std::vector<TreeFirstHit> trees = shoot(many_, 7);
    int positive = 0, hits = 0;
    for (const TreeFirstHit& t : trees) {
        const double expected = bruteForceDenominator(*tracer_, t, many_);
        EXPECT_NEAR(t.denominator, expected, 1e-6 * expected) << "tree of key " << t.key;
        EXPECT_EQ(estimator::denominator(t, many_, *tracer_), t.denominator);
        positive += t.denominator > 0;
        hits += t.hit;
    }
    EXPECT_GT(hits, 40);
    EXPECT_EQ(positive, hits);  // each hit tree is seen by its own key
    // The isotropic case in closed form: pl = 1/4π.
    std::vector<Key> one = {keys_[0]};
    for (const TreeFirstHit& t : shoot(one, 8)) {
        if (!t.hit) continue;
        const double g = estimator::firstSegmentGeometry(t.x1, t.n1, one[0].light.positionWorld);
        EXPECT_NEAR(t.denominator, 3.0 / (4.0 * kPi) * g, 1e-6 * t.denominator);
    }
}

// One key alone: W(s) = I g V / (n pl g V) = I / (n pl), the no-reuse weight,
// for every tree it shot, when D and W take ω from the same point x1. Spots
// with a soft edge are where a different direction convention would show.
TEST_F(Estimator, BalanceWeightAtALoneKeyIsTheNoReuseWeight) {
    for (uint32_t k = 0; k < keys_.size(); ++k) {
        std::vector<Key> alone = {keys_[k]};
        alone[0].trees = 64;
        std::vector<TreeFirstHit> trees = shoot(alone, 11 + k);
        std::vector<float> w = estimator::balanceWeights(trees, {alone[0].light}, *tracer_);
        int compared = 0;
        for (size_t i = 0; i < trees.size(); ++i) {
            if (!(trees[i].denominator > 0.0)) continue;
            const glm::dvec3 expected = estimator::noReuseWeight(trees[i], 0, alone[0]);
            for (int c = 0; c < 3; ++c)
                EXPECT_NEAR(w[3 * i + c], expected[c], 1e-6 * expected[c])
                    << "key " << k << " tree " << i;
            ++compared;
        }
        EXPECT_GT(compared, 40) << "key " << k;
    }
}

// Lights equal to the keys with I_k(ω) = n_k pl_k(ω): Σ_k W_k(s) = D(s)/D(s) = 1
// for every tree with D > 0 (the balance heuristic partitions unity).
TEST_F(Estimator, WeightsOfLightsEqualToTheKeysPartitionUnity) {
    std::vector<TreeFirstHit> trees = shoot(many_, 21);
    std::vector<PunctualLight> lights;
    for (const Key& k : many_) {
        PunctualLight l = k.light;
        l.intensityWattsPerSr =
            glm::vec3(static_cast<float>(k.trees / emissionSolidAngle(k.light)));
        lights.push_back(l);
    }
    std::vector<float> w = estimator::balanceWeights(trees, lights, *tracer_);
    int checked = 0;
    for (size_t i = 0; i < trees.size(); ++i) {
        if (!(trees[i].denominator > 0.0)) {
            EXPECT_EQ(w[3 * i], 0.0f);
            continue;
        }
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(w[3 * i + c], 1.0, 2e-6) << "tree " << i;
        ++checked;
    }
    EXPECT_GT(checked, 40);
}

// Adding keys later (a grown cache, merged shards) only adds their terms.
TEST_F(Estimator, GrownKeySetAddsTheNewKeysTerms) {
    std::vector<Key> first(many_.begin(), many_.begin() + 2), added(many_.begin() + 2, many_.end());
    std::vector<TreeFirstHit> trees = shoot(many_, 31);  // D over all keys
    std::vector<TreeFirstHit> grown = trees;
    std::vector<double> d = estimator::denominators(grown, first, *tracer_);
    for (size_t i = 0; i < grown.size(); ++i) grown[i].denominator = d[i];
    estimator::addKeysToDenominators(grown, added, *tracer_);
    for (size_t i = 0; i < trees.size(); ++i)
        EXPECT_NEAR(grown[i].denominator, trees[i].denominator, 1e-12 * trees[i].denominator);
}

// covered(x1, n1) is exactly "D(s) > 0".
TEST_F(Estimator, CoverageIsDenominatorPositive) {
    // Trees of a key far from the others, checked against the other keys only.
    std::vector<TreeFirstHit> trees = shoot({many_[2]}, 41);
    std::vector<Key> others = {many_[1], many_[3]};
    std::vector<double> d = estimator::denominators(trees, others, *tracer_);
    int coveredCount = 0, uncovered = 0;
    for (size_t i = 0; i < trees.size(); ++i) {
        if (!trees[i].hit) continue;
        const bool c = estimator::covered(trees[i].x1, trees[i].n1, others, *tracer_);
        EXPECT_EQ(c, d[i] > 0.0) << "tree " << i;
        (c ? coveredCount : uncovered)++;
    }
    EXPECT_GT(coveredCount, 0);
    EXPECT_GT(uncovered, 0);  // the spots' cones leave part of the box unseen
}

TEST(Records, KeysTreesAndCameraRoundTrip) {
    Key k{spot({1, 2, 3}, {0, -1, 0}, 10, 40, 2.5f), 7, 0.0};
    k.light.intensityWattsPerSr = {2.5f, 1.0f, 0.5f};
    Key back = estimator::keyFromRecord(estimator::keyRecord(k), 4);
    EXPECT_EQ(back.light.name, "key 5");
    EXPECT_EQ(back.trees, 7u);
    EXPECT_EQ(back.light.type, PunctualLight::Type::Spot);
    EXPECT_EQ(back.light.positionWorld, k.light.positionWorld);
    EXPECT_EQ(back.light.directionWorld, k.light.directionWorld);
    EXPECT_EQ(back.light.innerConeRad, k.light.innerConeRad);
    EXPECT_EQ(back.light.outerConeRad, k.light.outerConeRad);
    for (int c = 0; c < 3; ++c)  // power × peak density, in float
        EXPECT_NEAR(back.light.intensityWattsPerSr[c], k.light.intensityWattsPerSr[c],
                    1e-6f * k.light.intensityWattsPerSr[c]);
    Key iso = estimator::keyFromRecord(estimator::keyRecord({point({0, 1, 0}, 3.0f), 1, 0.0}), 0);
    EXPECT_EQ(iso.light.type, PunctualLight::Type::Point);
    EXPECT_NEAR(iso.light.intensityWattsPerSr.x, 3.0f, 3e-6f);

    TreeFirstHit t;
    t.key = 3, t.hit = true, t.x1 = {0.1f, 0.2f, 0.3f}, t.n1 = {0, 1, 0},
    t.rho1 = {0.5f, 0.4f, 0.3f};
    t.denominator = 0.123456789012345;
    TreeFirstHit tb = estimator::treeFromRecord(estimator::treeRecord(t));
    EXPECT_EQ(tb.key, t.key);
    EXPECT_EQ(tb.hit, t.hit);
    EXPECT_EQ(tb.x1, t.x1);
    EXPECT_EQ(tb.n1, t.n1);
    EXPECT_EQ(tb.rho1, t.rho1);
    EXPECT_EQ(tb.denominator, t.denominator);
    EXPECT_FALSE(estimator::treeFromRecord(estimator::treeRecord(TreeFirstHit{})).hit);

    Camera cam = parseCameraSpec("eye=1,2,3 target=0,1,0 fov=40");
    Camera cb = estimator::cameraFromRecord(estimator::cameraRecord(cam));
    EXPECT_EQ(cb.eyeWorld, cam.eyeWorld);
    EXPECT_EQ(cb.worldFromCamera, cam.worldFromCamera);
    EXPECT_EQ(cb.yfovRad, cam.yfovRad);
}

// The reader checks a spot key's peak density against its cones with its own
// copy of ∫a dω (cache_format depends on nothing of ours): the two agree bit
// for bit, so that every KEYS record the writer makes passes the check.
TEST(Records, TheReadersSpotSolidAngleIsTheEmissionSolidAngle) {
    for (float inner = 0.0f; inner < 89.5f; inner += 7.25f)
        for (float outer = inner + 0.01f; outer <= 90.0f; outer += 3.3f) {
            const PunctualLight l = spot({0, 0, 0}, {0, -1, 0}, inner, outer, 1.0f);
            EXPECT_EQ(cache::spotSolidAngleSr(l.innerConeRad, l.outerConeRad),
                      emissionSolidAngle(l))
                << inner << " " << outer;
            const cache::KeyRecord r = estimator::keyRecord({l, 4, 0.0});
            EXPECT_EQ(
                r.densityPeakPerSr,
                static_cast<float>(1.0 / cache::spotSolidAngleSr(r.innerConeRad, r.outerConeRad)));
        }
}

BuildSettings exampleSettings() {
    BuildSettings s;
    s.program = "relume-precompute";
    s.formatVersion = 1;
    s.width = 300, s.height = 200, s.samplesPerPixel = 4, s.treesPerKey = 8, s.split = 10;
    s.clampDistance = 0.05;
    s.seed = 9;
    s.keys = {KeySource::Kind::Box, "", {0, 0, 0, 1, 2, 3}, 64};
    s.scenePath = "/data/box.gltf";
    s.albedoOverride = glm::vec3(0.5f, 0.25f, 1.0f);
    return s;
}

TEST(BuildSettings, JsonIsSortedCompactAndRoundTrips) {
    const BuildSettings s = exampleSettings();
    const std::string text = toJson(s);
    EXPECT_EQ(text,
              "{\"albedo\":[0.5,0.25,1.0],\"clampDistance\":0.05,\"dependent\":false,"
              "\"discontinuity\":0,\"formatVersion\":1,\"keys\":{\"box\":[0.0,0.0,0.0,1.0,2.0,"
              "3.0],\"count\":64},\"maxDepth\":0,\"program\":\"relume-precompute\","
              "\"resolution\":[300,200],\"scene\":\"/data/box.gltf\",\"seed\":9,\"split\":10,"
              "\"spp\":4,\"treesPerKey\":8}");
    const BuildSettings back = buildSettingsFromJson(text, "c.relume");
    EXPECT_TRUE(back.sameBuildAs(s));
    EXPECT_EQ(back.scenePath, s.scenePath);
    EXPECT_EQ(toJson(back), text);
    for (auto kind :
         {KeySource::Kind::Animation, KeySource::Kind::Light, KeySource::Kind::JsonFile}) {
        BuildSettings k = s;
        k.keys = {kind, "name", {}, kind == KeySource::Kind::Light ? 0u : 12u};
        EXPECT_TRUE(buildSettingsFromJson(toJson(k), "c").sameBuildAs(k));
        EXPECT_FALSE(buildSettingsFromJson(toJson(k), "c").sameBuildAs(s));
    }
    BuildSettings moved = s;
    moved.scenePath = "/elsewhere/box.gltf";
    EXPECT_TRUE(moved.sameBuildAs(s));  // the path is not part of the build
    moved.seed = 10;
    EXPECT_FALSE(moved.sameBuildAs(s));
}

// The quality settings are written only when on, so a cache built without
// them keeps its bytes; each is part of the build except the player's
// direct-sample default, which changes no stored image.
TEST(BuildSettings, QualityFieldsAreWrittenOnlyWhenOn) {
    const BuildSettings s = exampleSettings();
    BuildSettings q = s;
    q.compensationRays = 8;
    q.stratified = true;
    q.directSamplesPerPixel = 16;
    const std::string text = toJson(q);
    EXPECT_NE(text.find("\"compensationRays\":8"), std::string::npos) << text;
    EXPECT_NE(text.find("\"stratified\":true"), std::string::npos) << text;
    EXPECT_NE(text.find("\"directSpp\":16"), std::string::npos) << text;
    EXPECT_EQ(toJson(s).find("compensationRays"), std::string::npos);
    EXPECT_EQ(toJson(s).find("stratified"), std::string::npos);
    EXPECT_EQ(toJson(s).find("directSpp"), std::string::npos);
    const BuildSettings back = buildSettingsFromJson(text, "c");
    EXPECT_EQ(back.compensationRays, 8u);
    EXPECT_TRUE(back.stratified);
    EXPECT_EQ(back.directSamplesPerPixel, 16);
    EXPECT_TRUE(back.sameBuildAs(q));
    BuildSettings other = q;
    other.compensationRays = 4;
    EXPECT_FALSE(other.sameBuildAs(q));
    other = q, other.stratified = false;
    EXPECT_FALSE(other.sameBuildAs(q));
    other = q, other.directSamplesPerPixel = 0;
    EXPECT_TRUE(other.sameBuildAs(q));
}

TEST(BuildSettings, MissingFieldsKeepDefaultsAndBadOnesNameTheField) {
    BuildSettings partial = buildSettingsFromJson("{\"scene\": \"/a.gltf\"}", "c.relume");
    EXPECT_EQ(partial.scenePath, "/a.gltf");
    EXPECT_EQ(partial.keys.kind, KeySource::Kind::Unrecorded);
    EXPECT_FALSE(partial.albedoOverride);
    auto errorOf = [](const std::string& text) -> std::string {
        try {
            buildSettingsFromJson(text, "c.relume");
        } catch (const FileError& e) {
            return e.what();
        }
        return "";
    };
    EXPECT_EQ(errorOf("[1,2]"), "c.relume: settings: expected a JSON object, found '[1,2]'");
    EXPECT_EQ(errorOf("{\"spp\": \"4\"}"),
              "c.relume: settings.spp: expected an integer in [-2147483648, 2147483647]");
    EXPECT_EQ(errorOf("{\"split\": -1}"),
              "c.relume: settings.split: expected an integer in [0, 4294967295]");
    // Integers are integers, never truncated: a fraction, a float, or beyond the field.
    EXPECT_EQ(errorOf("{\"seed\": 1.5}"),
              "c.relume: settings.seed: expected an integer in [0, 18446744073709551615]");
    EXPECT_EQ(errorOf("{\"seed\": 1e3}"),
              "c.relume: settings.seed: expected an integer in [0, 18446744073709551615]");
    EXPECT_EQ(errorOf("{\"treesPerKey\": 4294967297}"),
              "c.relume: settings.treesPerKey: expected an integer in [0, 4294967295]");
    EXPECT_EQ(errorOf("{\"clampDistance\": \"0.1\"}"),
              "c.relume: settings.clampDistance: expected a number");
    EXPECT_EQ(buildSettingsFromJson("{\"seed\": 18446744073709551615}", "c").seed, UINT64_MAX);
    EXPECT_EQ(errorOf("{\"albedo\": [1, 2]}"), "c.relume: settings.albedo: expected 3 numbers");
    EXPECT_EQ(errorOf("{\"keys\": {\"box\": [1]}}"),
              "c.relume: settings.keys.box: expected 6 numbers");
    EXPECT_EQ(errorOf("{\"dependent\": 1}"),
              "c.relume: settings.dependent: expected true or false");
}

// relume-player rebuilds the compensation chains the precompute gathered at
// (estimator/compensation.h): the same points from the stored G-buffer and
// the seed, so the cache need not store them; and it adds their light part
// to the indirect layer only (the direct layer is the uncompensated cache's).
TEST_F(Estimator, ThePlayerRebuildsThePrecomputesCompensationChains) {
    PrecomputeSettings s;
    s.width = 32, s.height = 32, s.samplesPerPixel = 2, s.quiet = true, s.syncToDisk = false;
    s.threads = 2;
    s.clampDistance = 0.3f;
    const std::string plain = dir_.file("plain"), compensated = dir_.file("compensated");
    runPrecompute(scene_, scene_.camera(), keys_, s, plain,
                  recordedSettings(s, keys_, dir_.file("box.gltf")), false);
    s.compensationRays = 4;
    const PrecomputeReport r =
        runPrecompute(scene_, scene_.camera(), keys_, s, compensated,
                      recordedSettings(s, keys_, dir_.file("box.gltf")), false);
    ASSERT_GT(r.compensationPoints, 100u);
    PlayerOptions o;
    o.threads = 2;
    CachePlayer a(plain, o), b(compensated, o);
    EXPECT_FALSE(a.compensates());
    ASSERT_TRUE(b.compensates());
    EXPECT_EQ(b.compensationPoints(), r.compensationPoints);
    const std::vector<PunctualLight> lights = {keys_[0].light};
    const Frame fa = a.render(lights), fb = b.render(lights);
    EXPECT_EQ(fa.direct.pixels, fb.direct.pixels);
    double ia = 0, ib = 0;
    for (size_t i = 0; i < fa.indirect.pixels.size(); ++i)
        ia += static_cast<double>(fa.indirect.pixels[i].x),
            ib += static_cast<double>(fb.indirect.pixels[i].x);
    EXPECT_GT(ib, ia * 1.01) << "the compensation restores what the clamp removed";
    const ImageRGB part = b.compensation(lights);
    double sum = 0;
    for (const glm::vec3& p : part.pixels) sum += static_cast<double>(p.x);
    EXPECT_GT(sum, 0.0);
}

// The cache the precompute writes and the player reads agree with the
// estimator: stored D = D recomputed from the records, and the player's
// weights = balanceWeights over the records, bit for bit.
TEST_F(Estimator, PrecomputeAndPlayerAgreeWithTheEstimator) {
    const std::string cacheDir = dir_.file("cache");
    PrecomputeSettings s;
    s.width = 32, s.height = 32, s.quiet = true, s.syncToDisk = false, s.threads = 2;
    s.clampDistance = defaultClampDistance(scene_);
    runPrecompute(scene_, scene_.camera(), keys_, s, cacheDir,
                  recordedSettings(s, keys_, dir_.file("box.gltf")), false);
    PlayerOptions o;
    o.threads = 2;
    CachePlayer player(cacheDir, o);
    const cache::CacheReader& reader = player.reader();
    std::vector<Key> keys = estimator::keysFromRecords(reader.keys());
    std::vector<TreeFirstHit> trees = estimator::treesFromRecords(reader.trees());
    ASSERT_EQ(keys.size(), keys_.size());
    ASSERT_EQ(trees.size(), 12u);
    std::vector<double> d = estimator::denominators(trees, keys, *tracer_);
    int positive = 0;
    for (size_t i = 0; i < trees.size(); ++i) {
        EXPECT_EQ(d[i], trees[i].denominator) << "tree " << i;
        positive += d[i] > 0;
    }
    EXPECT_GT(positive, 8);
    std::vector<PunctualLight> lights = {point({0.9f, 1.2f, 1.1f}, 1.5f),
                                         spot({1.1f, 1.7f, 0.9f}, {0, -1, 0}, 15, 35, 4.0f)};
    lights[1].intensityWattsPerSr = {4.0f, 2.0f, 1.0f};
    EXPECT_EQ(player.weights(lights), estimator::balanceWeights(trees, lights, *tracer_));
    // And the player's key lights are the keys.
    std::vector<PunctualLight> keyLights = player.keyLights();
    for (size_t k = 0; k < keys.size(); ++k)
        EXPECT_EQ(keyLights[k].positionWorld, keys_[k].light.positionWorld);
}

}  // namespace
