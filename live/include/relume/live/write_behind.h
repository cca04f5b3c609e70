// Writing a live engine's new trees to its cache behind the frames: a thread
// that takes every batch queued since its last commit and writes them as one
// layer (keys, trees, the grown D of the trees before them, every tile's
// chunks), then commits it as relume-precompute commits an append. Frames
// never wait for it: push() only queues.
//
// Durability is the cache format's (docs/cache-format.md, "Commit"): kill -9
// at any instant leaves the last committed state, which verifies and plays;
// a layer cut off mid-way is an interrupted append, which the next live
// session (or relume-precompute --append of its keys) finishes.
//
// The queue is bounded by the bytes of chunks not yet committed (those being
// written included; a batch is always taken when nothing is pending). When the
// disk falls behind and a batch would pass the bound, that batch and every
// later one are not written:
// the cache keeps a prefix of the session's keys (so it still equals one
// build of its keys), the frames go on with every tree in memory, and
// status() says how many keys were left out.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "relume/cache_format/format.h"
#include "relume/player/player.h"

namespace relume {

namespace cache {
class CacheReader;
}

struct WriteBehindOptions {
    bool syncToDisk = true;                      // fsync on commit (off: tests, benchmarks)
    uint64_t queueBytes = uint64_t{1} << 30;     // the bound on uncommitted chunk bytes
    uint64_t segmentBytes = uint64_t{64} << 20;  // a segment is committed at this size
    std::string settingsJson;                    // the layers' settings record
    uint64_t seed = 1;                           // the layers' seed
    // At least this long between two commits (seconds): what arrives meanwhile
    // waits and goes into one layer, so a session of many small trees makes
    // few layers. A kill loses at most what waited.
    double commitIntervalSeconds = 1.0;
    // After each commit, open a reader of the committed cache for
    // takeCommittedReader() (the engine then frees the trees it holds).
    bool openCommitted = false;
    // Called on the writer thread before each layer is written: tests make
    // the disk slow with it.
    std::function<void()> beforeLayerForTests;
};

// One batch of new trees to write: what CachePlayer::addTrees got, as records.
struct WriteBatch {
    uint32_t firstTree = 0;  // the global index of trees[0]
    std::vector<cache::KeyRecord> keys;
    std::vector<cache::TreeRecord> trees;
    // D of every tree up to and including this batch's, after its keys were
    // added: a layer of several batches takes the last one's.
    std::vector<double> denominators;
    std::shared_ptr<const std::vector<TileChunks>> tiles;
    uint64_t bytes() const;
};

struct WriteBehindStatus {
    uint64_t queuedBatches = 0, queuedBytes = 0;
    uint64_t layersWritten = 0, keysWritten = 0, treesWritten = 0;
    uint64_t keysDropped = 0;  // keys played but left out of the cache (the bound)
    double lastCommitSeconds = 0;
    bool writing = false;
    std::string error;  // the first write that failed; nothing is written after it
};

class WriteBehind {
  public:
    // Opens the cache for writing (CacheWriter::open: its lock, its checks;
    // throws their errors) and starts the thread. The cache must be complete.
    WriteBehind(std::string cacheDir, WriteBehindOptions options);
    // Writes what is queued, then stops (finish()).
    ~WriteBehind();
    WriteBehind(const WriteBehind&) = delete;
    WriteBehind& operator=(const WriteBehind&) = delete;

    // Queues a batch (or drops it: the bound above). Never blocks on the disk.
    // Batches must come in tree order, each starting where the last ended.
    // Thread-safe.
    void push(WriteBatch batch);
    // Waits until everything queued is committed, then ends the thread.
    // Idempotent; the destructor calls it.
    void finish();
    // Waits until everything queued so far is committed (or failed).
    void flush();
    WriteBehindStatus status() const;
    // A reader of the cache as last committed (with options.openCommitted),
    // once: null when none is new since the last call. Thread-safe.
    std::unique_ptr<cache::CacheReader> takeCommittedReader();
    const std::string& cacheDir() const { return cacheDir_; }

  private:
    void run();
    void writeLayer(std::vector<WriteBatch>& batches);
    struct Writer;
    std::string cacheDir_;
    WriteBehindOptions options_;
    std::unique_ptr<Writer> writer_;
    mutable std::mutex mutex_;
    std::condition_variable wake_, idle_;
    std::deque<WriteBatch> queue_;
    WriteBehindStatus status_;
    bool dropping_ = false, finishing_ = false, hurry_ = false;
    std::unique_ptr<cache::CacheReader> committed_;
    std::thread thread_;
};

}  // namespace relume
