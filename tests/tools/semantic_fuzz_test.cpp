// Semantic cache fuzz: edit one field of a key, tree or G-buffer record to a
// hostile value (NaN, ±inf, 3.4e38, 1e30, negative, −0, small integers, a
// nudge of the value that was there, ...), reseal every checksum so that only
// the semantic checks stand between the edit and the player, then ask
// `relume-inspect verify` and the player (which opens the cache with its
// scene) and, when both accept it, play every key's light and compare the
// frames with those of the unedited cache, bit for bit:
//   - whatever verify refuses the player refuses too;
//   - whatever the player plays has no NaN or Inf pixel;
//   - an edit that both accept and that changes a frame is of a class marked
//     plausible below (plausibleChange): a value the writer could have written
//     for another light or another build. Any other such edit is a cache the
//     checks should have refused (docs/cache-format.md §9) and fails the test.
// 240 edits from a fixed seed (7), so the test is deterministic;
// RELUME_SEMANTIC_FUZZ_EDITS and RELUME_SEMANTIC_FUZZ_SEED change both (the
// hostile run, tools/hostile/hostile-run.sh, uses 300 and 11);
// RELUME_SEMANTIC_FUZZ_VERBOSE=1 prints every edit and who refused it.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>

#include <gtest/gtest.h>

#include "relume/cache_format/errors.h"
#include "relume/cache_format/parse.h"
#include "relume/cache_format/reseal.h"
#include "relume/core/error.h"
#include "relume/player/player.h"
#include "relume/precompute/precompute.h"
#include "relume/scene/gltf_writer.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/scene.h"
#include "relume/tools/inspect.h"
#include "run_main.h"
#include "test_support.h"

using namespace relume;
namespace fs = std::filesystem;

