#include "relume/precompute/append_settings.h"

#include <cstring>
#include <filesystem>

#include <fmt/format.h>

#include "relume/cache_format/format.h"
#include "relume/cache_format/reader.h"
#include "relume/core/error.h"
#include "relume/estimator/records.h"
#include "relume/precompute/options.h"
#include "relume/precompute/precompute.h"
#include "relume/scene/scene_options.h"

namespace relume {
namespace {

// Refuses `flag`, when given, unless it asked for the cache's value.
void requireAgreement(const cli::Args& args, const AppendBase& base, const char* flag, bool differs,
                      const std::string& cacheValue, const std::string& given) {
    if (args.has(flag) && differs)
        throw UsageError(flag, "the cache " + base.dir + " was built with " + cacheValue +
                                   ", not " + given + "; " + base.appendFlag +
                                   " keeps a cache's settings");
}

std::string albedoText(const std::optional<glm::vec3>& albedo) {
    return albedo ? fmt::format("--albedo {:g},{:g},{:g}", albedo->x, albedo->y, albedo->z)
                  : "no --albedo";
}

}  // namespace

AppendBase readAppendBase(const std::string& dir, const std::string& appendFlag) {
    if (!std::filesystem::exists(std::filesystem::path(dir) / cache::kManifestFileName))
        throw UsageError(appendFlag, (appendFlag == "--append-to" ? "" : "-o ") + dir +
                                         " is not a relume cache to append to");
    cache::CacheReader existing(dir);
    AppendBase base;
    base.dir = dir;
    base.appendFlag = appendFlag;
    base.settings = buildSettingsFromJson(existing.manifest().layerSettings(0), dir);
    base.camera = estimator::cameraFromRecord(existing.camera());
    return base;
}

void inheritAppendSettings(const cli::Args& args, const AppendBase& base, PrecomputeSettings& s,
                           LoadOptions& load, int& directSpp) {
    const BuildSettings& c = base.settings;
    auto check = [&](const char* flag, bool differs, const std::string& cacheValue,
                     const std::string& given) {
        requireAgreement(args, base, flag, differs, cacheValue, given);
    };
    auto number = [](auto x) { return fmt::format("{}", x); };
    check("--resolution", s.width != c.width || s.height != c.height,
          fmt::format("{}x{}", c.width, c.height), fmt::format("{}x{}", s.width, s.height));
    check("--spp", s.samplesPerPixel != c.samplesPerPixel, number(c.samplesPerPixel),
          number(s.samplesPerPixel));
    check("--split", s.split != c.split, number(c.split), number(s.split));
    check("--max-depth", s.maxDepth != c.maxDepth, number(c.maxDepth), number(s.maxDepth));
    check("--discontinuity", s.discontinuity != c.discontinuity, number(c.discontinuity),
          number(s.discontinuity));
    check("--compensation", s.compensationRays != c.compensationRays, number(c.compensationRays),
          number(s.compensationRays));
    check("--seed", s.seed != c.seed, number(c.seed), number(s.seed));
    auto sampling = [](bool dependent) {
        return dependent ? "dependent sampling" : "independent sampling";
    };
    check("--dependent", s.dependent != c.dependent, sampling(c.dependent), sampling(s.dependent));
    auto emission = [](bool stratified) {
        return stratified ? "stratified emission" : "unstratified emission";
    };
    check("--stratify", s.stratified != c.stratified, emission(c.stratified),
          emission(s.stratified));
    if (args.has("--clamp")) {
        const double given = clampFromArgs(args, 0.0);
        check("--clamp", given != c.clampDistance, fmt::format("{:g}", c.clampDistance),
              fmt::format("{:g}", given));
    }
    check("--direct-spp", directSpp != c.directSamplesPerPixel, number(c.directSamplesPerPixel),
          number(directSpp));
    check("--albedo", load.albedoOverride != c.albedoOverride, albedoText(c.albedoOverride),
          albedoText(load.albedoOverride));
    static_cast<BuildParameters&>(s) = c;
    load.albedoOverride = c.albedoOverride;
    directSpp = c.directSamplesPerPixel;
}

Camera appendCamera(const Scene& scene, const cli::Args& args, const AppendBase& base) {
    if (args.has("--camera")) {
        const cache::CameraRecord given = estimator::cameraRecord(cameraFromArgs(scene, args));
        const cache::CameraRecord mine = estimator::cameraRecord(base.camera);
        requireAgreement(args, base, "--camera", std::memcmp(&given, &mine, sizeof given) != 0,
                         cameraSpecText(base.camera), "'" + args.get("--camera") + "'");
    }
    return base.camera;
}

std::string cameraSpecText(const Camera& c) {
    const glm::vec3 target = c.eyeWorld - c.worldFromCamera[2];  // it looks along −Z
    const glm::vec3 up = c.worldFromCamera[1];
    return fmt::format("eye={:g},{:g},{:g} target={:g},{:g},{:g} up={:g},{:g},{:g} fov={:g}",
                       c.eyeWorld.x, c.eyeWorld.y, c.eyeWorld.z, target.x, target.y, target.z, up.x,
                       up.y, up.z, static_cast<double>(c.yfovRad) * 180.0 / 3.14159265358979);
}

}  // namespace relume
