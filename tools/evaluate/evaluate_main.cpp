// relume-evaluate: the paper's evaluation (evaluation.h), reproducible.
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "evaluation.h"
#include "relume/core/cli.h"
#include "relume/core/error.h"
#include "relume/core/file.h"
#include "relume/core/log.h"
#include "relume/core/parse.h"

int main(int argc, char** argv) {
    using namespace relume;
    namespace fs = std::filesystem;
    return cli::guardedMain("relume-evaluate", [&] {
        cli::Args args("relume-evaluate",
                       "The paper's evaluation on a scene with an animated light: writes "
                       "REPORT/report.md, PNG image strips and SVG plots.");
        args.positional("SCENE", "a glTF scene with an animated point light and a camera");
        args.value("-o", "REPORT", "the folder to write (created)");
        args.value("--resolution", "WxH", "image size (default 96x96)");
        args.value("--frames", "F", "frames of the long comparison (default 100)");
        args.value("--reference-trees", "N",
                   "trees per key of the high-sample reference (default 64)");
        args.value("--seeds", "S", "seeds averaged in the bias check (default 32)");
        args.value("--threads", "T", "threads (default: all cores)");
        args.flag("--no-path-tracer", "skip relume-reference in the bias check");
        args.value("--parts", "LIST", "which parts to run: any of A,B,C,D (default all)");
        args.value("--d-resolution", "WxH", "part D's image size (default 300x300)");
        args.value("--d-frames", "LIST",
                   "part D's frames, 1-based (default: the first, middle and last)");
        args.value("--reference-spp", "N", "part D's reference samples per pixel (default 16384)");
        args.value("--tracer-spp", "LIST",
                   "part D's path-tracer rows, samples per pixel (default 256,1024,4096)");
        args.value("--reference-dir", "DIR",
                   "where part D keeps its reference frames and finds those of an earlier run "
                   "(default REPORT/references)");
        if (!args.parse(argc, argv)) return 0;
        if (!args.has("-o")) throw UsageError("-o", "a report folder is required");
        log::setVerbose(false);
        evaluation::Context c;
        c.scenePath = args.positionals()[0];
        c.out = args.get("-o");
        c.scratch = c.out + "/caches";
        if (args.has("--resolution")) parseResolution(args.get("--resolution"), c.width, c.height);
        c.threads = static_cast<int>(args.integer("--threads", 0, 0, 1024));
        const auto frames = static_cast<size_t>(args.integer("--frames", 100, 3, 100000));
        const auto refTrees =
            static_cast<uint32_t>(args.integer("--reference-trees", 64, 2, 100000));
        const int seeds = static_cast<int>(args.integer("--seeds", 32, 2, 1000));
        std::string parts = args.has("--parts") ? args.get("--parts") : "A,B,C,D";
        for (char ch : parts)
            if (ch != ',' && (ch < 'A' || ch > 'D'))
                throw UsageError("--parts", "expected letters among A,B,C,D, got '" + parts + "'");
        auto runs = [&](char part) { return parts.find(part) != std::string::npos; };
        evaluation::PartD d;
        if (args.has("--d-resolution"))
            parseResolution(args.get("--d-resolution"), d.width, d.height);
        if (args.has("--d-frames"))
            for (long f : evaluation::positiveList("--d-frames", args.get("--d-frames")))
                d.frames.push_back(static_cast<size_t>(f));
        d.referenceSpp = static_cast<int>(args.integer("--reference-spp", 16384, 1, 1 << 20));
        if (args.has("--tracer-spp")) {
            d.tracerSpp.clear();
            for (long v : evaluation::positiveList("--tracer-spp", args.get("--tracer-spp")))
                d.tracerSpp.push_back(static_cast<int>(v));
        }
        d.referenceDir =
            args.has("--reference-dir") ? args.get("--reference-dir") : c.out + "/references";
        d.command = "relume-evaluate";
        for (int i = 1; i < argc; ++i) d.command += std::string(" ") + argv[i];
        fs::create_directories(c.scratch);
        c.scene = loadGltf(c.scenePath);
        c.camera = c.scene.camera();
        const SceneLight& light = c.scene.light();
        std::ostringstream md;
        evaluation::writeReportHeader(c, frames, refTrees, seeds, md);

        if (runs('D')) equalTime(c, d);
        if (runs('D')) evaluation::equalTime(c, d);
        if (!runs('A') && !runs('B') && !runs('C')) {
            fs::remove_all(c.scratch);
            return 0;
        }
        if (runs('A')) evaluation::figures(c, light, md);
        if (runs('B')) evaluation::equalPrecomputeTime(c, light, frames, refTrees, md);
        if (runs('C'))
            evaluation::biasCheck(c, light, frames, seeds, !args.has("--no-path-tracer"), md);
        fs::remove_all(c.scratch);
        writeFileAtomically(c.out + "/report.md", md.str());  // never through a link there
        std::printf("wrote %s/report.md\n", c.out.c_str());
        return 0;
    });
}
