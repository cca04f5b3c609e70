#include "append_process.h"

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <sstream>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "relume/cache_format/reader.h"
#include "relume/core/file.h"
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
    // Both files are created exclusively, never through a link planted at
    // their names in the work directory (relume/core/file.h says why).
    try {
        writeFileAtomically(keysPath, nlohmann::json{{"keys", list}}.dump());
    } catch (const std::exception& e) {
        return e.what();
    }
    // The child's stderr: a leftover of an earlier session's failed append
    // (or a link) is unlinked, never followed, and the log created anew; the
    // child gets it as fd 2, and its last line is read back through our fd.
    ::unlink(logPath.c_str());
    const int logFd =
        ::open(logPath.c_str(), O_RDWR | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
    if (logFd < 0) {
        const int error = errno;
        std::error_code ec;
        fs::remove(keysPath, ec);
        return fmt::format(
            "{}: cannot create the log file: {}{}", logPath, std::strerror(error),
            error == EEXIST || error == ELOOP ? " (a link or file is in the way)" : "");
    }
    struct CloseOnExit {
        int fd;
        ~CloseOnExit() { ::close(fd); }
    } closeLog{logFd};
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
    posix_spawn_file_actions_adddup2(&actions, logFd, 2);  // dup2 clears O_CLOEXEC on fd 2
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
            std::string text, line, last;
            char chunk[4096];
            for (off_t at = 0;;) {
                const ssize_t n = ::pread(logFd, chunk, sizeof chunk, at);
                if (n < 0 && errno == EINTR) continue;
                if (n <= 0) break;
                text.append(chunk, static_cast<size_t>(n));
                at += n;
            }
            std::istringstream in(text);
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
