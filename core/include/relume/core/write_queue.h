// A bounded queue of jobs run in order by one background thread: the player
// renders frame N+1 while frame N is written. push() blocks (without spinning)
// while `capacity` jobs wait; the first job that throws stops the queue, and
// its exception is rethrown in the pushing thread by the next push() or by
// finish(). Capacity 0 runs each job inside push(), on the caller's thread
// (the sequential path), with the same results in the same order.
#pragma once

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>

namespace relume {

class WriteQueue {
  public:
    explicit WriteQueue(size_t capacity);
    // Drops jobs not started yet and waits for the running one (a job that
    // writes to a temporary name and renames leaves no partial file).
    ~WriteQueue();
    WriteQueue(const WriteQueue&) = delete;
    WriteQueue& operator=(const WriteQueue&) = delete;

    // Queues `job`; blocks while the queue is full. Rethrows a failed job's
    // exception (and queues nothing) once one has failed.
    void push(std::function<void()> job);
    // Runs every queued job, stops the thread, rethrows the first failure.
    void finish();
    // Seconds push() spent blocked on a full queue, and finish() on the rest.
    double waitedSeconds() const { return waited_; }

  private:
    void run();
    void rethrowIfFailed();
    size_t capacity_;
    std::deque<std::function<void()>> jobs_;
    std::mutex mutex_;
    std::condition_variable changed_;
    std::exception_ptr failure_;
    bool closing_ = false;
    double waited_ = 0;
    std::thread thread_;
};

}  // namespace relume
