// A monotonic stopwatch for progress lines, reports and benchmark tables.
// Not thread-safe to restart while another thread reads it; reading alone is.
#pragma once

#include <chrono>

namespace relume {

class Stopwatch {
public:
    using Clock = std::chrono::steady_clock;

    Stopwatch() : start_(Clock::now()) {}
    explicit Stopwatch(Clock::time_point start) : start_(start) {}

    // Seconds (or milliseconds) since construction or the last restart().
    double seconds() const { return std::chrono::duration<double>(Clock::now() - start_).count(); }
    double milliseconds() const { return 1e3 * seconds(); }
    // The seconds so far, and starts again from now (one lap of a phase table).
    double lap() {
        const Clock::time_point now = Clock::now();
        const double s = std::chrono::duration<double>(now - start_).count();
        start_ = now;
        return s;
    }
    void restart() { start_ = Clock::now(); }
    Clock::time_point started() const { return start_; }

private:
    Clock::time_point start_;
};

}  // namespace relume
