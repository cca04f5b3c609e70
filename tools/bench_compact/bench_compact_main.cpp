// relume-bench-compact CACHE: the candidates for a compact playback
// representation (candidates.h; docs/benchmarks.md "Compact playback
// candidates").
#include <string>

#include "candidates.h"
#include "relume/core/cli.h"
#include "relume/core/error.h"

namespace relume {
namespace {

int benchCompactMain(int argc, const char* const* argv) {
    return cli::guardedMain("relume-bench-compact", [&]() -> int {
        cli::Args args("relume-bench-compact",
                       "Measures candidate compact playback representations of a cache (low-rank "
                       "tiles, tree clusters)\nagainst the exact combine for random lights.");
        args.positional("CACHE", "a complete cache");
        args.value("--ranks", "R,...", "fixed ranks per tile (default 4,8,16,32,64)");
        args.value("--tolerances", "T,...",
                   "Frobenius tolerances per tile (default 0.1,0.05,0.02)");
        args.value("--groups", "M,...", "trees per cluster (default 2,4,8,16)");
        args.value("--lights", "N", "random test lights (default 8)");
        args.value("--threads", "T", "threads (default: all cores)");
        if (!args.parse(argc, argv)) return 0;
        bench_compact::CandidateOptions o;
        o.ranks = bench_compact::positiveList(args.get("--ranks", "4,8,16,32,64"), "--ranks");
        o.tolerances =
            bench_compact::positiveList(args.get("--tolerances", "0.1,0.05,0.02"), "--tolerances");
        o.groups = bench_compact::positiveList(args.get("--groups", "2,4,8,16"), "--groups");
        o.lights = static_cast<int>(args.integer("--lights", 8, 1, 1000));
        o.threads = static_cast<int>(args.integer("--threads", 0, 0, 1024));
        bench_compact::measureCandidates(args.positionals()[0], o);
        return 0;
    });
}

}  // namespace
}  // namespace relume

int main(int argc, char** argv) {
    return relume::benchCompactMain(argc, argv);
}
