#include "relume/core/progress.h"

#include <cstdio>

#include "relume/core/cli.h"
#include "relume/core/stopwatch.h"

namespace relume {

Progress::Progress(std::string label, uint64_t total, std::string unit, bool quiet)
    : label_(std::move(label)),
      unit_(std::move(unit)),
      total_(total),
      quiet_(quiet),
      terminal_(cli::stderrIsTerminal()),
      lastDraw_(start_.started()) {}

Progress::~Progress() {
    finish();
}

double Progress::elapsedSeconds() const {
    return start_.seconds();
}

void Progress::advance(uint64_t units) {
    done_ += units;
    if (quiet_) return;
    // Redraw at most 10×/s on a terminal, every 5 s in a log.
    double interval = terminal_ ? 0.1 : 5.0;
    if (lastDraw_.seconds() < interval) return;
    std::unique_lock<std::mutex> lock(mutex_, std::try_to_lock);
    if (!lock.owns_lock() || finished_) return;
    lastDraw_.restart();
    draw(false);
}

void Progress::finish() {
    std::lock_guard<std::mutex> lock(mutex_);
    if (finished_ || quiet_) {
        finished_ = true;
        return;
    }
    finished_ = true;
    draw(true);
}

void Progress::draw(bool final) {
    uint64_t done = done_.load();
    double elapsed = elapsedSeconds();
    double fraction = total_ ? static_cast<double>(done) / static_cast<double>(total_) : 1.0;
    double rate = elapsed > 0 ? static_cast<double>(done) / elapsed : 0.0;
    double eta = rate > 0 ? static_cast<double>(total_ - std::min(done, total_)) / rate : 0.0;
    if (terminal_) {
        const int width = 30;
        int filled = static_cast<int>(fraction * width);
        std::string bar(static_cast<size_t>(filled), '#');
        bar.resize(width, '.');
        std::fprintf(stderr, "\r%s [%s] %3.0f%% %llu/%llu %s, %.1f %s/s, %s %.0f s ",
                     label_.c_str(), bar.c_str(), 100.0 * fraction,
                     static_cast<unsigned long long>(done), static_cast<unsigned long long>(total_),
                     unit_.c_str(), rate, unit_.c_str(), final ? "took" : "ETA",
                     final ? elapsed : eta);
        if (final) std::fprintf(stderr, "\n");
    } else {
        std::fprintf(stderr, "%s: %3.0f%% (%llu/%llu %s, %.1f %s/s, %s %.0f s)\n", label_.c_str(),
                     100.0 * fraction, static_cast<unsigned long long>(done),
                     static_cast<unsigned long long>(total_), unit_.c_str(), rate, unit_.c_str(),
                     final ? "took" : "ETA", final ? elapsed : eta);
    }
    std::fflush(stderr);
}

}  // namespace relume