namespace {

std::vector<uint8_t> readBytes(const std::string& file) {
    std::ifstream in(file, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void writeBytes(const std::string& file, const std::vector<uint8_t>& bytes) {
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(bytes.data()),
              static_cast<std::streamsize>(bytes.size()));
}

uint32_t bitsOf(float f) {
    uint32_t u;
    std::memcpy(&u, &f, 4);
    return u;
}

float floatOf(uint32_t u) {
    float f;
    std::memcpy(&f, &u, 4);
    return f;
}

enum SectionKind { kKeys, kTrees, kGBuffer };

// The name of the 4-byte field at `offset` of a record (the D of a tree is
// 8 bytes: its low and high words are separate 4-byte fields).
std::string fieldName(SectionKind section, size_t offset) {
    static const char* const keys[] = {"position.x",  "position.y",  "position.z",  "direction.x",
                                       "direction.y", "direction.z", "profile",     "treesShot",
                                       "innerCone",   "outerCone",   "densityPeak", "power.r",
                                       "power.g",     "power.b",     "flags",       "reserved"};
    static const char* const trees[] = {"keyIndex", "flags",  "x1.x",          "x1.y",
                                        "x1.z",     "n1.x",   "n1.y",          "n1.z",
                                        "rho1.r",   "rho1.g", "rho1.b",        "reserved",
                                        "D.low",    "D.high", "reserved2.low", "reserved2.high"};
    static const char* const gbuffer[] = {"position.x", "position.y", "position.z", "normal.x",
                                          "normal.y",   "normal.z",   "albedo.r",   "albedo.g",
                                          "albedo.b",   "flags"};
    const size_t i = offset / 4;
    return section == kKeys ? keys[i] : section == kTrees ? trees[i] : gbuffer[i];
}

// One edit: 4 bytes (or the 8 of a tree's D) at `offset` into a record.
struct Edit {
    SectionKind section;
    size_t record, offset;
    bool wholeDenominator = false;  // the 8 bytes of D replaced by `d`
    uint32_t bits = 0;
    bool nudge = false;  // the float that was there × (1 + 1e-6), or D × (1 + 1e-9)
    double d = 0;
};

// What the test knows of the scene, to tell plausible edits (below).
struct SceneFacts {
    Camera camera;
    int width, height;
    const RayTracer& tracer;
    double size;  // M: the largest |coordinate| of the bounds or their diagonal
};

// Where p is seen in the image, in pixels (the inverse of Camera::rayDirection).
glm::dvec2 imagePosition(const SceneFacts& f, const glm::vec3& p) {
    const glm::dvec3 d = glm::inverse(glm::dmat3(f.camera.worldFromCamera)) *
                         (glm::dvec3(p) - glm::dvec3(f.camera.eyeWorld));
    const double tanHalf = std::tan(0.5 * static_cast<double>(f.camera.yfovRad));
    const double aspect = static_cast<double>(f.width) / f.height;
    return {(d.x / -d.z / (tanHalf * aspect) + 1.0) * 0.5 * f.width,
            (1.0 - d.y / -d.z / tanHalf) * 0.5 * f.height};
}

// The classes of edit that may change the image of a cache that verify and
// the player both accept, and why no check can refuse them:
//   - a key's power (powerWatts), any value in [0, kMaxKeyPowerWatts]: the
//     light's colour and intensity are the user's choice and nothing else in
//     the cache or in the scene depends on them (D and the trees use the keys'
//     positions, cones and n_k only), so each such value is a cache the writer
//     could have written for another light. It changes only the keys' own
//     playback lights (CachePlayer::keyLights), which this test plays.
//   - a D within kSceneCheckDenominatorTolerance (relative) of the D that was
//     there (a word of it replaced, D × (1 + 1e-9)): the player cannot tell
//     it from the rounding of another build (compiler, FMA, Embree ISA),
//     which its tolerance must accept.
//   - a float changed by at most 1e-6 of its value or of its field's scale
//     (a coordinate's: the scene's size; a unit vector's or an albedo's: 1):
//     within the rounding another build may give, which the checks'
//     tolerances accept (on a surface within δ = 1e-4 of the scene's size,
//     D within 1e-4, an albedo within 1e-6 of the scene's).
//   - a G-buffer position moved within its own pixel onto a surface (the
//     sample's normal through it meets one within δ): where in its pixel a
//     sample lies is the writer's choice (its seed, its stratification), no
//     rule of the format, and any such point is one the camera sees there.
// Not plausible here, though it would be in another scene: a G-buffer albedo
// in [0, 1] on a textured surface (the player compares albedos with the
// scene's on untextured surfaces only; this scene has no texture).
// Everything else that both accept must leave every frame bit for bit as it
// was (a reserved field is refused, not ignored: the writer writes zeros).
bool plausibleChange(const Edit& e, const uint8_t* before, const uint8_t* after,
                     const SceneFacts& facts, uint32_t samplesPerPixel) {
    if (e.section == kTrees && (e.wholeDenominator || e.offset == 48 || e.offset == 52)) {
        double was, now;
        std::memcpy(&was, before + 48, 8);
        std::memcpy(&now, after + 48, 8);
        return std::abs(now - was) <= kSceneCheckDenominatorTolerance * std::max(now, was);
    }
    if (e.section == kKeys && e.offset >= 44 && e.offset < 56) {
        const float v = floatOf(e.bits);
        return v >= 0.0f && static_cast<double>(v) <= cache::kMaxKeyPowerWatts;
    }
    uint32_t wasBits;
    std::memcpy(&wasBits, before + e.offset, 4);
    const double was = floatOf(wasBits), now = floatOf(e.bits);
    // The scale of the field: a coordinate's is the scene's size; a unit
    // vector's or an albedo's component's is 1; others have none.
    const bool coordinate = (e.section == kKeys && e.offset < 12) ||
                            (e.section == kTrees && e.offset >= 8 && e.offset < 20) ||
                            (e.section == kGBuffer && e.offset < 12);
    const bool unitScale = (e.section == kKeys && e.offset >= 12 && e.offset < 24) ||
                           (e.section == kTrees && e.offset >= 20 && e.offset < 44) ||
                           (e.section == kGBuffer && e.offset >= 12 && e.offset < 36);
    const double scale = coordinate ? facts.size : unitScale ? 1.0 : 0.0;
    if (std::abs(now - was) <= 1e-6 * std::max(std::abs(was), scale)) return true;
    if (e.section == kGBuffer && e.offset < 12) {
        cache::GBufferSample g;
        std::memcpy(&g, after, sizeof g);
        const glm::vec3 p(g.positionWorld[0], g.positionWorld[1], g.positionWorld[2]);
        const glm::vec3 n(g.normalWorld[0], g.normalWorld[1], g.normalWorld[2]);
        const glm::dvec2 at = imagePosition(facts, p);
        const uint64_t pixel = e.record / samplesPerPixel;
        const double px = static_cast<double>(pixel % static_cast<uint64_t>(facts.width));
        const double py = static_cast<double>(pixel / static_cast<uint64_t>(facts.width));
        const auto delta = static_cast<float>(1e-4 * facts.size);
        return at.x >= px - 0.05 && at.x <= px + 1.05 && at.y >= py - 0.05 && at.y <= py + 1.05 &&
               facts.tracer.intersect(p + delta * n, -n, 2 * delta).found;
    }
    return false;
}

struct Frames {
    std::vector<Frame> frames;
};

// Every key's light of the cache, played; throws what the player throws.
Frames playKeys(const std::string& cacheDir) {
    PlayerOptions o;
    o.threads = 1;
    o.coverageProbes = 8;
    CachePlayer player(cacheDir, o);
    Frames f;
    for (const PunctualLight& light : player.keyLights())
        f.frames.push_back(player.render({light}));
    return f;
}

bool sameImage(const ImageRGB& a, const ImageRGB& b) {
    return a.pixels.size() == b.pixels.size() &&
           std::memcmp(a.pixels.data(), b.pixels.data(), a.pixels.size() * sizeof(glm::vec3)) == 0;
}

TEST(SemanticFuzz, VerifyAndThePlayerAgreeAndNoPixelIsNonFinite) {
    test::TempDir dir;
    const std::string scenePath = dir.file("box.gltf");
    defaultCornellScene(4).write(scenePath);
    const std::string original = dir.file("cache");
    const Scene scene = loadGltf(scenePath);
    {
        std::vector<Key> keys = keysFromAnimation(scene.light(), scene.light().frameTimes(), 3);
        keys[1].light.type = PunctualLight::Type::Spot;  // a spot too: its cones and axis
        keys[1].light.directionWorld = {0, -1, 0};
        keys[1].light.innerConeRad = 0.3f, keys[1].light.outerConeRad = 0.8f;
        PrecomputeSettings s;
        s.width = 32, s.height = 32, s.quiet = true, s.syncToDisk = false;
        s.clampDistance = defaultClampDistance(scene);
        runPrecompute(scene, scene.camera(), keys, s, original,
                      recordedSettings(s, keys, scenePath), false);
    }
    const RayTracer tracer(scene);
    const SceneFacts facts{scene.camera(), 32, 32, tracer,
                           std::max({std::abs(scene.bounds.min.x), std::abs(scene.bounds.min.y),
                                     std::abs(scene.bounds.min.z), std::abs(scene.bounds.max.x),
                                     std::abs(scene.bounds.max.y), std::abs(scene.bounds.max.z),
                                     scene.bounds.diagonal()})};
    testing::internal::CaptureStderr();
    const int originalRc = test::runMain(inspectMain, "relume-inspect", {original, "verify"}).first;
    const std::string originalErrors = testing::internal::GetCapturedStderr();
    ASSERT_EQ(originalRc, 0) << originalErrors;
    const Frames reference = playKeys(original);
    const std::vector<uint8_t> manifest = readBytes(original + "/manifest.rlm");
    const cache::ManifestView view =
        cache::parseManifest(manifest.data(), manifest.size(), "manifest.rlm");
    auto offsetOf = [&](const void* p) {
        return static_cast<size_t>(static_cast<const uint8_t*>(p) - manifest.data());
    };
    struct Section {
        size_t offset, recordBytes, records;
    };
    const Section sections[] = {
        {offsetOf(view.keys.data()), sizeof(cache::KeyRecord), view.keys.size()},
        {offsetOf(view.trees.data()), sizeof(cache::TreeRecord), view.trees.size()},
        {offsetOf(view.gbuffer.data()), sizeof(cache::GBufferSample), view.gbuffer.size()}};
    // 4-byte values: hostile floats, −0 (a sign bit the writer never sets on
    // a zero), small integers (flags, counts, indices) and all ones.
    const float hostileFloats[] = {std::nanf(""), INFINITY, -INFINITY, 3.4e38f, 1e30f,
                                   1e10f,         -1.0f,    0.0f,      1e-30f,  2.0f,
                                   0.5f,          1.5708f,  -0.0f};
    std::vector<uint32_t> hostile = {1u, 2u, 3u, 0xffffffffu};
    for (const float f : hostileFloats) hostile.push_back(bitsOf(f));
    const size_t kNudge = hostile.size();  // one more class: the value × (1 + 1e-6)
    // 8-byte values of a tree's D (× D: relative to the value that was there).
    struct Denominator {
        double value;
        bool timesD;
    };
    const Denominator denominators[] = {
        {-0.0, false}, {std::nan(""), false}, {INFINITY, false},  {0.0, false},  {1e-300, false},
        {0.5, true},   {2.0, true},           {1.0 + 1e-9, true}, {1.001, true}, {-1.0, true}};

    const std::string edited = dir.file("edited");
    fs::create_directories(edited);
    for (const auto& e : fs::directory_iterator(original))
        if (e.path().filename() != "manifest.rlm")
            fs::copy_file(e.path(), edited / e.path().filename());
    auto fromEnvironment = [](const char* name, long fallback) {
        const char* v = std::getenv(name);
        return v ? std::strtol(v, nullptr, 10) : fallback;
    };
    const long edits = fromEnvironment("RELUME_SEMANTIC_FUZZ_EDITS", 240);
    const bool verbose = fromEnvironment("RELUME_SEMANTIC_FUZZ_VERBOSE", 0) != 0;
    std::mt19937 rng(static_cast<uint32_t>(fromEnvironment("RELUME_SEMANTIC_FUZZ_SEED", 7)));
    int refusedByVerify = 0, refusedByPlayer = 0, refusedByPlayerOnly = 0, playedFinite = 0;
    int acceptedUnchanged = 0, changedPlausible = 0, changedImplausible = 0;
    for (long n = 0; n < edits; ++n) {
        Edit e;
        e.section = static_cast<SectionKind>(rng() % 3);
        const Section& sec = sections[e.section];
        e.record = rng() % sec.records;
        e.offset = (rng() % (sec.recordBytes / 4)) * 4;  // a 4-byte field
        const size_t valueIndex = rng() % (hostile.size() + 1);
        const bool inD = e.section == kTrees && (e.offset == 48 || e.offset == 52);
        const bool whole = inD && rng() % 2 == 0;
        std::vector<uint8_t> bytes = manifest;
        uint8_t* recordBytes = &bytes[sec.offset + e.record * sec.recordBytes];
        std::string value;
        if (whole) {
            const Denominator& d = denominators[rng() % std::size(denominators)];
            double was;
            std::memcpy(&was, recordBytes + 48, 8);
            e.offset = 48, e.wholeDenominator = true;
            e.d = d.timesD ? was * d.value : d.value;
            e.nudge = d.timesD && d.value == 1.0 + 1e-9;
            std::memcpy(recordBytes + 48, &e.d, 8);
            value = "D " + std::to_string(e.d) + " (was " + std::to_string(was) + ")";
        } else {
            uint32_t was;
            std::memcpy(&was, recordBytes + e.offset, 4);
            if (valueIndex == kNudge) {
                e.bits = bitsOf(floatOf(was) * (1.0f + 1e-6f));
                e.nudge = true;
            } else {
                e.bits = hostile[valueIndex];
            }
            std::memcpy(recordBytes + e.offset, &e.bits, 4);
            char text[160];
            std::snprintf(text, sizeof text, "bits %#x (float %.9g%s; was %#x, float %.9g)", e.bits,
                          static_cast<double>(floatOf(e.bits)), e.nudge ? ", a nudge" : "", was,
                          static_cast<double>(floatOf(was)));
            value = text;
        }
        cache::resealManifest(bytes);
        writeBytes(edited + "/manifest.rlm", bytes);
        const char* sectionName[] = {"key", "tree", "G-buffer sample"};
        const std::string what =
            "edit " + std::to_string(n) + ": " + sectionName[e.section] + " " +
            std::to_string(e.record) + " " +
            (e.wholeDenominator ? std::string("D") : fieldName(e.section, e.offset)) +
            " := " + value;

        testing::internal::CaptureStderr();
        const int verifyRc = test::runMain(inspectMain, "relume-inspect", {edited, "verify"}).first;
        testing::internal::GetCapturedStderr();
        bool played = false;
        std::string refusal;
        Frames frames;
        try {
            frames = playKeys(edited);
            for (const Frame& f : frames.frames)
                for (const ImageRGB* image : {&f.direct, &f.indirect})
                    for (const glm::vec3& p : image->pixels)
                        ASSERT_TRUE(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z))
                            << what;
            played = true;
        } catch (const cache::CacheError& x) {
            refusal = x.what();
        } catch (const FileError& x) {
            refusal = x.what();
        }
        if (verbose)
            std::printf("%s: verify %s, player %s\n", what.c_str(),
                        verifyRc ? "refused" : "accepted",
                        played ? "played" : ("refused: " + refusal).c_str());
        if (!played) ++refusedByPlayer;
        if (bytes == manifest) {  // a value set to what it was: the valid cache itself
            EXPECT_EQ(verifyRc, 0) << what << ": verify refused the unedited cache";
            EXPECT_TRUE(played) << what << ": the player refused the unedited cache: " << refusal;
        }
        if (verifyRc != 0) {
            ++refusedByVerify;
            EXPECT_FALSE(played) << what << ": verify refused it, the player played it";
            continue;
        }
        if (!played) {
            ++refusedByPlayerOnly;
            continue;
        }
        ++playedFinite;
        bool same = frames.frames.size() == reference.frames.size();
        for (size_t k = 0; same && k < frames.frames.size(); ++k)
            same = sameImage(frames.frames[k].direct, reference.frames[k].direct) &&
                   sameImage(frames.frames[k].indirect, reference.frames[k].indirect);
        if (same) {
            ++acceptedUnchanged;
        } else if (plausibleChange(e, &manifest[sec.offset + e.record * sec.recordBytes],
                                   recordBytes, facts, view.info->samplesPerPixel)) {
            ++changedPlausible;
            if (verbose) std::printf("%s: changed the image, a plausible value\n", what.c_str());
        } else {
            ++changedImplausible;
            ADD_FAILURE() << what
                          << ": verify and the player accepted it and it changed the image, "
                             "but it is no value the writer could have written";
        }
    }
    // The first line keeps the form tools/hostile/hostile-run.sh reads.
    std::printf(
        "semantic fuzz: %ld edits; verify refused %d, played with finite pixels %d, "
        "refused by the player only (needs the scene: keys outside its region, x1 off every "
        "surface, D not the keys' sum, overflow) %d\n",
        edits, refusedByVerify, playedFinite, refusedByPlayerOnly);
    std::printf(
        "semantic fuzz counts: refused by verify %d, by the player %d; accepted by both %d: "
        "image unchanged %d, changed by a plausible value %d, changed otherwise %d\n",
        refusedByVerify, refusedByPlayer, playedFinite, acceptedUnchanged, changedPlausible,
        changedImplausible);
    EXPECT_GT(refusedByVerify, 40);
    EXPECT_GT(playedFinite, 10);  // harmless edits (a value in range) still play
}

}  // namespace
