// Playing a list of frames into files (relume-player's loop) and the frame
// file itself: the combined image, the EXR layers and the header every frame
// file carries, relume-view's exports included.
#pragma once

#include <cstddef>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "relume/core/image.h"
#include "relume/player/player.h"
#include "relume/scene/light.h"

namespace relume {

// The combined image of a frame: direct + indirect per pixel, a layer left
// out adding 0. The one place the two layers are summed.
ImageRGB combinedImage(const Frame& frame, bool direct = true, bool indirect = true);

// The `relume:lights` attribute of a frame file: its lights as a JSON array of
// trajectory light objects (lightToJson, relume/player/trajectory.h), so that
// {"frames": [{"lights": ARRAY}]} plays the frame again.
std::string lightsAttribute(const std::vector<PunctualLight>& lights);

// A frame's images as its file holds them: the combined image ("" layer)
// and the layers asked for ("direct", "indirect").
struct FrameImages {
    ImageRGB combined, direct, indirect;
    bool hasDirect = true, hasIndirect = true;
};
// Takes the frame's layers (moved out of `frame`) and sums the combined image.
FrameImages frameImages(Frame&& frame, bool direct = true, bool indirect = true);
// The EXR layers of `images` (pointers into it: it outlives them).
std::vector<ExrLayer> frameLayers(const FrameImages& images);
// The header every frame file carries: relume:renderer, relume:cache and
// relume:lights.
std::map<std::string, std::string> frameAttributes(const std::string& renderer,
                                                   const std::string& cacheDir,
                                                   const std::vector<PunctualLight>& lights);

struct PlaybackOptions {
    std::string cacheDir;  // recorded in each file's header and in messages
    // A file, or a pattern with one %d field (relume/core/frame_path.h) when
    // more than one frame is played.
    std::string output;
    size_t first = 1, last = 0;                 // 1-based, inclusive; last 0: the last frame
    bool useDirect = true, useIndirect = true;  // the layers summed and written
    bool noReuse = false;                       // frame f is key f - 1 with its own trees alone
    bool progressive = false;                   // the progressive combine under budgetMs
    double budgetMs = 0.0;
    bool png = false;  // also a tone-mapped sRGB preview beside each file
    float exposure = 0.0f;
    ExrWriteOptions exr;
    int exrThreads = 0;
    size_t queueDepth = 0;  // frames waiting to be written (WriteQueue); 0: in turn
    bool quiet = false;     // no per-frame lines or progress bar
    // What the frames show, logged before they play; empty: the cache's own
    // camera (a surface cache's view says its own).
    std::string viewDescription;
};

// Renders frame `f` (1-based) of `lights`. The default renders with the
// options' combine: noReuse, progressive (seeded with f) or render().
using FrameRenderer = std::function<Frame(size_t f, const std::vector<PunctualLight>& lights)>;

struct PlaybackReport {
    size_t frames = 0;
    double worstCoverage = 1.0;
    std::string firstPath, lastPath;
};

// Plays frames options.first..last of `frames` into options.output: checks
// the output (UsageError "-o" when several frames lack a pattern), makes its
// directory, logs what plays, renders each frame with `render` on the player
// `current()` returns (`render` may change it between frames: it is called
// again for every frame; with a queue the player must stay), warns of each
// light under 99 % coverage, writes the files in order (beside rendering
// with a queue) and prints the summary lines on stderr. Throws UsageError,
// cache and I/O errors.
PlaybackReport playFrames(const std::function<CachePlayer&()>& current,
                          const std::vector<std::vector<PunctualLight>>& frames,
                          const PlaybackOptions& options, const FrameRenderer& render = {});

// The frames relume-player plays, each a set of lights: one frame of the
// `lightSpecs` (--light "pos=..."; at most kMaxLightsPerFrame) when given, else
// the frames of the trajectory file at `trajectoryPath` when given, else the
// cache's key lights one per frame. Each light is checked against the scene:
// UsageError("--light", ...), or FileError naming the trajectory (or the
// cache) and the frame.
std::vector<std::vector<PunctualLight>> framesToPlay(const CachePlayer& player,
                                                     const std::vector<std::string>& lightSpecs,
                                                     const std::string& trajectoryPath,
                                                     const std::string& cacheDir);

// "pos=x,y,z intensity=r,g,b [spot=dx,dy,dz,inner,outer]": a light in a message.
std::string describeLight(const PunctualLight& light);

}  // namespace relume
