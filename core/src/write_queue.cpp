#include "relume/core/write_queue.h"

#include "relume/core/stopwatch.h"

namespace relume {

WriteQueue::WriteQueue(size_t capacity) : capacity_(capacity) {
    if (capacity_ > 0) thread_ = std::thread([this] { run(); });
}

WriteQueue::~WriteQueue() {
    {
        std::lock_guard<std::mutex> lock(mutex_);
        jobs_.clear();
        closing_ = true;
    }
    changed_.notify_all();
    if (thread_.joinable()) thread_.join();
}

void WriteQueue::rethrowIfFailed() {
    if (failure_) std::rethrow_exception(failure_);
}

void WriteQueue::push(std::function<void()> job) {
    if (capacity_ == 0) {
        rethrowIfFailed();
        try {
            job();
        } catch (...) {
            failure_ = std::current_exception();
            throw;
        }
        return;
    }
    std::unique_lock<std::mutex> lock(mutex_);
    const Stopwatch wait;
    changed_.wait(lock, [&] { return failure_ || jobs_.size() < capacity_; });
    waited_ += wait.seconds();
    rethrowIfFailed();
    jobs_.push_back(std::move(job));
    lock.unlock();
    changed_.notify_all();
}

void WriteQueue::finish() {
    if (capacity_ > 0) {
        const Stopwatch wait;
        {
            std::lock_guard<std::mutex> lock(mutex_);
            closing_ = true;
        }
        changed_.notify_all();
        if (thread_.joinable()) thread_.join();
        waited_ += wait.seconds();
    }
    rethrowIfFailed();
}

void WriteQueue::run() {
    std::unique_lock<std::mutex> lock(mutex_);
    for (;;) {
        changed_.wait(lock, [&] { return closing_ || !jobs_.empty(); });
        if (jobs_.empty()) return;  // closing, and nothing left to run
        std::function<void()> job = std::move(jobs_.front());
        jobs_.pop_front();
        lock.unlock();
        changed_.notify_all();  // room for the next push
        std::exception_ptr failed;
        try {
            job();
        } catch (...) {
            failed = std::current_exception();
        }
        lock.lock();
        if (failed) {
            failure_ = failed;
            jobs_.clear();
            changed_.notify_all();
            return;
        }
    }
}

}  // namespace relume
