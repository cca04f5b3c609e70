// The bounded write queue: jobs run in order, at most `capacity` wait, the
// first failure reaches the pushing thread, and capacity 0 runs inline.
#include <atomic>
#include <chrono>
#include <memory>
#include <stdexcept>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "relume/core/error.h"
#include "relume/core/write_queue.h"

using namespace relume;

TEST(WriteQueue, RunsJobsInOrderOnAnotherThread) {
    for (size_t capacity : {0u, 1u, 3u}) {
        std::vector<int> order;
        std::vector<std::thread::id> threads;
        WriteQueue q(capacity);
        for (int i = 0; i < 50; ++i)
            q.push([&, i] {
                order.push_back(i);
                threads.push_back(std::this_thread::get_id());
            });
        q.finish();
        ASSERT_EQ(order.size(), 50u);
        for (int i = 0; i < 50; ++i) EXPECT_EQ(order[static_cast<size_t>(i)], i);
        for (auto id : threads)
            EXPECT_EQ(id == std::this_thread::get_id(), capacity == 0) << capacity;
    }
}

TEST(WriteQueue, PushBlocksWhileTheQueueIsFull) {
    std::atomic<bool> release{false};
    std::atomic<int> started{0};
    WriteQueue q(2);
    auto job = [&] {
        ++started;
        while (!release) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    };
    q.push(job);  // runs (blocks in the job)
    while (started == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    q.push(job);  // waits
    q.push(job);  // waits: the queue is full
    std::atomic<bool> fourthQueued{false};
    std::thread pusher([&] {
        q.push(job);
        fourthQueued = true;
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    EXPECT_FALSE(fourthQueued);
    release = true;
    pusher.join();
    EXPECT_TRUE(fourthQueued);
    q.finish();
    EXPECT_EQ(started, 4);
}

TEST(WriteQueue, TheFirstFailureReachesThePushingThread) {
    // The running job is released by the queue itself dropping the waiting
    // ones (the last copy of `guard` dies with them), not after a sleep: on a
    // loaded machine a timed release could come before the drop and let the
    // waiting jobs run.
    struct OnLastCopy {
        std::atomic<bool>* flag;
        ~OnLastCopy() { *flag = true; }
    };
    std::atomic<int> ran{0};
    std::atomic<bool> started{false}, release{false};
    {
        WriteQueue q(4);
        q.push([&] {
            started = true;
            while (!release) std::this_thread::sleep_for(std::chrono::milliseconds(1));
            ++ran;
        });
        while (!started) std::this_thread::sleep_for(std::chrono::milliseconds(1));
        std::shared_ptr<OnLastCopy> guard(new OnLastCopy{&release});
        for (int i = 0; i < 3; ++i) q.push([&ran, guard] { ++ran; });
        guard.reset();  // only the queued jobs hold it now
        EXPECT_FALSE(release);
    }  // e.g. the render thread threw: the running job finishes, the waiting ones are dropped
    EXPECT_EQ(ran, 1);
}
