// relume-view: serves a cache's viewer and scripting API until interrupted.
#include <algorithm>
#include <csignal>
#include <cstdio>
#include <thread>

#include <sys/resource.h>

#include <fmt/format.h>

#include "relume/cache_format/reader.h"
#include "relume/core/cli.h"
#include "relume/core/error.h"
#include "relume/core/log.h"
#include "relume/core/memory.h"
#include "relume/live/growth.h"
#include "relume/view/view.h"

namespace relume {
namespace {

// The server a SIGINT / SIGTERM stops (a signal handler may only set a flag:
// a watcher thread does the stopping).
volatile std::sig_atomic_t stopRequested = 0;
void onSignal(int) {
    stopRequested = 1;
}

}  // namespace

size_t raiseDescriptorLimit(size_t cap) {
    rlimit l{};
    if (getrlimit(RLIMIT_NOFILE, &l) != 0) return 1024;
    const rlim_t want = std::min<rlim_t>(l.rlim_max, static_cast<rlim_t>(cap));
    if (l.rlim_cur < want) {
        l.rlim_cur = want;
        setrlimit(RLIMIT_NOFILE, &l);
        getrlimit(RLIMIT_NOFILE, &l);
    }
    return static_cast<size_t>(l.rlim_cur);
}

int viewMain(int argc, const char* const* argv) {
    // Frames are made and dropped every frame: keep their pages (memory.h).
    reuseFreedBuffersUpTo(size_t{64} << 20);
    return cli::guardedMain("relume-view", [&]() -> int {
        cli::Args args("relume-view",
                       "Lights a relume cache live in the browser: serves a single-page viewer "
                       "and a JSON API\n"
                       "(docs/view.md) on this machine's loopback interface unless --bind says "
                       "otherwise.");
        args.positional("CACHE", "a cache directory written by relume-precompute");
        args.value("--port", "N", "TCP port (default 8080; 0: any free port, printed)");
        args.value("--bind", "ADDR",
                   "address to listen on (default 127.0.0.1; 0.0.0.0 serves every interface)");
        args.value("--export-dir", "DIR",
                   "where POST /api/export (the page's Export EXR) writes; without it export is "
                   "refused");
        args.value("--scene", "FILE",
                   "the scene the cache was built from (default: the path the cache records)");
        args.value("--threads", "T", "render threads (default: all cores)");
        args.value("--http-threads", "N", "connections served at once (default 8)");
        args.value("--moving-budget", "MS",
                   "dynamic resolution of the frame stream's moving frames: when one takes longer "
                   "than MS milliseconds (render and encode), the next ones render at half the "
                   "resolution on each axis (down to a quarter), scaled up by the page; the still "
                   "frame stays full (default 0: off, always full resolution)");
        args.value("--resolution", "WxH",
                   "a surface cache (relume-precompute --surface) only: the size of the frames "
                   "seen from the page's camera (default 640x360)");
        args.value("--spp", "N",
                   "a surface cache only: camera samples per pixel of a still frame, stratified "
                   "(default 4; a moving camera's frames take 1)");
        args.flag("--exact", "always the full combine, even where the cache has a compact part");
        args.flag("--grow",
                  "online mode: where a light is covered under --grow-coverage (or on POST "
                  "/api/grow), shoot trees from it beside the frames, play them at once and write "
                  "them to the cache behind (a new layer)");
        declareGrowthFlags(args, "--grow", "all cores");
        args.value("--window", "N",
                   "with --grow: the online (paper) mode's window, the keys of its last N shots "
                   "(default 256; a still light's frame also weights every key shot where it is)");
        args.value("--converge-trees", "N",
                   "with --grow: at most N trees shot at a still light to converge its frame "
                   "(default 1024; 0: grow mode does not converge, online mode shoots one per "
                   "position)");
        args.flag("--no-verify", "skip chunk checksum verification");
        args.flag("--quiet", "only errors");
        if (!args.parse(argc, argv)) return 0;
        if (args.has("--quiet")) log::setVerbose(false);

        ViewOptions options;
        options.port = static_cast<int>(args.integer("--port", 8080, 0, 65535));
        options.bindAddress = args.get("--bind", "127.0.0.1");
        if (options.bindAddress.empty()) throw UsageError("--bind", "empty address");
        options.exportDir = args.get("--export-dir");
        options.httpThreads = static_cast<int>(args.integer("--http-threads", 8, 1, 256));
        options.player.scenePath = args.get("--scene");
        options.player.threads = static_cast<int>(args.integer("--threads", 0, 0, 1024));
        options.player.verifyChecksums = !args.has("--no-verify");
        options.player.useCompact = !args.has("--exact");
        options.movingBudgetMs = args.number("--moving-budget", 0.0, 0.0, 1e6);
        if (args.has("--resolution"))
            parseResolution(args.get("--resolution"), options.surfaceWidth, options.surfaceHeight);
        if (static_cast<int64_t>(options.surfaceWidth) * options.surfaceHeight > 16384 * 16384)
            throw UsageError("--resolution", "at most 16384 x 16384 pixels");
        options.surfaceSpp = static_cast<int>(args.integer("--spp", 4, 1, 64));
        options.grow = growthAsked(args);
        options.growth = growthOptionsFromArgs(args, options.grow, "--grow");
        for (const char* flag : {"--window", "--converge-trees"})
            if (args.has(flag) && !options.grow) throw UsageError(flag, "only applies with --grow");
        options.window = static_cast<size_t>(args.integer("--window", 256, 1, 1 << 20));
        options.convergeTrees =
            static_cast<uint32_t>(args.integer("--converge-trees", 1024, 0, 1 << 20));

        const std::string cacheDir = args.positionals()[0];
        // The cap below the limit, with room for the cache's files and the growth.
        const size_t descriptors = raiseDescriptorLimit(65536);
        options.maxConnections =
            std::min(options.maxConnections, descriptors > 256 ? descriptors - 128 : 64);
        ViewServer server(cacheDir, options);
        for (const char* flag : {"--resolution", "--spp"})
            if (args.has(flag) && !server.surface())
                throw UsageError(flag, cacheDir +
                                           " is a screen cache: it plays the camera and image it "
                                           "was built for (a cache for any camera is built with "
                                           "relume-precompute --surface)");
        const int port = server.bind();
        const std::string host =
            options.bindAddress == "0.0.0.0" ? std::string("127.0.0.1") : options.bindAddress;
        // The URL on stdout (scripts read it), the rest on stderr.
        std::printf("http://%s:%d/\n", host.c_str(), port);
        std::fflush(stdout);
        log::info(fmt::format(
            "relume-view: serving {} ({}×{}{}, {} trees{}) on {}:{}; Ctrl-C stops", cacheDir,
            server.frameWidth(), server.frameHeight(),
            server.surface() ? fmt::format(" from any camera, {} spp", options.surfaceSpp) : "",
            server.player()->treeCount(), server.player()->playsCompact() ? ", compact" : "",
            options.bindAddress, port));
        std::signal(SIGINT, onSignal);
        std::signal(SIGTERM, onSignal);
        std::thread watcher([&] {
            while (!stopRequested) std::this_thread::sleep_for(std::chrono::milliseconds(50));
            server.stop();
        });
        server.serve();
        stopRequested = 1;
        watcher.join();
        log::info("relume-view: stopped");
        return 0;
    });
}

}  // namespace relume
