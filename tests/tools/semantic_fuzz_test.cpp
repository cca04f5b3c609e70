// Semantic cache fuzz: edit one field of a key, tree or G-buffer record to a
// hostile value (NaN, ±inf, 3.4e38, 1e30, negative, ...), reseal every
// checksum so that only the semantic checks stand between the edit and the
// player, then `relume-inspect verify` and the player must agree: whatever
// verify refuses the player refuses too, and whatever the player plays has no
// NaN or Inf pixel. 160 edits from a fixed seed (7), so the test is
// deterministic; RELUME_SEMANTIC_FUZZ_EDITS and RELUME_SEMANTIC_FUZZ_SEED
// change both (the hostile run, tools/hostile/hostile-run.sh, uses 300 and 11).
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>

#include <gtest/gtest.h>

#include "relume/cache_format/errors.h"
#include "relume/cache_format/parse.h"
#include "relume/cache_format/reseal.h"
#include "relume/core/error.h"
#include "relume/player/player.h"
#include "relume/precompute/precompute.h"
#include "relume/scene/gltf_writer.h"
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

TEST(SemanticFuzz, VerifyAndThePlayerAgreeAndNoPixelIsNonFinite) {
    test::TempDir dir;
    const std::string scenePath = dir.file("box.gltf");
    defaultCornellScene(4).write(scenePath);
    const std::string original = dir.file("cache");
    {
        Scene scene = loadGltf(scenePath);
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
    const float hostile[] = {std::nanf(""), INFINITY, -INFINITY, 3.4e38f, 1e30f, 1e10f,
                             -1.0f,         0.0f,     1e-30f,    2.0f,    0.5f,  1.5708f};

    const std::string edited = dir.file("edited");
    fs::create_directories(edited);
    for (const auto& e : fs::directory_iterator(original))
        if (e.path().filename() != "manifest.rlm")
            fs::copy_file(e.path(), edited / e.path().filename());
    auto fromEnvironment = [](const char* name, long fallback) {
        const char* v = std::getenv(name);
        return v ? std::strtol(v, nullptr, 10) : fallback;
    };
    const long edits = fromEnvironment("RELUME_SEMANTIC_FUZZ_EDITS", 160);
    std::mt19937 rng(static_cast<uint32_t>(fromEnvironment("RELUME_SEMANTIC_FUZZ_SEED", 7)));
    int refusedByVerify = 0, playedFinite = 0, refusedByPlayerOnly = 0;
    for (long edit = 0; edit < edits; ++edit) {
        const Section& sec = sections[rng() % 3];
        const size_t record = rng() % sec.records;
        const size_t field = (rng() % (sec.recordBytes / 4)) * 4;  // a 4-byte field
        const float value = hostile[rng() % std::size(hostile)];
        std::vector<uint8_t> bytes = manifest;
        std::memcpy(&bytes[sec.offset + record * sec.recordBytes + field], &value, 4);
        cache::resealManifest(bytes);
        writeBytes(edited + "/manifest.rlm", bytes);
        const std::string what = "edit " + std::to_string(edit) + ": section at " +
                                 std::to_string(sec.offset) + " record " + std::to_string(record) +
                                 " byte " + std::to_string(field) + " = " + std::to_string(value);

        testing::internal::CaptureStderr();
        const int verifyRc = test::runMain(inspectMain, "relume-inspect", {edited, "verify"}).first;
        testing::internal::GetCapturedStderr();
        bool played = false;
        try {
            PlayerOptions o;
            o.threads = 1;
            o.coverageProbes = 8;
            CachePlayer player(edited, o);
            for (const PunctualLight& light : player.keyLights()) {
                Frame f = player.render({light});
                for (const ImageRGB* image : {&f.direct, &f.indirect})
                    for (const glm::vec3& p : image->pixels)
                        ASSERT_TRUE(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z))
                            << what;
            }
            played = true;
        } catch (const cache::CacheError&) {
        } catch (const FileError&) {
        }
        if (verifyRc != 0) {
            ++refusedByVerify;
            EXPECT_FALSE(played) << what << ": verify refused it, the player played it";
        } else {
            played ? ++playedFinite : ++refusedByPlayerOnly;
        }
    }
    std::printf(
        "semantic fuzz: %ld edits; verify refused %d, played with finite pixels %d, "
        "refused by the player only (needs the scene: keys outside its region, overflow) %d\n",
        edits, refusedByVerify, playedFinite, refusedByPlayerOnly);
    EXPECT_GT(refusedByVerify, 40);
    EXPECT_GT(playedFinite, 10);  // harmless edits (a reserved field, a value in range) still play
}

}  // namespace
