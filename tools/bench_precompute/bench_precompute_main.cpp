// relume-bench-precompute: the precompute benchmarks of docs/benchmarks.md
// (the tables: tables.h). It builds the scenes to measure, prints each
// table's heading and header, and the rows come from tables.cpp.
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <tbb/task_arena.h>

#include "relume/core/cli.h"
#include "relume/core/error.h"
#include "relume/core/log.h"
#include "relume/scene/ray_tracer.h"
#include "relume/scene/scene.h"
#include "relume/transport/keys.h"
#include "tables.h"

int main(int argc, char** argv) {
    using namespace relume;
    return cli::guardedMain("relume-bench-precompute", [&] {
        cli::Args args(
            "relume-bench-precompute",
            "Precompute benchmarks: gather vs bare Embree, the paper's setting, clamp bias.");
        args.value("--shared", "DIR", "the shared scenes folder (default ../shared/scenes)");
        args.value("--bundled", "FILE",
                   "the bundled scene (default build/scenes/cornell-box.gltf)");
        args.value("--threads", "T", "threads (default: all cores)");
        args.value("--scratch", "DIR",
                   "where the paper-setting caches are written and deleted (default /tmp)");
        if (!args.parse(argc, argv)) return 0;
        log::setVerbose(false);
        int threads = static_cast<int>(
            args.integer("--threads", tbb::this_task_arena::max_concurrency(), 1, 1024));
        std::string shared = args.get("--shared", "../shared/scenes");
        std::string bundled = args.get("--bundled", "build/scenes/cornell-box.gltf");

        std::vector<bench_precompute::Setup> gatherScenes;
        {
            bench_precompute::Setup b;
            b.name = "bundled cornell-box (24 keys)";
            b.scene = loadGltf(bundled);
            b.camera = b.scene.camera();
            b.keys = keysFromAnimation(b.scene.light(), b.scene.light().frameTimes(), 1);
            b.width = b.height = 256;
            gatherScenes.push_back(std::move(b));
        }
        std::string pandora = shared + "/pandora-sauerbraten/pandora.gltf";
        if (std::filesystem::exists(pandora)) {
            bench_precompute::Setup p;
            p.name = "pandora-sauerbraten (32 box keys)";
            p.scene = loadGltf(pandora);
            p.camera = parseCameraSpec("eye=14,16,-12.5 target=14.5,15.5,0 fov=75");
            p.keys = keysFromBox({12, 15, -11}, {16, 17.5f, -8}, 32, 1, 1);
            p.width = p.height = 256;
            gatherScenes.push_back(std::move(p));
        }
        std::printf("## Gather throughput vs bare Embree (%d threads)\n\n", threads);
        {
            const RayTracer probe(gatherScenes.front().scene);
            std::printf("Embree ISA: %s (RELUME_EMBREE_ISA); native 16-wide packets: %s\n\n",
                        probe.embreeIsa().c_str(), probe.nativePackets16() ? "yes" : "no");
        }
        std::printf(
            "| scene | triangles | tiles timed | rays | gather Mrays/s | bare occluded16 coherent "
            "| incoherent | "
            "rtcOccluded1M | rtcOccluded1 | gather / bare (coherent 16) |\n");
        std::printf("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
        for (const auto& s : gatherScenes) bench_precompute::gatherTable(s, threads);

        std::string cornell = shared + "/cornell-moving-light/cornell-moving-light.gltf";
        if (std::filesystem::exists(cornell)) {
            bench_precompute::Setup c;
            c.name = "cornell-moving-light";
            c.scene = loadGltf(cornell);
            c.camera = c.scene.camera();
            c.keys = keysFromAnimation(c.scene.light(), c.scene.light().frameTimes(), 1);
            c.width = c.height = 300;
            std::printf(
                "\n## The paper's setting: 100 keys, 300×300, 1 tree per key, split 10 (%d "
                "threads), seconds\n\n",
                threads);
            std::printf(
                "| scene | discontinuity | load | shoot | D(s) | G-buffer | gather | total | "
                "gather rays | cache MiB |\n");
            std::printf("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
            bench_precompute::paperTable(c, threads, args.get("--scratch", "/tmp"));
            std::printf("\n## Bias of the default clamp (key 1, 2000 trees, 96×96, no reuse)\n\n");
            std::printf(
                "| scene | clamp distance | indirect energy lost to the clamp |\n| --- | --- | --- "
                "|\n");
            bench_precompute::clampTable(c, threads);
        } else {
            std::printf("\n(%s not found: the paper-setting and clamp tables are skipped)\n",
                        cornell.c_str());
        }
        return 0;
    });
}
