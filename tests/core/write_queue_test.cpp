// The bounded write queue: jobs run in order, at most `capacity` wait, the
// first failure reaches the pushing thread, and capacity 0 runs inline.
#include <atomic>
#include <chrono>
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
    for (size_t capacity : {0u, 2u}) {
        std::atomic<int> ran{0};
        WriteQueue q(capacity);
        bool thrown = false;
        try {
            for (int i = 0; i < 100; ++i)
                q.push([&, i] {
                    if (i == 3) throw IoError("frame_0004.exr", "cannot write EXR: disk full");
                    ++ran;
                });
            q.finish();
        } catch (const IoError& e) {
            thrown = true;
            EXPECT_EQ(std::string(e.what()), "frame_0004.exr: cannot write EXR: disk full");
        }
        EXPECT_TRUE(thrown) << capacity;
        EXPECT_EQ(ran, 3) << capacity;  // nothing after the failed job ran
        // And it stays failed.
        EXPECT_THROW(q.push([] {}), IoError);
        EXPECT_THROW(q.finish(), IoError);
    }
}

TEST(WriteQueue, DestroyingItWithoutFinishDropsWaitingJobs) {
    std::atomic<int> ran{0};
    std::atomic<bool> started{false}, release{false};
    std::thread releaser;
    {
        WriteQueue q(4);
        q.push([&] {
            started = true;
            while (!release) std::this_thread::sleep_for(std::chrono::milliseconds(1));
            ++ran;
        });
        for (int i = 0; i < 3; ++i) q.push([&] { ++ran; });
        while (!started) std::this_thread::sleep_for(std::chrono::milliseconds(1));
        releaser = std::thread([&] {
            std::this_thread::sleep_for(std::chrono::milliseconds(50));
            release = true;
        });
    }  // e.g. the render thread threw: the running job finishes, the waiting ones are dropped
    releaser.join();
    EXPECT_EQ(ran, 1);
}
