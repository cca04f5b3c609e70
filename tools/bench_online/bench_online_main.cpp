// relume-bench-online: the online mode's benchmarks of docs/benchmarks.md
// (the tables: tables.h). Caches are built with relume-precompute's library
// into --scratch and deleted.
#include <filesystem>
#include <set>
#include <sstream>
#include <string>

#include <tbb/task_arena.h>

#include "relume/core/cli.h"
#include "relume/core/error.h"
#include "relume/core/log.h"
#include "tables.h"

int main(int argc, char** argv) {
    using namespace relume;
    return cli::guardedMain("relume-bench-online", [&] {
        cli::Args args("relume-bench-online",
                       "Online-mode benchmarks: the paper's setting through the live engine, "
                       "per frame, against\nbare Embree; the whole relume-player --online "
                       "--window command; a viewer while the cache grows.");
        args.value("--bundled", "FILE",
                   "the bundled scene (default build/scenes/cornell-box.gltf)");
        args.value("--shared", "DIR", "the shared scenes folder (default ../shared/scenes)");
        args.value("--scratch", "DIR",
                   "where caches are built and deleted (default /tmp/relume-bench-online)");
        args.value("--threads", "T", "threads (default: all cores)");
        args.value("--frames", "N", "positions on the circle (default 60)");
        args.value("--runs", "N", "runs of tables 1 and 3 per cache (default 3)");
        args.value("--seconds", "S", "how long the viewer and the growth run (default 10)");
        args.value("--pandora-keys", "N", "box keys of the pandora cache (default 16)");
        args.value("--pandora-trees", "N", "trees per key of the pandora cache (default 8)");
        args.value("--grow-trees", "N", "trees per key shot beside the viewer (default 8)");
        args.value("--only", "LIST",
                   "some of the tables: paper, command, growing (comma-separated; default all)");
        args.value("--measure-window", "DIR",
                   "(the tables' own child) one run of tables 1 and 2 on this cache");
        args.value("--name", "NAME", "(with --measure-window) the row's name");
        args.value("--measure-growing", "DIR", "(the tables' own child) table 4 on this cache");
        if (!args.parse(argc, argv)) return 0;
        log::setVerbose(false);
        bench_online::Setup s;
        s.bundled = args.get("--bundled", "build/scenes/cornell-box.gltf");
        s.shared = args.get("--shared", "../shared/scenes");
        s.scratch = args.get("--scratch", "/tmp/relume-bench-online");
        s.threads = static_cast<int>(
            args.integer("--threads", tbb::this_task_arena::max_concurrency(), 1, 1024));
        s.frames = static_cast<int>(args.integer("--frames", 60, 1, 100000));
        // relume-player beside this program.
        s.binDir = std::filesystem::read_symlink("/proc/self/exe").parent_path().string();
        const int runs = static_cast<int>(args.integer("--runs", 3, 1, 1000));
        bench_online::GrowingOptions growing;
        growing.seconds = args.number("--seconds", 10.0, 0.1, 3600.0);
        growing.keys = static_cast<uint32_t>(args.integer("--pandora-keys", 16, 1, 100000));
        growing.treesPerKey = static_cast<uint32_t>(args.integer("--pandora-trees", 8, 1, 100000));
        growing.growTrees = static_cast<uint32_t>(args.integer("--grow-trees", 8, 1, 100000));
        std::set<std::string> tables;
        {
            std::stringstream list(args.get("--only", "paper,command,growing"));
            for (std::string name; std::getline(list, name, ',');) {
                if (name != "paper" && name != "command" && name != "growing")
                    throw UsageError("--only", "unknown table '" + name +
                                                   "' (expected paper, command, growing)");
                tables.insert(name);
            }
        }
        auto wanted = [&](const std::string& name) { return tables.count(name) > 0; };
        if (args.has("--measure-window")) {
            bench_online::measureWindow(s, args.get("--measure-window"), args.get("--name"));
            return 0;
        }
        if (args.has("--measure-growing")) {
            bench_online::measureGrowing(s, growing, args.get("--measure-growing"));
            return 0;
        }
        if (!std::filesystem::exists(s.bundled) && (wanted("paper") || wanted("command")))
            throw FileError(s.bundled, "--bundled", "does not exist");
        std::filesystem::create_directories(s.scratch);
        if (wanted("paper")) bench_online::paperTables(s, runs);
        if (wanted("command")) bench_online::commandTable(s, runs);
        if (wanted("growing")) bench_online::growingTable(s, growing);
        return 0;
    });
}
