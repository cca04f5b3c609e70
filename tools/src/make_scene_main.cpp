// relume-make-scene: writes relume's bundled default scene (a Cornell box with
// a point light circling below the ceiling) as a self-contained .gltf.
#include "relume/core/cli.h"
#include "relume/core/error.h"
#include "relume/core/log.h"
#include "relume/scene/gltf_writer.h"
#include "relume/tools/make_scene.h"

namespace relume {

int makeSceneMain(int argc, const char* const* argv) {
    return cli::guardedMain("relume-make-scene", [&] {
        cli::Args args(
            "relume-make-scene",
            "Writes the bundled default scene: a 2 m Cornell box (open towards the camera) with a\n"
            "point light on a LINEAR translation animation, as one self-contained .gltf file.");
        args.positional("OUT.gltf", "the file to write");
        args.value("--keys", "K", "keyframes of the light animation, at 24 frames/s (default 24)");
        args.value("--watts", "W", "power of the point light in watts (default 15)");
        if (!args.parse(argc, argv)) return 0;
        int keys = static_cast<int>(args.integer("--keys", 24, 1, 100000));
        double watts = args.number("--watts", 15.0);
        if (!(watts > 0)) throw UsageError("--watts", "must be positive");
        defaultCornellScene(keys, static_cast<float>(watts)).write(args.positionals()[0]);
        log::info("wrote " + args.positionals()[0]);
        return 0;
    });
}

}  // namespace relume
