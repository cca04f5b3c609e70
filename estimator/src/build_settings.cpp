#include "relume/estimator/build_settings.h"

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

#include <nlohmann/json.hpp>

#include "relume/core/error.h"

namespace relume {
namespace {

using nlohmann::json;

json keySourceJson(const KeySource& k) {
    switch (k.kind) {
        case KeySource::Kind::Animation:
            return {{"animation", k.name}, {"frames", k.count}};
        case KeySource::Kind::Light:
            return {{"light", k.name}};
        case KeySource::Kind::Box:
            return {{"box", k.box}, {"count", k.count}};
        case KeySource::Kind::JsonFile:
            return {{"json", k.name}, {"count", k.count}};
        case KeySource::Kind::Unrecorded:
            break;
    }
    return json::object();
}

// Typed field access that names the field in its error.
class Fields {
  public:
    Fields(const json& object, std::string file, std::string prefix)
        : j_(object), file_(std::move(file)), prefix_(std::move(prefix)) {}

    template <class T>
    void number(const char* name, T& out) const {
        if (!j_.contains(name)) return;
        const json& v = j_.at(name);
        if constexpr (std::is_integral_v<T>) {
            // An integer within T, never truncated: 1.5 (or 1e3, a float in
            // JSON), -1 for an unsigned field and 2^32 for a 32-bit one are
            // refused.
            using Limits = std::numeric_limits<T>;
            const bool fits =
                v.is_number_unsigned()
                    ? v.get<uint64_t>() <= static_cast<uint64_t>(Limits::max())
                    : v.is_number_integer() &&
                          v.get<int64_t>() >= static_cast<int64_t>(Limits::min()) &&
                          (static_cast<uint64_t>(Limits::max()) > uint64_t{INT64_MAX} ||
                           v.get<int64_t>() <= static_cast<int64_t>(Limits::max()));
            if (!fits)
                fail(name, "expected an integer in [" + std::to_string(Limits::min()) + ", " +
                               std::to_string(Limits::max()) + "]");
        } else if (!v.is_number()) {
            fail(name, "expected a number");
        }
        out = v.get<T>();
    }
    void boolean(const char* name, bool& out) const {
        if (!j_.contains(name)) return;
        if (!j_.at(name).is_boolean()) fail(name, "expected true or false");
        out = j_.at(name).get<bool>();
    }
    void string(const char* name, std::string& out) const {
        if (!j_.contains(name)) return;
        if (!j_.at(name).is_string()) fail(name, "expected a string");
        out = j_.at(name).get<std::string>();
    }
    std::vector<double> numbers(const char* name, size_t count) const {
        const json& v = j_.at(name);
        if (!v.is_array() || v.size() != count)
            fail(name, "expected " + std::to_string(count) + " numbers");
        std::vector<double> out;
        for (const json& x : v) {
            if (!x.is_number()) fail(name, "expected " + std::to_string(count) + " numbers");
            out.push_back(x.get<double>());
        }
        return out;
    }
    bool has(const char* name) const { return j_.contains(name); }
    [[noreturn]] void fail(const std::string& name, const std::string& message) const {
        throw FileError(file_, prefix_ + "." + name, message);
    }

