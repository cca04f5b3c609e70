// relume-bench-player: the player benchmarks of docs/benchmarks.md (the
// tables: tables.h). Caches are built with relume-precompute's library into
// --scratch and deleted.
#include <filesystem>
#include <string>
#include <vector>

#include <tbb/task_arena.h>

#include "relume/core/cli.h"
#include "relume/core/error.h"
#include "relume/core/log.h"
#include "relume/core/parse.h"
#include "relume/scene/camera.h"
#include "tables.h"

int main(int argc, char** argv) {
    using namespace relume;
    return cli::guardedMain("relume-bench-player", [&] {
        cli::Args args(
            "relume-bench-player",
            "Player benchmarks: combine vs streaming read, one-frame latency, playback rate.");
        args.value("--shared", "DIR", "the shared scenes folder (default ../shared/scenes)");
        args.value("--bundled", "FILE",
                   "the bundled scene (default build/scenes/cornell-box.gltf)");
        args.value("--threads", "T", "threads (default: all cores)");
        args.value("--scratch", "DIR",
                   "where caches are built and deleted (default /tmp/relume-bench-player)");
        args.value("--large-trees-per-key", "N",
                   "trees per key of the large cache (default 48: ~1.1 GiB, more than this "
                   "machine's 480 MiB last-level cache)");
        args.flag("--exr-only", "only the EXR writing table (section 4)");
        args.value("--goal", "NAME=CACHE",
                   "only the compact part's goal rows, on this prebuilt cache (repeatable; its "
                   "compact part "
                   "is rebuilt)",
                   true);
        args.value("--goal-tolerance", "T",
                   "relume-compact --tolerance for the --goal rows (repeatable; default 0.01)",
                   true);
        args.value("--direct", "NAME=CACHE",
                   "only the direct layer's shadow rays against bare Embree, on this prebuilt "
                   "cache (repeatable)",
                   true);
        args.value("--walk", "NAME=CACHE",
                   "only a walk-through on this prebuilt surface cache against bare Embree "
                   "(repeatable; needs --trajectory)",
                   true);
        args.value("--trajectory", "FILE",
                   "--walk's JSON trajectory, a camera in every frame (tools/walks/orbit_walk.py)");
        args.value("--resolution", "WxH", "--walk's frame size (default 1280x720)");
        args.value("--spp", "N", "--walk's camera samples per pixel (default 1)");
        if (!args.parse(argc, argv)) return 0;
        if (args.has("--walk")) {
            if (!args.has("--trajectory"))
                throw UsageError("--walk", "needs --trajectory FILE (a camera in every frame)");
            log::setVerbose(false);
            int width = 1280, height = 720;
            if (args.has("--resolution")) parseResolution(args.get("--resolution"), width, height);
            bench_player::walkTable(
                args.all("--walk"), args.get("--trajectory"), width, height,
                static_cast<int>(args.integer("--spp", 1, 1, 64)),
                static_cast<int>(
                    args.integer("--threads", tbb::this_task_arena::max_concurrency(), 1, 1024)));
            return 0;
        }
        if (args.has("--direct")) {
            log::setVerbose(false);
            bench_player::directTable(
                args.all("--direct"),
                static_cast<int>(
                    args.integer("--threads", tbb::this_task_arena::max_concurrency(), 1, 1024)));
            return 0;
        }
        if (args.has("--goal")) {
            log::setVerbose(false);
            std::vector<double> tolerances;
            for (const std::string& t : args.all("--goal-tolerance"))
                tolerances.push_back(parse::number(t, "--goal-tolerance"));
            if (tolerances.empty()) tolerances.push_back(0.01);
            const int goalThreads = static_cast<int>(
                args.integer("--threads", tbb::this_task_arena::max_concurrency(), 1, 1024));
            bench_player::goalTable(args.all("--goal"), tolerances, goalThreads);
            return 0;
        }
        const bool exrOnly = args.has("--exr-only");
        log::setVerbose(false);
        const int threads = static_cast<int>(
            args.integer("--threads", tbb::this_task_arena::max_concurrency(), 1, 1024));
        const std::string shared = args.get("--shared", "../shared/scenes");
        const std::string bundled = args.get("--bundled", "build/scenes/cornell-box.gltf");
        const std::string scratch = args.get("--scratch", "/tmp/relume-bench-player");
        std::filesystem::create_directories(scratch);
        const std::string cornell = shared + "/cornell-moving-light/cornell-moving-light.gltf";
        if (!exrOnly) {
            const auto largeTrees =
                static_cast<uint32_t>(args.integer("--large-trees-per-key", 48, 1, 100000));
            bench_player::interactiveTables(bundled, scratch, threads, largeTrees);
            // 3. The 100-key cornell-moving-light animation at 300×300.
            bench_player::playbackTable(cornell, scratch, threads);
        }  // !exrOnly

        // 4. Writing the 100 frames of the cornell-moving-light animation.
        if (std::filesystem::exists(cornell)) bench_player::exrTable(cornell, scratch, threads);
        return 0;
    });
}
