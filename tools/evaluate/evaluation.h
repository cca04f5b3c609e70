// The paper's evaluation, reproducible (relume-evaluate). It writes a folder
// with a Markdown report (report.md), PNG image strips and SVG plots:
//
//  A. Figures 4–6 of the paper: a 10-key animation with one tree per key,
//     played without reuse and with reuse, next to a reference of 100 trees
//     per key (no reuse); image strips and RMSE per frame.
//  B. The 100-frame comparison at equal precompute time: independent sampling
//     (no reuse), dependent sampling (no reuse, the same random numbers for
//     every key) and reuse (the independent cache, combined with weights),
//     one tree per key each, against a high-sample reference (many trees per
//     key, combined with reuse); RMSE and flicker per frame, plotted (SVG); a table
//     of means.
//  C. The bias check: on three frames, the reuse estimate averaged over
//     seeds, the high-sample no-reuse estimate and relume-reference's path-
//     traced indirect layer.
//  D. Final quality at equal time: relume-precompute --quality final's build
//     of the whole animation, played and written, against relume-reference
//     at high samples per pixel on a few frames, next to relume-reference's
//     own error at lower sample counts and its times (equal-time.md).
// Parts A–C compare the indirect layer (the direct layer is exact and
// identical in every variant); part D the combined frame, and each layer.
//
// Each part builds its caches under Context::scratch, plays them, and
// appends its section to the report's text; part D writes equal-time.md
// itself. Not thread-safe: one evaluation per process (each part uses every
// thread it is given).
#pragma once

#include <cstddef>
#include <cstdint>
#include <ostream>
#include <string>
#include <vector>

#include "relume/scene/camera.h"
#include "relume/scene/scene.h"

namespace relume::evaluation {

// The scene and where and how large everything is written.
struct Context {
    std::string scenePath, out, scratch;
    Scene scene;
    Camera camera;
    int width = 96, height = 96, threads = 0;
};

// Part D's settings (relume-evaluate --d-* flags).
struct PartD {
    int width = 300, height = 300;
    std::vector<size_t> frames;  // 1-based; empty: first, middle, last
    int referenceSpp = 16384;
    std::vector<int> tracerSpp = {256, 1024, 4096};
    std::string referenceDir;
    std::string command;  // as run, for the report
};

// The report's title and the command and settings that made it.
void writeReportHeader(const Context& c, size_t frames, uint32_t refTrees, int seeds,
                       std::ostream& md);
// A. Figures 4–6: 10 keys along `light`'s animation, one tree per key.
void figures(const Context& c, const SceneLight& light, std::ostream& md);
// B. `frames` frames at equal precompute time, against a reference of
// `refTrees` trees per key.
void equalPrecomputeTime(const Context& c, const SceneLight& light, size_t frames,
                         uint32_t refTrees, std::ostream& md);
// C. The bias check over `seeds` seeds, with relume-reference's path-traced
// layer when `pathTracer`.
void biasCheck(const Context& c, const SceneLight& light, size_t frames, int seeds, bool pathTracer,
               std::ostream& md);
// D. Final quality at equal time: writes REPORT/equal-time.md.
void equalTime(const Context& c, const PartD& d);

// A comma-separated list of integers in [1, 1000000] (UsageError naming
// `flag` otherwise).
std::vector<long> positiveList(const char* flag, const std::string& text);

}  // namespace relume::evaluation
