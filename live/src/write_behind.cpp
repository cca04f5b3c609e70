#include "relume/live/write_behind.h"

#include <chrono>

#include <fmt/format.h>

#include "relume/cache_format/reader.h"

#include "relume/cache_format/writer.h"
#include "relume/core/log.h"
#include "relume/core/stopwatch.h"

namespace relume {

uint64_t WriteBatch::bytes() const {
    uint64_t n = 0;
    if (tiles)
        for (const TileChunks& t : *tiles) n += t.chunks.size();
    return n;
}

struct WriteBehind::Writer {
    explicit Writer(cache::CacheWriter w) : writer(std::move(w)) {}
    cache::CacheWriter writer;
};

WriteBehind::WriteBehind(std::string cacheDir, WriteBehindOptions options)
    : cacheDir_(std::move(cacheDir)), options_(std::move(options)) {
    cache::WriterOptions wopt;
    wopt.syncToDisk = options_.syncToDisk;
    wopt.maxSegmentBytes = options_.segmentBytes;
    writer_ = std::make_unique<Writer>(cache::CacheWriter::open(cacheDir_, wopt));
    thread_ = std::thread([this] { run(); });
}

WriteBehind::~WriteBehind() {
    finish();
}

std::unique_ptr<cache::CacheReader> WriteBehind::takeCommittedReader() {
    std::lock_guard<std::mutex> lock(mutex_);
    return std::move(committed_);
}

void WriteBehind::push(WriteBatch batch) {
    std::lock_guard<std::mutex> lock(mutex_);
    const uint64_t bytes = batch.bytes();
    if (!dropping_ && status_.error.empty() && !finishing_ &&
        status_.queuedBytes + bytes > options_.queueBytes && status_.queuedBatches > 0) {
        dropping_ = true;
        log::warn(
            fmt::format("{}: the disk falls behind ({} MiB queued): later trees play but "
                        "are not written to the cache",
                        cacheDir_, status_.queuedBytes >> 20));
    }
    if (dropping_ || !status_.error.empty() || finishing_) {
        status_.keysDropped += batch.keys.size();
        return;
    }
    status_.queuedBytes += bytes;
    ++status_.queuedBatches;
    queue_.push_back(std::move(batch));
    wake_.notify_one();
}

void WriteBehind::run() {
    Stopwatch sinceCommit;
    bool first = true;
    for (;;) {
        std::vector<WriteBatch> batches;
        {
            std::unique_lock<std::mutex> lock(mutex_);
            wake_.wait(lock, [&] { return finishing_ || !queue_.empty(); });
            if (queue_.empty()) break;  // finishing, nothing left
            // Let more arrive for one layer, unless finishing (then at once).
            const double wait = options_.commitIntervalSeconds - sinceCommit.seconds();
            if (!first && wait > 0 && !finishing_ && !hurry_) {
                wake_.wait_for(lock, std::chrono::duration<double>(wait),
                               [&] { return finishing_ || hurry_; });
            }
            while (!queue_.empty()) {
                batches.push_back(std::move(queue_.front()));
                queue_.pop_front();
            }
            status_.writing = true;
        }
        std::string error;
        const Stopwatch commit;
        std::unique_ptr<cache::CacheReader> reader;
        try {
            writeLayer(batches);
            if (options_.openCommitted) {
                cache::ReaderOptions ro;
                ro.verifyChecksums = false;  // its chunks were written from memory just now
                reader = std::make_unique<cache::CacheReader>(cacheDir_, ro);
            }
        } catch (const std::exception& e) {
            error = e.what();
        }
        first = false;
        sinceCommit.restart();
        std::lock_guard<std::mutex> lock(mutex_);
        status_.writing = false;
        for (const WriteBatch& b : batches) {
            status_.queuedBytes -= b.bytes();
            --status_.queuedBatches;
            if (error.empty())
                status_.keysWritten += b.keys.size(), status_.treesWritten += b.trees.size();
            else
                status_.keysDropped += b.keys.size();
        }
        if (error.empty()) {
            ++status_.layersWritten;
            status_.lastCommitSeconds = commit.seconds();
            if (reader) committed_ = std::move(reader);
        } else if (status_.error.empty()) {
            status_.error = error;
            log::warn(cacheDir_ +
                      ": writing new trees failed, the cache keeps what it had: " + error);
        }
        idle_.notify_all();
        if (!status_.error.empty()) {
            // Nothing is written after a failure: the queue is dropped.
            for (const WriteBatch& b : queue_) status_.keysDropped += b.keys.size();
            queue_.clear();
            status_.queuedBatches = status_.queuedBytes = 0;
        }
    }
    std::lock_guard<std::mutex> lock(mutex_);
    idle_.notify_all();
}

void WriteBehind::writeLayer(std::vector<WriteBatch>& batches) {
    if (options_.beforeLayerForTests) options_.beforeLayerForTests();
    cache::CacheWriter& w = writer_->writer;
    const WriteBatch& last = batches.back();
    const uint32_t firstTree = batches.front().firstTree;
    if (firstTree != w.trees().size())
        throw std::logic_error(
            fmt::format("write-behind: the batch starts at tree {}, the cache "
                        "has {}",
                        firstTree, w.trees().size()));
    cache::LayerSetup layer;
    layer.seed = options_.seed;
    layer.settings = options_.settingsJson;
    for (const WriteBatch& b : batches) {
        layer.keys.insert(layer.keys.end(), b.keys.begin(), b.keys.end());
        layer.trees.insert(layer.trees.end(), b.trees.begin(), b.trees.end());
    }
    // Every D as after the last batch's keys: the existing trees' and the new ones'.
    for (size_t i = 0; i < layer.trees.size(); ++i)
        layer.trees[i].denominator = last.denominators[firstTree + i];
    const std::vector<double> grown(last.denominators.begin(),
                                    last.denominators.begin() + firstTree);
    w.beginLayer(std::move(layer), grown);
    std::vector<uint32_t> trees;
    std::vector<uint8_t> chunks;
    for (uint32_t tile = 0; tile < w.tileCount(); ++tile) {
        trees.clear();
        chunks.clear();
        for (const WriteBatch& b : batches) {
            const TileChunks& c = (*b.tiles)[tile];
            trees.insert(trees.end(), c.trees.begin(), c.trees.end());
            chunks.insert(chunks.end(), c.chunks.begin(), c.chunks.end());
        }
        w.writeTile(tile, trees.data(), chunks.data(), trees.size());
    }
    w.commit();
}

void WriteBehind::flush() {
    std::unique_lock<std::mutex> lock(mutex_);
    hurry_ = true;  // no waiting for the commit interval
    wake_.notify_all();
    idle_.wait(lock, [&] { return (queue_.empty() && !status_.writing) || !thread_.joinable(); });
    hurry_ = false;
}

void WriteBehind::finish() {
    {
        std::lock_guard<std::mutex> lock(mutex_);
        finishing_ = true;
    }
    wake_.notify_all();
    if (thread_.joinable()) thread_.join();
}

WriteBehindStatus WriteBehind::status() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return status_;
}

}  // namespace relume
