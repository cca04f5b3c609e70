// The tables of relume-bench-online (tables.h).
#include "tables.h"

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <functional>
#include <mutex>
#include <stdexcept>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/task_arena.h>

#include "relume/core/stopwatch.h"
#include "relume/live/growth.h"
#include "relume/live/live_engine.h"
#include "relume/player/player.h"
#include "relume/player/trajectory.h"
#include "relume/precompute/precompute.h"
#include "relume/scene/scene.h"
#include "relume/transport/transport.h"

namespace relume::bench_online {
namespace {

constexpr double kMiB = 1024.0 * 1024.0;

// relume-precompute's command line, in this process (its summary goes to stderr).
void precompute(const std::vector<std::string>& args) {
    std::vector<const char*> argv{"relume-precompute"};
    for (const std::string& a : args) argv.push_back(a.c_str());
    argv.push_back("--quiet");
    argv.push_back("--force");
    if (precomputeMain(static_cast<int>(argv.size()), argv.data()) != 0) {
        std::string command = "relume-precompute";
        for (const std::string& a : args) command += " " + a;
        throw std::runtime_error(command + " failed");
    }
}

// The bundled scene's cache of the paper's setting: the light's animation
// resampled to 4 keys, one tree each, 256×256; `discontinuity` 0: off.
void buildPaperCache(const Setup& s, const std::string& dir, int discontinuity) {
    std::vector<std::string> args{s.bundled, "-o", dir, "--resolution", "256x256", "--frames", "4"};
    if (discontinuity > 0) {
        args.push_back("--discontinuity");
        args.push_back(std::to_string(discontinuity));
    }
    precompute(args);
}

// `frames` positions on the circle of the bundled scene's light (center
// (1, 1.45, 1), radius 0.55), one per line: relume-player's CSV trajectory.
std::string writeCircle(const Setup& s) {
    const std::string path = s.scratch + "/traj.csv";
    std::FILE* f = std::fopen(path.c_str(), "w");
    if (!f) throw std::runtime_error(path + ": cannot write");
    for (int i = 0; i < s.frames; ++i) {
        const double theta = 2.0 * M_PI * i / s.frames;
        std::fprintf(f, "%.6f,1.45,%.6f\n", 1.0 + 0.55 * std::cos(theta),
                     1.0 + 0.55 * std::sin(theta));
    }
    std::fclose(f);
    return path;
}

PlayerOptions playerOptions(int threads) {
    PlayerOptions o;
    o.threads = threads;
    return o;
}

// relume-player --online's engine: write-behind on, fsync on commit.
LiveOptions liveOptions(int threads) {
    LiveOptions live;
    live.threads = threads;
    live.program = "relume-bench-online";
    return live;
}

// The machine's own Embree rate beside the gather's, for the keys the engine
// shot in a run (keys[firstKey..] of the player, their trees from firstTree).
struct EmbreeRate {
    uint64_t gatherRays = 0;  // the run's gathers' occlusion rays
    uint64_t replayRays = 0;  // the replayed key's
    double gatherSeconds = 0, bareSeconds = 0;
    double gatherRate() const { return static_cast<double>(gatherRays) / gatherSeconds; }
    double bareRate() const { return static_cast<double>(replayRays) / bareSeconds; }
};

// The tiles of a width × height image.
std::vector<std::pair<int, int>> imageTiles(int width, int height) {
    std::vector<std::pair<int, int>> tiles;
    for (int y = 0; y < (height + kTileSize - 1) / kTileSize; ++y)
        for (int x = 0; x < (width + kTileSize - 1) / kTileSize; ++x) tiles.emplace_back(x, y);
    return tiles;
}

uint64_t activeLanes(const std::vector<RayPacket16>& packets) {
    uint64_t n = 0;
    for (const RayPacket16& p : packets)
        for (int l = 0; l < 16; ++l) n += p.tnear[l] <= p.tfar[l];
    return n;
}

// The trees of keys[firstKey..last] shot again with their own streams (the
// engine's very trees: same key indices, same first tree), ready to gather.
GatherInputs shootAgain(const CachePlayer& player, const BuildSettings& settings, uint32_t firstKey,
                        uint32_t lastKey, int threads) {
    const std::vector<Key> keys(player.keys().begin(), player.keys().begin() + lastKey + 1);
    PreparePhases phases;
    GatherInputs in =
        prepareGather(player.scene(), player.camera(), keys, settings, threads, phases, firstKey);
    uint32_t first = 0;
    while (player.trees()[first].key != firstKey) ++first;
    in.forest.firstTree = first;
    return in;
}

// The run's gather rays: the packets of every tree the engine shot, counted
// (the gather traces exactly these); then the last key's packets, recorded
// and replayed bare through occluded16 (coherent, as the gather calls it),
// best of 5.
EmbreeRate embreeRate(const CachePlayer& player, const BuildSettings& settings, uint32_t firstKey,
                      double gatherSeconds, int threads) {
    EmbreeRate r;
    r.gatherSeconds = gatherSeconds;
    const auto lastKey = static_cast<uint32_t>(player.keys().size() - 1);
    const std::vector<std::pair<int, int>> tiles = imageTiles(player.width(), player.height());
    tbb::task_arena arena(threads > 0 ? threads : tbb::this_task_arena::max_concurrency());
    {
        const GatherInputs all = shootAgain(player, settings, firstKey, lastKey, threads);
        arena.execute([&] {
            r.gatherRays = tbb::parallel_reduce(
                tbb::blocked_range<size_t>(0, tiles.size(), 1), uint64_t{0},
                [&](const tbb::blocked_range<size_t>& range, uint64_t acc) {
                    std::vector<RayPacket16> packets;
                    for (size_t i = range.begin(); i < range.end(); ++i) {
                        packets.clear();
                        collectGatherPackets(all.forest, all.gbuffer, *all.tracer, all.gather,
                                             tiles[i].first, tiles[i].second, packets);
                        acc += activeLanes(packets);
                    }
                    return acc;
                },
                std::plus<uint64_t>());
        });
    }
    const GatherInputs one = shootAgain(player, settings, lastKey, lastKey, threads);
    std::vector<RayPacket16> packets;
    for (const auto& [x, y] : tiles)
        collectGatherPackets(one.forest, one.gbuffer, *one.tracer, one.gather, x, y, packets);
    r.replayRays = activeLanes(packets);
    r.bareSeconds = 1e30;
    arena.execute([&] {
        for (int repeat = 0; repeat < 5; ++repeat) {
            const Stopwatch t;
            tbb::parallel_for(tbb::blocked_range<size_t>(0, packets.size(), 64),
                              [&](const tbb::blocked_range<size_t>& range) {
                                  alignas(64) int valid[16];
                                  for (int l = 0; l < 16; ++l) valid[l] = -1;
                                  for (size_t i = range.begin(); i < range.end(); ++i) {
                                      RayPacket16 p = packets[i];
                                      one.tracer->occluded16(valid, p, true);
                                  }
                              });
            r.bareSeconds = std::min(r.bareSeconds, t.seconds());
        }
    });
    return r;
}

void embreeRow(const std::string& name, const EmbreeRate& r, const char* tag = "embree|") {
    std::printf("%s| %s | %.2f M | %.1f | %.3f M | %.1f | **%.0f %%** |\n", tag, name.c_str(),
                static_cast<double>(r.gatherRays) * 1e-6, r.gatherRate() * 1e-6,
                static_cast<double>(r.replayRays) * 1e-6, r.bareRate() * 1e-6,
                100.0 * r.gatherRate() / r.bareRate());
}

// Sums of per-frame seconds over a run, and the writer's queue.
struct WindowRun {
    double open = 0;  // the player and the engine, once
    size_t frames = 0, keysShot = 0;
    double shoot = 0, denominators = 0, gather = 0, add = 0;
    double terms = 0, sum = 0;
    double weights = 0, direct = 0, combine = 0, coverage = 0;
    double total = 0, first = 0, loop = 0, drain = 0;
    std::vector<double> totals;
    double batches = 0, bytes = 0;  // summed over frames
    uint64_t maxBatches = 0, maxBytes = 0, layers = 0, dropped = 0;
    EmbreeRate embree;
};

// relume-player --online --window's loop (OnlinePlayback::renderWindow) on
// the cache at `dir`, timed part by part; no files written but the cache's.
WindowRun runWindow(const Setup& s, const std::string& dir, const std::string& trajectory,
                    size_t window) {
    WindowRun run;
    const std::vector<PunctualLight> path = loadTrajectory(trajectory);
    const Stopwatch opening;
    CachePlayer player(dir, playerOptions(s.threads));
    LiveEngine engine(player, dir, liveOptions(s.threads));
    run.open = opening.seconds();
    const auto firstKey = static_cast<uint32_t>(player.keys().size());
    std::deque<uint32_t> windowKeys;
    const Stopwatch loop;
    for (const PunctualLight& light : path) {
        const Stopwatch frameStart;
        long k = CacheGrowth::keyNear(player, light.positionWorld);
        if (k < 0) {
            PunctualLight key;
            key.positionWorld = light.positionWorld;
            PreparedKey prepared = engine.shoot(key, 1);
            run.shoot += prepared.timing.shoot;
            run.denominators += prepared.timing.denominators;
            run.gather += prepared.timing.gather;
            const Stopwatch adding;
            k = engine.add(std::move(prepared));
            run.add += adding.seconds();
            ++run.keysShot;
        }
        const auto key = static_cast<uint32_t>(k);
        windowKeys.erase(std::remove(windowKeys.begin(), windowKeys.end(), key), windowKeys.end());
        windowKeys.push_back(key);
        while (windowKeys.size() > window) windowKeys.pop_front();
        WindowTiming w;
        const Frame frame = engine.renderWindow(
            {light}, std::vector<uint32_t>(windowKeys.begin(), windowKeys.end()), &w);
        run.terms += w.terms;
        run.sum += w.sum;
        run.weights += frame.timing.visibility;
        run.direct += frame.timing.direct;
        run.combine += frame.timing.combine;
        run.coverage += frame.timing.coverage;
        const WriteBehindStatus status = engine.writeStatus();
        run.batches += static_cast<double>(status.queuedBatches);
        run.bytes += static_cast<double>(status.queuedBytes);
        run.maxBatches = std::max(run.maxBatches, status.queuedBatches);
        run.maxBytes = std::max(run.maxBytes, status.queuedBytes);
        run.totals.push_back(frameStart.seconds());
        run.total += run.totals.back();
        ++run.frames;
    }
    run.loop = loop.seconds();
    const Stopwatch draining;
    engine.flush();
    run.drain = draining.seconds();
    const WriteBehindStatus status = engine.writeStatus();
    run.layers = status.layersWritten;
    run.dropped = status.keysDropped;
    if (!status.error.empty()) throw std::runtime_error(dir + ": write-behind: " + status.error);
    run.embree = embreeRate(player, engine.settings(), firstKey, run.gather, s.threads);
    return run;
}

void windowRow(const std::string& name, const WindowRun& r) {
    const double n = static_cast<double>(r.frames);
    auto ms = [&](double seconds) { return 1e3 * seconds / n; };
    std::vector<double> sorted = r.totals;
    std::sort(sorted.begin(), sorted.end());
    std::printf(
        "window|| %s | %zu | %.0f | %.2f | %.2f | %.2f | %.2f | %.2f + %.2f = %.2f | %.2f | %.2f | "
        "%.2f | "
        "%.2f | %.1f, %.2f MiB (max %llu, %.2f MiB) | %.2f (median %.2f, first %.2f) | **%.0f** "
        "|\n",
        name.c_str(), r.frames, 1e3 * r.open, ms(r.shoot), ms(r.denominators), ms(r.gather),
        ms(r.add), ms(r.terms), ms(r.sum), ms(r.terms + r.sum), ms(r.weights), ms(r.direct),
        ms(r.combine), ms(r.coverage), r.batches / n, r.bytes / n / kMiB,
        static_cast<unsigned long long>(r.maxBatches), static_cast<double>(r.maxBytes) / kMiB,
        ms(r.total), 1e3 * sorted[sorted.size() / 2], 1e3 * r.totals.front(), n / r.loop);
}

// Runs `args` (args[0] a path), its stdout to `out` and stderr to `err`
// (files, truncated); its exit status.
int runProcess(const std::vector<std::string>& args, const std::string& out,
               const std::string& err) {
    std::vector<char*> argv;
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    std::fflush(stdout);
    std::fflush(stderr);
    const pid_t pid = ::fork();
    if (pid < 0) throw std::runtime_error("fork failed");
    if (pid == 0) {
        const int o = ::open(out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        const int e = err == out ? o : ::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        if (o >= 0) ::dup2(o, 1);
        if (e >= 0) ::dup2(e, 2);
        ::execv(argv[0], argv.data());
        ::_exit(127);
    }
    int status = 0;
    ::waitpid(pid, &status, 0);
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

// The lines of the text file at `path` (none when it cannot be read).
std::vector<std::string> readLines(const std::string& path) {
    std::vector<std::string> lines;
    std::FILE* f = std::fopen(path.c_str(), "r");
    if (!f) return lines;
    char buffer[4096];
    while (std::fgets(buffer, sizeof buffer, f)) {
        std::string line(buffer);
        if (!line.empty() && line.back() == '\n') line.pop_back();
        lines.push_back(line);
    }
    std::fclose(f);
    return lines;
}

// This program again, measuring in a process of its own: a process that
// built a cache before has another heap (glibc's mmap threshold raised by the
// build's large frees, so the frames' images no longer fault their pages in
// afresh), and frames there cost less than in relume-player. Returns the
// child's stdout lines.
std::vector<std::string> measureInChild(const Setup& s, std::vector<std::string> args) {
    args.insert(args.begin(),
                {s.binDir + "/relume-bench-online", "--threads", std::to_string(s.threads),
                 "--frames", std::to_string(s.frames), "--scratch", s.scratch});
    const std::string out = s.scratch + "/child.out", err = s.scratch + "/child.err";
    const int rc = runProcess(args, out, err);
    if (rc != 0) {
        std::string text;
        for (const std::string& l : readLines(err)) text += l + "\n";
        throw std::runtime_error("the measuring child exited with status " + std::to_string(rc) +
                                 ": " + text);
    }
    return readLines(out);
}

// The child's lines that begin with `tag` and '|', without it.
std::vector<std::string> tagged(const std::vector<std::string>& lines, const std::string& tag) {
    std::vector<std::string> out;
    for (const std::string& l : lines)
        if (l.rfind(tag + "|", 0) == 0) out.push_back(l.substr(tag.size() + 1));
    return out;
}

}  // namespace

void measureWindow(const Setup& s, const std::string& dir, const std::string& name) {
    const WindowRun run = runWindow(s, dir, s.scratch + "/traj.csv", 256);
    windowRow(name, run);
    std::printf(
        "note|%s: %zu keys shot; the writer committed %llu layers, %llu keys not written; "
        "%.3f s to drain its queue after the last frame.\n",
        name.c_str(), run.keysShot, static_cast<unsigned long long>(run.layers),
        static_cast<unsigned long long>(run.dropped), run.drain);
    embreeRow(name, run.embree);
    std::printf("fps|%.3f\n", static_cast<double>(run.frames) / run.loop);
}

void paperTables(const Setup& s, int runs) {
    writeCircle(s);
    struct Case {
        std::string name;
        int discontinuity;
        std::vector<std::string> lines;  // the median run's (by frames/s)
        std::vector<double> fps;
    };
    std::vector<Case> cases = {{"(a) discontinuity 4×4", 4, {}, {}},
                               {"(b) no discontinuity", 0, {}, {}}};
    for (Case& c : cases) {
        const std::string base = s.scratch + "/paper-base", dir = s.scratch + "/paper";
        buildPaperCache(s, base, c.discontinuity);
        std::vector<std::pair<double, std::vector<std::string>>> measured;
        for (int r = 0; r < runs; ++r) {
            std::filesystem::remove_all(dir);
            std::filesystem::copy(base, dir, std::filesystem::copy_options::recursive);
            std::vector<std::string> lines =
                measureInChild(s, {"--measure-window", dir, "--name", c.name});
            const std::vector<std::string> fps = tagged(lines, "fps");
            if (fps.empty()) throw std::runtime_error("the measuring child printed no frames/s");
            measured.emplace_back(std::stod(fps.front()), std::move(lines));
            c.fps.push_back(measured.back().first);
        }
        std::filesystem::remove_all(dir);
        std::filesystem::remove_all(base);
        std::sort(measured.begin(), measured.end(),
                  [](const auto& a, const auto& b) { return a.first < b.first; });
        c.lines = measured[measured.size() / 2].second;
    }
    // A table: its heading, its header lines, the median runs' rows tagged `tag`.
    auto table = [&](const std::string& heading, const char* header, const char* tag) {
        std::printf("### %s\n\n%s\n", heading.c_str(), header);
        for (const Case& c : cases)
            for (const std::string& l : tagged(c.lines, tag)) std::printf("%s\n", l.c_str());
        std::printf("\n");
    };
    table(fmt::format("The paper's setting through the engine: 256×256, 4 keys × 1 tree, window "
                      "256, one new tree a frame, {} frames, per frame ms (the median of {} runs "
                      "by frames/s)",
                      s.frames, runs),
          "| cache | frames | open + engine (ms, once) | shoot | D | gather | add | window D: "
          "terms + sum | weights | direct | combine | coverage | write queue at frame end: "
          "batches, MiB | total | frames/s |\n| --- | ---: | ---: | ---: | ---: | ---: | ---: | "
          "---: | ---: | ---: | ---: | ---: | ---: | ---: |",
          "window");
    for (const Case& c : cases) {
        for (const std::string& l : tagged(c.lines, "note")) std::printf("%s", l.c_str());
        std::string all;
        for (const double f : c.fps) all += (all.empty() ? "" : ", ") + fmt::format("{:.0f}", f);
        std::printf(" Frames/s of the %d runs: %s.\n", runs, all.c_str());
    }
    std::printf("\n");
    table(
        "The machine's own Embree rate in the same run: the last new key's occlusion packets "
        "replayed bare (occluded16, coherent)",
        "| cache | gather rays of the run | gather Mrays/s | replayed rays | bare occluded16 "
        "Mrays/s | gather / bare |\n| --- | ---: | ---: | ---: | ---: | ---: |",
        "embree");
    std::fflush(stdout);
}

void commandTable(const Setup& s, int runs) {
    const std::string player = s.binDir + "/relume-player";
    std::printf(
        "### The whole command, process start to exit: relume-player CACHE --trajectory "
        "traj.csv --online --window 256 --online-trees 1 -o f/f_%%04d.exr (%d frames)\n\n",
        s.frames);
    if (!std::filesystem::exists(player)) {
        std::printf("(skipped: no %s)\n\n", player.c_str());
        return;
    }
    const std::string trajectory = writeCircle(s);
    std::printf("| cache | runs, s | median s | frames/s |\n| --- | --- | ---: | ---: |\n");
    std::vector<std::string> summaries;
    for (const int disc : {4, 0}) {
        const std::string base = s.scratch + "/command-base";
        const std::string dir = s.scratch + "/command-cache";
        const std::string frames = s.scratch + "/command-frames";
        buildPaperCache(s, base, disc);
        std::vector<double> seconds;
        for (int r = 0; r < runs; ++r) {
            std::filesystem::remove_all(dir);
            std::filesystem::remove_all(frames);
            std::filesystem::copy(base, dir, std::filesystem::copy_options::recursive);
            const std::string log = s.scratch + "/command.log";
            const Stopwatch t;
            const int rc =
                runProcess({player, dir, "--trajectory", trajectory, "--online", "--window", "256",
                            "--online-trees", "1", "-o", frames + "/f_%04d.exr"},
                           log, log);
            seconds.push_back(t.seconds());
            if (rc != 0)
                throw std::runtime_error(player + " exited with status " + std::to_string(rc) +
                                         " (its output: " + log + ")");
        }
        // The last run's own summary: where its time went.
        for (const std::string& l : readLines(s.scratch + "/command.log"))
            if (l.rfind("relume-player: ", 0) == 0 && l.find(" frame(s): ") != std::string::npos &&
                l.find(" in all") != std::string::npos)
                summaries.push_back((disc ? "`--discontinuity 4`: " : "no discontinuity buffer: ") +
                                    l.substr(std::string("relume-player: ").size()));
        std::filesystem::remove_all(base);
        std::filesystem::remove_all(dir);
        std::filesystem::remove_all(frames);
        std::vector<double> sorted = seconds;
        std::sort(sorted.begin(), sorted.end());
        std::string list;
        for (const double v : seconds)
            list += (list.empty() ? "" : ", ") + fmt::format("{:.2f}", v);
        const double median = sorted[sorted.size() / 2];
        std::printf("| %s | %s | %.2f | **%.0f** |\n",
                    disc ? "`--discontinuity 4`" : "no discontinuity buffer", list.c_str(), median,
                    s.frames / median);
    }
    std::printf("\nThe last runs' own summaries (relume-player's last line):\n\n");
    for (const std::string& l : summaries) std::printf("- %s\n", l.c_str());
    std::printf("\n");
    std::fflush(stdout);
}

void growingTable(const Setup& s, const GrowingOptions& o) {
    const std::string scene = s.shared + "/pandora-sauerbraten/pandora.gltf";
    std::printf(
        "### A viewer while the cache grows: pandora-sauerbraten, 1280×720, %u box keys × %u "
        "trees, discontinuity 4×4; keys of %u trees shot at the light's position\n\n",
        o.keys, o.treesPerKey, o.growTrees);
    if (!std::filesystem::exists(scene)) {
        std::printf("(skipped: no %s)\n\n", scene.c_str());
        return;
    }
    const std::string dir = s.scratch + "/pandora";
    const Stopwatch building;
    precompute({scene, "-o", dir, "--resolution", "1280x720", "--camera",
                "eye=14,16,-12.5 target=14.5,15.5,0 fov=75", "--keys-box", "12,15,-11,16,17.5,-8",
                "--keys", std::to_string(o.keys), "--trees-per-key", std::to_string(o.treesPerKey),
                "--discontinuity", "4"});
    std::printf("The cache: built in %.1f s. ", building.seconds());
    const std::vector<std::string> lines =
        measureInChild(s, {"--measure-growing", dir, "--seconds", fmt::format("{}", o.seconds),
                           "--grow-trees", std::to_string(o.growTrees)});
    for (const std::string& l : lines) std::printf("%s\n", l.c_str());
    std::fflush(stdout);
    std::filesystem::remove_all(dir);
}

void measureGrowing(const Setup& s, const GrowingOptions& o, const std::string& dir) {
    CachePlayer player(dir, playerOptions(s.threads));
    LiveEngine engine(player, dir, liveOptions(s.threads));
    const auto firstKey = static_cast<uint32_t>(player.keys().size());
    const size_t treesBefore = player.treeCount();
    PunctualLight light;
    light.positionWorld = glm::vec3(14.0f, 16.25f, -9.5f);  // the key box's center

    struct Viewer {
        size_t frames = 0;
        double weights = 0, direct = 0, combine = 0, coverage = 0, wait = 0, seconds = 0;
    };
    std::mutex renderMutex;
    std::atomic<bool> stop{false};
    // std::mutex is not fair: a loop that locks again right after unlocking
    // keeps it, and the add waits for ever. A viewer renders on demand, with
    // gaps; here it gives way between two frames to an add that waits.
    std::atomic<bool> addWaiting{false};
    auto view = [&](Viewer& v) {
        const Stopwatch start;
        while (!stop) {
            const Stopwatch waiting;
            while (addWaiting && !stop) std::this_thread::yield();
            std::lock_guard<std::mutex> lock(renderMutex);
            v.wait += waiting.seconds();
            const Frame f = player.render({light});
            v.weights += f.timing.visibility;
            v.direct += f.timing.direct;
            v.combine += f.timing.combine;
            v.coverage += f.timing.coverage;
            ++v.frames;
        }
        v.seconds = start.seconds();
    };
    // The viewer alone first (the frames before any growth; its first frame
    // maps the cache), then beside the growth.
    Viewer alone, beside;
    {
        std::thread t([&] { view(alone); });
        std::this_thread::sleep_for(std::chrono::duration<double>(std::min(o.seconds, 3.0)));
        stop = true;
        t.join();
        stop = false;
    }
    struct Grower {
        size_t keys = 0, trees = 0;
        double shoot = 0, denominators = 0, gather = 0, wait = 0, add = 0, seconds = 0;
    } g;
    std::thread viewer([&] { view(beside); });
    {
        const Stopwatch start;
        while (start.seconds() < o.seconds) {
            PreparedKey prepared = engine.shoot(light, o.growTrees);
            g.shoot += prepared.timing.shoot;
            g.denominators += prepared.timing.denominators;
            g.gather += prepared.timing.gather;
            const Stopwatch waiting;
            addWaiting = true;
            std::lock_guard<std::mutex> lock(renderMutex);
            addWaiting = false;
            g.wait += waiting.seconds();
            const Stopwatch adding;
            engine.add(std::move(prepared));
            g.add += adding.seconds();
            ++g.keys;
            g.trees += o.growTrees;
        }
        g.seconds = start.seconds();
    }
    stop = true;
    viewer.join();
    const WriteBehindStatus atEnd = engine.writeStatus();
    const Stopwatch draining;
    engine.flush();
    const double drain = draining.seconds();
    const WriteBehindStatus written = engine.writeStatus();
    if (!written.error.empty()) throw std::runtime_error(dir + ": write-behind: " + written.error);
    const EmbreeRate rate = embreeRate(player, engine.settings(), firstKey, g.gather, s.threads);

    std::printf(
        "%zu trees. The viewer alone: %zu frames in %.2f s, **%.1f frames/s** (%.1f ms a "
        "frame).\n\n",
        treesBefore, alone.frames, alone.seconds, alone.frames / alone.seconds,
        1e3 * alone.seconds / static_cast<double>(alone.frames));
    std::printf(
        "| side | for | count | per second | per item ms: weights | direct | combine | coverage "
        "| waiting for the lock | total |\n| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: "
        "| ---: | ---: |\n");
    const double fn = static_cast<double>(beside.frames);
    std::printf(
        "| viewer (render) | %.1f s | %zu frames | **%.1f frames/s** | %.2f | %.2f | %.2f "
        "| %.2f | %.2f | %.2f |\n",
        beside.seconds, beside.frames, fn / beside.seconds, 1e3 * beside.weights / fn,
        1e3 * beside.direct / fn, 1e3 * beside.combine / fn, 1e3 * beside.coverage / fn,
        1e3 * beside.wait / fn, 1e3 * beside.seconds / fn);
    const double kn = static_cast<double>(g.keys);
    std::printf(
        "\n| side | for | keys | trees added | trees/s | per key ms: shoot | D | gather | waiting "
        "for the lock | add | total |\n| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | "
        "---: | ---: | ---: |\n");
    std::printf(
        "| growth (shoot, add) | %.1f s | %zu | %zu | **%.1f** | %.0f | %.0f | %.0f | %.1f | %.1f "
        "| %.0f |\n\n",
        g.seconds, g.keys, g.trees, static_cast<double>(g.trees) / g.seconds, 1e3 * g.shoot / kn,
        1e3 * g.denominators / kn, 1e3 * g.gather / kn, 1e3 * g.wait / kn, 1e3 * g.add / kn,
        1e3 * g.seconds / kn);
    std::printf(
        "The writer at the growth's end: %llu batches, %.1f MiB queued; %.2f s to drain; %llu "
        "layers committed, %llu keys not written.\n\n",
        static_cast<unsigned long long>(atEnd.queuedBatches),
        static_cast<double>(atEnd.queuedBytes) / kMiB, drain,
        static_cast<unsigned long long>(written.layersWritten),
        static_cast<unsigned long long>(written.keysDropped));
    std::printf(
        "| cache | gather rays of the run | gather Mrays/s (beside the viewer) | replayed rays | "
        "bare occluded16 Mrays/s | gather / bare |\n| --- | ---: | ---: | ---: | ---: | ---: "
        "|\n");
    embreeRow("pandora-sauerbraten, the growth's keys", rate, "");
    std::printf("\n");
}

}  // namespace relume::bench_online
