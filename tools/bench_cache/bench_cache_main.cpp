// relume-bench-cache: measurements of the cache library that print tables
// (the subcommands make, open-one-tile, combine and merge: tables.h). It
// dispatches on the subcommand; a failure prints its message and exits 1.
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "tables.h"

int main(int argc, char** argv) {
    using namespace relume;
    if (argc < 2) {
        std::fprintf(
            stderr,
            "usage: relume-bench-cache make --out DIR --gib N [--width W --height H "
            "--density D]\n"
            "       relume-bench-cache open-one-tile --cache DIR [--tile T] [--cold yes]\n"
            "       relume-bench-cache combine --cache DIR [--threads N --repeat R --cold yes]\n"
            "       relume-bench-cache merge --out DIR --gib N [--shards K --width W --height H "
            "--copy yes]\n");
        return 2;
    }
    const std::string command = argv[1];
    const bench_cache::Args args{std::vector<std::string>(argv + 2, argv + argc)};
    try {
        if (command == "make") return bench_cache::make(args);
        if (command == "merge") return bench_cache::merge(args);
        if (command == "open-one-tile") return bench_cache::openOneTile(args);
        if (command == "combine") return bench_cache::combine(args);
        std::fprintf(stderr, "relume-bench-cache: unknown command '%s'\n", command.c_str());
        return 2;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "relume-bench-cache: %s\n", e.what());
        return 1;
    }
}
