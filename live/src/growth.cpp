#include "relume/live/growth.h"

#include "relume/core/cli.h"
#include "relume/core/error.h"
#include "relume/scene/scene.h"

namespace relume {
namespace {

// The value of `name` or of its `alias` (UsageError when both are given).
std::string flagGiven(const cli::Args& args, const std::string& name, const std::string& alias) {
    if (!alias.empty() && args.has(alias)) {
        if (args.has(name)) throw UsageError(alias, "give " + name + " or " + alias + ", not both");
        return alias;
    }
    return name;
}

}  // namespace

void declareGrowthFlags(cli::Args& args, const std::string& modeFlag,
                        const std::string& threadsDefault) {
    args.flag(modeFlag == "--online" ? "--grow" : "--online", "the same as " + modeFlag);
    args.value(
        "--grow-coverage", "C",
        "with " + modeFlag + ": the coverage below which a light grows trees (default 0.99)");
    args.value("--grow-trees", "N", "with " + modeFlag + ": trees per grown position (default 32)");
    args.value("--grow-threads", "T",
               "with " + modeFlag + ": the growth's threads (default: " + threadsDefault + ")");
    args.value("--online-coverage", "C", "the same as --grow-coverage");
    args.value("--online-trees", "N", "the same as --grow-trees");
}

bool growthAsked(const cli::Args& args) {
    return args.has("--online") || args.has("--grow");
}

GrowthOptions growthOptionsFromArgs(const cli::Args& args, bool enabled,
                                    const std::string& modeFlag) {
    const std::string coverage = flagGiven(args, "--grow-coverage", "--online-coverage");
    const std::string trees = flagGiven(args, "--grow-trees", "--online-trees");
    for (const std::string& flag : {coverage, trees, std::string("--grow-threads")})
        if (args.has(flag) && !enabled) throw UsageError(flag, "only applies with " + modeFlag);
    GrowthOptions o;
    o.coverage = args.number(coverage, 0.99, 0.0, 1.0);
    o.treesPerKey = static_cast<uint32_t>(args.integer(trees, 32, 1, 1000000));
    o.threads = static_cast<int>(args.integer("--grow-threads", 0, 0, 1024));
    return o;
}

float CacheGrowth::nearKeyDistance(const CachePlayer& player) {
    return 0.01f * player.scene().bounds.diagonal();
}

long CacheGrowth::keyNear(const CachePlayer& player, const glm::vec3& x) {
    const std::vector<PunctualLight> keys = player.keyLights();
    long best = -1;
    float bestDistance = nearKeyDistance(player);
    for (size_t k = 0; k < keys.size(); ++k) {
        const float d = glm::distance(keys[k].positionWorld, x);
        if (d < bestDistance) best = static_cast<long>(k), bestDistance = d;
    }
    return best;
}

std::vector<PunctualLight> CacheGrowth::poorlyCovered(const CachePlayer& player,
                                                      const std::vector<PunctualLight>& lights,
                                                      const std::vector<double>& coverage) const {
    std::vector<PunctualLight> keys;
    for (size_t l = 0; l < coverage.size() && l < lights.size(); ++l) {
        if (coverage[l] >= options_.coverage || keyNear(player, lights[l].positionWorld) >= 0)
            continue;
        PunctualLight key;
        key.positionWorld = lights[l].positionWorld;
        keys.push_back(key);
    }
    return keys;
}

}  // namespace relume
