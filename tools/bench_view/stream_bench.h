// relume-bench-view --stream: the frame stream (GET /api/stream) without a
// browser: light states sent at a fixed rate along a path through the keys'
// box, the frames read as they come; latency from a state sent to the first
// frame received that includes it, frames received per second while the
// states flow, and the time from the last state to its final frame.
#pragma once

#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

namespace relume {

struct StreamBenchOptions {
    int port = 0;
    double rate = 60.0;    // states per second
    double seconds = 3.0;  // how long states are sent
    nlohmann::json keyBoundsMin, keyBoundsMax;
};

struct StreamBenchResult {
    uint64_t states = 0, frames = 0, movingFrames = 0, passesAfter = 0;
    double sentPerSecond = 0, framesPerSecond = 0;
    double latencyP50 = 0, latencyP95 = 0, latencyMax = 0;  // ms
    double finalMs = -1;  // last state sent → its final frame received; < 0: none came
    // The server's own times for the moving frames (the meta's "ms" and
    // "encodeMs"), medians.
    double renderMsP50 = 0, encodeMsP50 = 0;
    uint64_t jpegBytes = 0, jpegFrames = 0;
    std::string error;  // "" when the run worked
};

// Runs the measurement against the server on 127.0.0.1:port.
StreamBenchResult runStreamBench(const StreamBenchOptions& options);

}  // namespace relume
