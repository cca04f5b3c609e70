// The settings a cache layer was built with, as recorded in its SETT section
// (docs/cache-format.md): what the player needs to reopen the scene, what a
// resume or a merge must match, what the evaluation records. One typed struct
// and one JSON reader/writer; the JSON object's fields are sorted by name.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <glm/glm.hpp>

namespace relume {

// How the keys were chosen (informative: the keys themselves are in the cache).
struct KeySource {
    enum class Kind { Unrecorded, Animation, Light, Box, JsonFile };
    Kind kind = Kind::Unrecorded;
    std::string name;         // Animation: the light's name; Light: its spec; JsonFile: the path
    std::vector<double> box;  // Box: x0,y0,z0,x1,y1,z1 (m)
    uint64_t count = 0;       // Animation: frames; Box and JsonFile: keys
    bool operator==(const KeySource& o) const {
        return kind == o.kind && name == o.name && box == o.box && count == o.count;
    }
};

// The fields a build is made of: what shooting, D(s), the G-buffer and
// gathering read, so that two builds with equal parameters and keys write the
// same images. The defaults are relume-precompute's. One struct with one JSON
// form (toJson(BuildSettings)) and one comparison: a setting is added here,
// to the JSON reader and writer, and to operator==.
struct BuildParameters {
    int width = 300, height = 300;  // pixels
    int samplesPerPixel = 1;        // G-buffer samples per pixel, stratified
    uint32_t split = 10;            // S, children at the first hit
    uint32_t maxDepth = 0;          // most vertices per child path; 0 = unlimited
    // G_max = 1/clampDistance² (scene units, m); 0 = no clamp. Kept as the
    // user gave it; the gather and the chains use it rounded to float.
    double clampDistance = 0.0;
    int discontinuity = 0;  // n×n interleaved gathering; 0 = off
    // Bias-compensation rays per G-buffer sample (estimator/compensation.h);
    // 0 = off, and off without a clamp. The player adds the light-dependent
    // part when it is set.
    uint32_t compensationRays = 0;
    uint64_t seed = 1;
    bool dependent = false;   // every key reuses the same random numbers
    bool stratified = false;  // stratified emission: a key's trees cover its sphere evenly
    // A surface cache (relume-precompute --surface; transport/surface.h):
    // the images are the irradiance on a lightmap atlas's texels, and
    // width × height is the atlas (samplesPerPixel 1). Its texel size in
    // scene units, or (0) a total texel budget, as the user asked for them.
    bool surface = false;
    double texelSize = 0.0;
    uint64_t texelBudget = 0;

    bool operator==(const BuildParameters& other) const;
    bool operator!=(const BuildParameters& other) const { return !(*this == other); }
};

// A layer's record: its build parameters and what else the cache keeps of
// the command that built it.
struct BuildSettings : BuildParameters {
    std::string program;         // the program that built the layer ("relume-precompute")
    uint32_t formatVersion = 0;  // the cache format version it wrote
    uint32_t treesPerKey = 0;    // n_k of every key; 0: mixed (see the key records)
    // Camera samples per pixel the player's direct layer takes by default
    // (its own, traced when it opens the cache); 0: the G-buffer's samples.
    int directSamplesPerPixel = 0;
    KeySource keys;
    // Where the player finds the geometry by default (absolute; its hash is
    // checked against the cache's). Empty: not recorded.
    std::string scenePath;
    std::optional<glm::vec3> albedoOverride;  // --albedo, when it replaced every surface's
    // A distributed build (relume-precompute --shard I/N): this layer holds
    // shard shardIndex's trees of shardCount. 0 of 0: not a shard.
    uint32_t shardIndex = 0, shardCount = 0;

    // Equal in everything that changes the cache's content (all but the
    // scene's path: the same scene may be opened from elsewhere).
    bool sameBuildAs(const BuildSettings& other) const;
    // The same, the shard aside: two shards of one distributed build.
    bool sameBuildApartFromShard(const BuildSettings& other) const;
};

// The JSON text stored in the cache (compact, fields sorted by name).
std::string toJson(const BuildSettings& settings);

// Reads the stored text. Fields may be absent (older or foreign layers):
// they keep their defaults. Throws FileError(cacheDir, "settings[.field]",
// ...) when the text is not a JSON object or a field has the wrong type.
BuildSettings buildSettingsFromJson(const std::string& text, const std::string& cacheDir);

}  // namespace relume
