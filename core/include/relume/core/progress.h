// Progress of long work: on a terminal, a bar redrawn in place with rate and
// ETA; otherwise (logs, CI) one line every few seconds. Thread-safe: any
// thread may call advance().
#pragma once

#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>

#include "relume/core/stopwatch.h"

namespace relume {

class Progress {
  public:
    // `total` units of work called `unit` ("tiles", "rows"); `quiet` prints nothing.
    Progress(std::string label, uint64_t total, std::string unit, bool quiet = false);
    ~Progress();
    void advance(uint64_t units = 1);
    // Prints the final line (called by the destructor if not called before).
    void finish();
    double elapsedSeconds() const;

  private:
    void draw(bool final);
    std::string label_, unit_;
    uint64_t total_;
    std::atomic<uint64_t> done_{0};
    bool quiet_, terminal_, finished_ = false;
    Stopwatch start_, lastDraw_;  // lastDraw_: since the line was last drawn
    std::mutex mutex_;
};

}  // namespace relume
