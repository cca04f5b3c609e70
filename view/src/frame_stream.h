// relume-view's frame stream: one WebSocket per page (Boost.Beast) on the
// HTTP port, upgraded by the connection front (http_front.h). The page sends
// light states as they change; the server renders the newest one (a newer
// state replaces one not yet rendered: never a queue) and pushes its frames as
// soon as they are encoded. docs/view.md gives the messages byte by byte.
//
// Threads: one I/O thread runs every socket's reads and writes (Beast, async);
// each session has a render thread of its own that renders, encodes and hands
// its frames to the I/O thread: one write in flight per session and at most
// one pass waiting behind it (a newer pass replaces the waiting one), so a
// render never waits for a socket. A client that does not read holds up only
// its own render thread (before its next state), and is closed once a write
// of its has been in flight for StreamLimits::writeSeconds.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "relume/view/view.h"

namespace relume {

struct StreamLimits {
    size_t maxMessageBytes = 64 * 1024;  // a client message beyond: closed (1009)
    double handshakeSeconds = 10.0;      // the upgrade's answer and the close handshake
    // No byte from the client for this long (a ping goes out at half of it;
    // browsers answer pings by themselves): closed.
    double idleSeconds = 30.0;
    double writeSeconds = 10.0;  // one frame's write; beyond, the client is closed
    size_t maxSessions = 16;     // open at once; beyond, the upgrade gets 503
    // The newest state unchanged for this long (or sent with "still": true):
    // its frame refines, pass after pass, until final.
    double stillSeconds = 0.12;
};

// A client's light state, parsed (docs/view.md, "The frame stream").
struct StreamState {
    uint64_t seq = 0;    // the client's number for it, echoed in its frames
    bool still = false;  // the client says the lights stopped: refine at once
    FrameRequest request;
};

// One pass of a state's frame as it goes out: the meta JSON and the image
// (JPEG or PNG bytes).
struct StreamPass {
    nlohmann::json meta;
    std::vector<unsigned char> image;
};

// What a session asks of the server. Both are called from the session's own
// threads (parse on the I/O thread, render on its render thread) and must be
// thread-safe with respect to other sessions.
struct StreamHandlers {
    // A text message → a state; throws RequestError naming the field.
    std::function<StreamState(const std::string& text)> parse;
    // Renders `state`'s passes in order, calling `emit` for each; stops when
    // emit returns false (a newer state arrived, or the session closed).
    // `refine` false: the moving frame alone; true: the still passes after it.
    // `frameNumber` counts the session's moving frames from 0.
    std::function<void(const StreamState& state, uint64_t frameNumber, bool refine,
                       const std::function<bool(StreamPass&&)>& emit)>
        render;
};

// What the stream has done since it started (tests, the log). Thread-safe copy.
struct StreamCounters {
    uint64_t sessions = 0;       // upgrades accepted
    uint64_t states = 0;         // state messages parsed
    uint64_t superseded = 0;     // states replaced before their frame was rendered
    uint64_t frames = 0;         // passes written
    uint64_t passesDropped = 0;  // passes replaced by a newer one behind a slow write
    uint64_t closedBad = 0;      // closed for a bad message (with its reason)
    uint64_t closedSlow = 0;     // closed for a write past writeSeconds
    size_t open = 0;
};

class FrameStreamHub {
  public:
    FrameStreamHub(const StreamLimits& limits, StreamHandlers handlers);
    ~FrameStreamHub();  // stop()
    FrameStreamHub(const FrameStreamHub&) = delete;
    FrameStreamHub& operator=(const FrameStreamHub&) = delete;

    // GuardedHttpServer::UpgradeHandler: takes the socket `fd` whose buffered
    // upgrade request is `request` (0), or refuses it (the HTTP status, and
    // `message`): an Origin that is not the Host's (another site's page),
    // or maxSessions open. Thread-safe.
    int adopt(int fd, const std::string& request, std::string& message);
    // Closes every session (close code 1001, going away) and joins the
    // threads. Idempotent.
    void stop();
    StreamCounters counters() const;

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// 8-bit sRGB of `image` scaled by 2^exposureStops (tonemapSrgb8's bytes),
// rows in parallel on the calling thread's TBB arena.
std::vector<unsigned char> tonemapRows(const ImageRGB& image, float exposureStops);
// Baseline JPEG of 8-bit RGB rows (libjpeg-turbo, 4:2:0, `quality` 1-100).
// Throws std::runtime_error naming "JPEG" when the encoder fails.
std::vector<unsigned char> encodeJpeg(const std::vector<unsigned char>& rgb, int width, int height,
                                      int quality);

}  // namespace relume