  private:
    const json& j_;
    std::string file_, prefix_;
};

}  // namespace

bool BuildParameters::operator==(const BuildParameters& o) const {
    return width == o.width && height == o.height && samplesPerPixel == o.samplesPerPixel &&
           split == o.split && maxDepth == o.maxDepth && clampDistance == o.clampDistance &&
           discontinuity == o.discontinuity && compensationRays == o.compensationRays &&
           seed == o.seed && dependent == o.dependent && stratified == o.stratified &&
           surface == o.surface && texelSize == o.texelSize && texelBudget == o.texelBudget;
}

bool BuildSettings::sameBuildAs(const BuildSettings& o) const {
    return sameBuildApartFromShard(o) && shardIndex == o.shardIndex && shardCount == o.shardCount;
}

bool BuildSettings::sameBuildApartFromShard(const BuildSettings& o) const {
    return static_cast<const BuildParameters&>(*this) == o && program == o.program &&
           formatVersion == o.formatVersion && treesPerKey == o.treesPerKey && keys == o.keys &&
           albedoOverride == o.albedoOverride;
}

namespace {

void writeParameters(const BuildParameters& p, json& j) {
    j.update(json{{"resolution", {p.width, p.height}},
                  {"spp", p.samplesPerPixel},
                  {"split", p.split},
                  {"maxDepth", p.maxDepth},
                  {"clampDistance", p.clampDistance},
                  {"discontinuity", p.discontinuity},
                  {"seed", p.seed},
                  {"dependent", p.dependent}});
    // Written only when on, so that caches without them keep their bytes.
    if (p.compensationRays > 0) j["compensationRays"] = p.compensationRays;
    if (p.stratified) j["stratified"] = true;
    if (p.surface) {
        j["surface"] = true;
        j["texelSize"] = p.texelSize;
        j["texelBudget"] = p.texelBudget;
    }
}

void readParameters(const Fields& f, BuildParameters& p) {
    if (f.has("resolution")) {
        auto wh = f.numbers("resolution", 2);
        if (wh[0] != static_cast<int>(wh[0]) || wh[1] != static_cast<int>(wh[1]))
            f.fail("resolution", "expected two integers");
        p.width = static_cast<int>(wh[0]), p.height = static_cast<int>(wh[1]);
    }
    f.number("spp", p.samplesPerPixel);
    f.number("split", p.split);
    f.number("maxDepth", p.maxDepth);
    f.number("clampDistance", p.clampDistance);
    f.number("discontinuity", p.discontinuity);
    f.number("compensationRays", p.compensationRays);
    f.number("seed", p.seed);
    f.boolean("dependent", p.dependent);
    f.boolean("stratified", p.stratified);
    f.boolean("surface", p.surface);
    f.number("texelSize", p.texelSize);
    f.number("texelBudget", p.texelBudget);
}

}  // namespace

std::string toJson(const BuildSettings& s) {
    json j = {{"program", s.program},
              {"formatVersion", s.formatVersion},
              {"treesPerKey", s.treesPerKey},
              {"keys", keySourceJson(s.keys)},
              {"scene", s.scenePath}};
    writeParameters(s, j);
    if (s.albedoOverride) {
        const glm::vec3& a = *s.albedoOverride;
        j["albedo"] = {a.x, a.y, a.z};
    }
    if (s.shardCount > 0) j["shard"] = {s.shardIndex, s.shardCount};
    if (s.directSamplesPerPixel > 0) j["directSpp"] = s.directSamplesPerPixel;
    return j.dump();
}

BuildSettings buildSettingsFromJson(const std::string& text, const std::string& cacheDir) {
    const json j = json::parse(text, nullptr, false);
    if (!j.is_object())
        throw FileError(cacheDir, "settings",
                        "expected a JSON object, found '" + text.substr(0, 80) + "'");
    BuildSettings s;
    Fields f(j, cacheDir, "settings");
    f.string("program", s.program);
    f.number("formatVersion", s.formatVersion);
    readParameters(f, s);
    f.number("treesPerKey", s.treesPerKey);
    f.number("directSpp", s.directSamplesPerPixel);
    f.string("scene", s.scenePath);
    if (f.has("shard")) {
        auto in = f.numbers("shard", 2);
        const bool whole = in[0] == std::floor(in[0]) && in[1] == std::floor(in[1]);
        if (!whole || !(in[0] >= 0.0 && in[0] < in[1] && in[1] <= 65536.0))
            f.fail("shard", "expected [I, N], integers with 0 ≤ I < N ≤ 65536");
        s.shardIndex = static_cast<uint32_t>(in[0]), s.shardCount = static_cast<uint32_t>(in[1]);
    }
    if (f.has("albedo")) {
        auto a = f.numbers("albedo", 3);
        s.albedoOverride =
            glm::vec3(static_cast<float>(a[0]), static_cast<float>(a[1]), static_cast<float>(a[2]));
    }
    if (f.has("keys")) {
        const json& k = j.at("keys");
        if (!k.is_object()) f.fail("keys", "expected an object");
        Fields kf(k, cacheDir, "settings.keys");
        KeySource& src = s.keys;
        if (kf.has("animation")) {
            src.kind = KeySource::Kind::Animation;
            kf.string("animation", src.name);
            kf.number("frames", src.count);
        } else if (kf.has("light")) {
            src.kind = KeySource::Kind::Light;
            kf.string("light", src.name);
        } else if (kf.has("box")) {
            src.kind = KeySource::Kind::Box;
            src.box = kf.numbers("box", 6);
            kf.number("count", src.count);
        } else if (kf.has("json")) {
            src.kind = KeySource::Kind::JsonFile;
            kf.string("json", src.name);
            kf.number("count", src.count);
        }
    }
    return s;
}

}  // namespace relume
