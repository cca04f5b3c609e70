#include "relume/live/growth.h"

#include <filesystem>

#include <signal.h>
#include <unistd.h>

#include <fmt/format.h>

#include "append_process.h"
#include "relume/cache_format/reader.h"
#include "relume/core/cli.h"
#include "relume/core/error.h"
#include "relume/scene/scene.h"

namespace relume {
namespace {

// SIGCONT after SIGTERM: a child someone stopped (SIGSTOP, Ctrl-Z) acts on
// SIGTERM only once it runs.
void terminateChild(pid_t child) {
    kill(child, SIGTERM);
    kill(child, SIGCONT);
}

// The value of `name` or of its `alias` (UsageError when both are given).
std::string flagGiven(const cli::Args& args, const std::string& name, const std::string& alias) {
    if (!alias.empty() && args.has(alias)) {
        if (args.has(name)) throw UsageError(alias, "give " + name + " or " + alias + ", not both");
        return alias;
    }
    return name;
}

}  // namespace

void declareGrowthFlags(cli::Args& args, const std::string& modeFlag, const std::string& program,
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
    args.value("--precompute", "PATH",
               "with " + modeFlag + ": the relume-precompute to run (default: the one beside " +
                   program + ")");
}

bool growthAsked(const cli::Args& args) {
    return args.has("--online") || args.has("--grow");
}

GrowthOptions growthOptionsFromArgs(const cli::Args& args, bool enabled,
                                    const std::string& modeFlag) {
    const std::string coverage = flagGiven(args, "--grow-coverage", "--online-coverage");
    const std::string trees = flagGiven(args, "--grow-trees", "--online-trees");
    for (const std::string& flag :
         {coverage, trees, std::string("--grow-threads"), std::string("--precompute")})
        if (args.has(flag) && !enabled) throw UsageError(flag, "only applies with " + modeFlag);
    GrowthOptions o;
    o.coverage = args.number(coverage, 0.99, 0.0, 1.0);
    o.treesPerKey = static_cast<uint32_t>(args.integer(trees, 32, 1, 1000000));
    o.threads = static_cast<int>(args.integer("--grow-threads", 0, 0, 1024));
    o.precomputePath = args.get("--precompute");
    return o;
}

CacheGrowth::CacheGrowth(std::string cacheDir, PlayerOptions playerOptions, GrowthOptions options,
                         const std::string& program, const std::string& flag)
    : cacheDir_(std::move(cacheDir)),
      playerOptions_(std::move(playerOptions)),
      options_(std::move(options)) {
    if (options_.precomputePath.empty()) options_.precomputePath = defaultPrecomputePath();
    if (access(options_.precomputePath.c_str(), X_OK) != 0)
        throw FileError(options_.precomputePath, flag,
                        "relume-precompute is not there (or not executable): give it with "
                        "--precompute PATH");
    workDir_ =
        (std::filesystem::temp_directory_path() / fmt::format("{}-{}", program, getpid())).string();
}

CacheGrowth::~CacheGrowth() {
    stop();
    std::lock_guard<std::mutex> lock(appendMutex_);  // a running append's files
    std::error_code ec;
    std::filesystem::remove_all(workDir_, ec);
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

std::vector<PunctualLight> CacheGrowth::interruptedLayer(const CachePlayer& player,
                                                         uint32_t* treesPerKey) {
    const cache::CacheReader& reader = player.reader();
    if (reader.isComplete() || reader.layers().size() < 2) return {};
    const auto layers = reader.layers();
    const cache::LayerRecord& last = layers[layers.size() - 1];
    const std::vector<PunctualLight> keys = player.keyLights();
    std::vector<PunctualLight> out(keys.begin() + last.firstKey,
                                   keys.begin() + last.firstKey + last.keyCount);
    if (treesPerKey) *treesPerKey = reader.keys()[last.firstKey].treesShot;
    return out;
}

std::string CacheGrowth::append(const CachePlayer& player, const std::vector<PunctualLight>& keys,
                                uint32_t treesPerKey) {
    std::lock_guard<std::mutex> serial(appendMutex_);
    if (stopping()) return "stopped";
    std::error_code ec;
    std::filesystem::create_directories(workDir_, ec);
    AppendCommand command;
    command.precomputePath = options_.precomputePath;
    command.workDir = workDir_;
    command.treesPerKey = treesPerKey;
    command.threads = options_.threads;
    return appendKeys(player, keys, command, ++appends_, [this](pid_t child) {
        std::lock_guard<std::mutex> lock(mutex_);
        child_ = child;
        if (child > 0 && stopping_) terminateChild(child);
    });
}

std::shared_ptr<CachePlayer> CacheGrowth::reopen() const {
    return std::make_shared<CachePlayer>(cacheDir_, playerOptions_);
}

void CacheGrowth::stop() {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
    if (child_ > 0) terminateChild(child_);
}

bool CacheGrowth::stopping() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return stopping_;
}

}  // namespace relume
