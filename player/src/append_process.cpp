#include "append_process.h"

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "relume/cache_format/reader.h"
#include "relume/estimator/build_settings.h"
#include "relume/player/player.h"
#include "relume/player/trajectory.h"
#include "relume/scene/scene.h"

namespace relume {

std::string defaultPrecomputePath() {
    std::error_code ec;
    const auto self = std::filesystem::read_symlink("/proc/self/exe", ec);
    return (self.parent_path() / "relume-precompute").string();
}

float nearKeyDistance(const CachePlayer& player) {
    return 0.01f * player.scene().bounds.diagonal();
}

long keyNear(const CachePlayer& player, const glm::vec3& x) {
    const std::vector<PunctualLight> keys = player.keyLights();
    long best = -1;
    float bestDistance = nearKeyDistance(player);
    for (size_t k = 0; k < keys.size(); ++k) {
        const float d = glm::distance(keys[k].positionWorld, x);
        if (d < bestDistance) best = static_cast<long>(k), bestDistance = d;
    }
    return best;
}

std::vector<PunctualLight> interruptedAppend(const CachePlayer& player, uint32_t* treesPerKey) {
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

std::string appendKeys(const CachePlayer& player, const std::vector<PunctualLight>& keys,
                       const AppendCommand& command, uint64_t serial,
                       const std::function<void(pid_t)>& onStarted) {
    namespace fs = std::filesystem;
    const std::string keysPath =
        (fs::path(command.workDir) / fmt::format("keys-{}.json", serial)).string();
    const std::string logPath =
        (fs::path(command.workDir) / fmt::format("append-{}.log", serial)).string();
    nlohmann::json list = nlohmann::json::array();
    for (const PunctualLight& k : keys) list.push_back(lightToJson(k));
    std::ofstream(keysPath) << nlohmann::json{{"keys", list}}.dump();
    std::vector<std::string> argv = {command.precomputePath,
                                     player.scene().sourcePath,
                                     "-o",
                                     player.reader().directory(),
                                     "--keys-json",
                                     keysPath,
                                     "--trees-per-key",
                                     std::to_string(command.treesPerKey),
                                     "--append",
                                     "--quiet"};
    if (command.threads > 0) {
        argv.push_back("--threads");
        argv.push_back(std::to_string(command.threads));
    }
    const BuildSettings base = buildSettingsFromJson(player.reader().manifest().layerSettings(0),
                                                     player.reader().directory());
    if (base.albedoOverride) {
        const glm::vec3 a = *base.albedoOverride;
        argv.push_back("--albedo");
        argv.push_back(fmt::format("{:.9g},{:.9g},{:.9g}", a.x, a.y, a.z));
    }
    std::vector<char*> args;
    for (std::string& a : argv) args.push_back(a.data());
    args.push_back(nullptr);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&actions, 2, logPath.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                     0644);
    pid_t pid = 0;
    const int spawned = posix_spawn(&pid, args[0], &actions, nullptr, args.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    std::string error;
    if (spawned != 0) {
        error = fmt::format("cannot run {}: {}", command.precomputePath, std::strerror(spawned));
    } else {
        if (onStarted) onStarted(pid);
        int status = 0;
        while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
        }
        if (onStarted) onStarted(0);
        if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
            std::ifstream in(logPath);
            std::string line, last;
            while (std::getline(in, line))
                if (!line.empty()) last = line;
            error = last.empty()
                        ? fmt::format("relume-precompute --append ended with status {}", status)
                        : last;
        }
    }
    std::error_code ec;
    fs::remove(keysPath, ec);
    if (error.empty()) fs::remove(logPath, ec);
    return error;
}

}  // namespace relume
