// CacheWriter::mergeShards (merge.h): the shards of one distributed build
// checked to belong together and against their checksums, their segment
// files linked (or copied) into the output, and one manifest written.
#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <memory>
#include <system_error>

#include <fmt/format.h>
#include <unistd.h>

#include "io.h"
#include "relume/cache_format/directory.h"
#include "relume/cache_format/errors.h"
#include "relume/cache_format/merge.h"
#include "relume/cache_format/reader.h"
#include "relume/cache_format/writer.h"
#include "writer_impl.h"

namespace relume::cache {

using detail::invalid;

MergeReport CacheWriter::mergeShards(const std::vector<std::string>& shardDirs,
                                     const std::string& output, const MergeOptions& options) {
    const size_t n = shardDirs.size();
    if (n == 0) invalid("mergeShards: no shards");
    ReaderOptions readerOptions;
    readerOptions.verifyChecksums = true;  // every shard's chunks, below, before any link
    readerOptions.adviseSequential = false;
    // Locked first, so that no shard changes while it is checked and linked:
    // a shard still being built is refused ("in use by PID N").
    for (size_t i = 0; i < n; ++i) {
        std::error_code ec;
        const auto path = std::filesystem::weakly_canonical(shardDirs[i], ec);
        for (size_t j = 0; j < i && !ec; ++j)
            if (std::filesystem::weakly_canonical(shardDirs[j], ec) == path)
                throw ShardMismatchError(shardDirs[i], "", kNoOffset,
                                         "given twice (as shard " + std::to_string(j) + " and " +
                                             std::to_string(i) + ")");
    }
    std::vector<WriterLock> locks;
    std::vector<std::unique_ptr<CacheReader>> shards;
    for (const std::string& dir : shardDirs) {
        locks.push_back(WriterLock::acquire(dir));
        shards.push_back(std::make_unique<CacheReader>(dir, readerOptions));
    }
    // Every shard holds the same manifest but for its segments: shard 0's is
    // the reference.
    const ManifestView& base = shards.front()->manifest();
    auto mismatch = [&](size_t i, const std::string& element, const std::string& message) {
        throw ShardMismatchError(shardDirs[i], element, kNoOffset, message);
    };
    auto sameBytes = [](const auto& a, const auto& b) {
        return a.size() == b.size() &&
               (a.size() == 0 ||
                std::memcmp(a.data(), b.data(), a.size() * sizeof(*a.data())) == 0);
    };
    const std::string against = " from " + shardDirs[0] + "'s (shard 0)";
    // The layers before the shards': none for a build, the cache's for an append.
    if (base.layers.size() < n)
        mismatch(
            0, "section LAYR",
            fmt::format("holds {} layers, fewer than the {} shards given", base.layers.size(), n));
    const auto before = static_cast<uint32_t>(base.layers.size() - n);
    for (size_t i = 0; i < n; ++i) {
        const CacheReader& shard = *shards[i];
        const ManifestView& v = shard.manifest();
        if (std::memcmp(v.info, base.info, sizeof(InfoRecord)) != 0)
            mismatch(i, "section INFO",
                     "another build's shard: its cache id, scene hash or image differ" + against);
        if (std::memcmp(v.camera, base.camera, sizeof(CameraRecord)) != 0)
            mismatch(i, "section CAMR", "its camera differs" + against);
        if (!sameBytes(v.keys, base.keys)) mismatch(i, "section KEYS", "its keys differ" + against);
        if (!sameBytes(v.layers, base.layers) || !sameBytes(v.settings, base.settings))
            mismatch(i, "section LAYR",
                     "its layers or settings differ" + against + ": another build's shard");
        if (!sameBytes(v.trees, base.trees))
            mismatch(i, "section TREE", "its trees differ" + against);
        if (!sameBytes(v.gbuffer, base.gbuffer))
            mismatch(i, "section GBUF", "its G-buffer differs" + against);
        const auto own = static_cast<uint32_t>(before + i);
        for (const SegmentRecord& seg : v.segments)
            if (seg.layerIndex != own)
                mismatch(i, "segment " + std::to_string(seg.segmentIndex),
                         fmt::format("holds layer {}: it is not shard {} (given in that place)",
                                     seg.layerIndex, i));
        if (shard.tilesDone(own) != shard.tileCount())
            mismatch(i, "layer " + std::to_string(own),
                     fmt::format("{} of {} tiles built: the shard is unfinished (interrupted, "
                                 "failed or still running); resume it with the same command first",
                                 shard.tilesDone(own), shard.tileCount()));
    }
    auto impl = std::make_unique<Impl>();
    Impl& m = *impl;
    m.directory = output;
    m.options.syncToDisk = options.syncToDisk;
    m.options.crashPointForTests = options.crashPointForTests;
    m.copyManifest(base);                                    // the segments: every shard's, below
    std::vector<std::pair<std::string, std::string>> files;  // from, to
    std::vector<uint32_t> numbers;
    // An append: the output is the cache the shards grow. Locked, then checked
    // to be the one their manifests start with: complete, its layers, keys,
    // trees (but every D, which grew by the new keys) and settings theirs.
    std::unique_ptr<CacheReader> target;
    if (before > 0) {
        m.lock = WriterLock::acquire(output);
        target = std::make_unique<CacheReader>(output, readerOptions);
        const ManifestView& t = target->manifest();
        auto notOurs = [&](const std::string& element, const std::string& message) {
            throw ShardMismatchError(output, element, kNoOffset,
                                     "the shards append to another cache: " + message);
        };
        if (t.layers.size() != before)
            notOurs("section LAYR", fmt::format("it holds {} layers, the shards' cache {}",
                                                t.layers.size(), before));
        if (!target->isComplete()) notOurs("tiles", "it is incomplete");
        if (std::memcmp(t.info, base.info, sizeof(InfoRecord)) != 0 ||
            std::memcmp(t.camera, base.camera, sizeof(CameraRecord)) != 0 ||
            !sameBytes(t.gbuffer, base.gbuffer))
            notOurs("section INFO", "its cache id, image, camera or G-buffer differ");
        if (!sameBytes(t.layers, Span<LayerRecord>(base.layers.data(), before)) ||
            !sameBytes(t.keys, Span<KeyRecord>(base.keys.data(), t.keys.size())) ||
            !sameBytes(t.settings, Span<char>(base.settings.data(), t.settings.size())))
            notOurs("section LAYR", "its layers, keys or settings differ");
        if (t.trees.size() > base.trees.size())
            notOurs("section TREE", "it has more trees than the shards' cache");
        for (size_t k = 0; k < t.trees.size(); ++k) {
            TreeRecord a = t.trees[k], b = base.trees[k];
            a.denominator = b.denominator = 0.0;
            if (std::memcmp(&a, &b, sizeof a) != 0)
                notOurs("tree " + std::to_string(k), "the tree differs");
        }
        m.generation = t.header.generation;
        m.committedSegments = t.segments.size();
        for (const SegmentRecord& seg : t.segments) {
            m.segments.push_back(seg);
            numbers.push_back(seg.segmentIndex);
        }
    }
    const size_t firstLinked = m.segments.size();
    for (size_t i = 0; i < n; ++i) {
        for (const SegmentRecord& seg : shards[i]->manifest().segments) {
            m.segments.push_back(seg);
            numbers.push_back(seg.segmentIndex);
            const std::string name = detail::segmentFileName(seg.segmentIndex);
            files.emplace_back(detail::joinPath(shards[i]->directory(), name),
                               detail::joinPath(output, name));
        }
    }
    std::sort(numbers.begin(), numbers.end());
    const auto twice = std::adjacent_find(numbers.begin(), numbers.end());
    if (twice != numbers.end())
        throw ShardMismatchError(output, "segment " + std::to_string(*twice), kNoOffset,
                                 "two shards hold a segment of this number: were they built with "
                                 "--shard I/N of one N?");

    bool existed = true;
    if (before == 0) m.lock = detail::claimNewDirectory(output, &existed);
    MergeReport report;
    report.shards = static_cast<uint32_t>(n);
    report.segments = m.segments.size() - firstLinked;
    report.trees = m.trees.size();
    try {
        // Every chunk of every shard against its checksum, as a reader checks it
        // on first use, before anything is linked or copied (the output is
        // claimed first, so that a wrong -o fails at once): a damaged shard is
        // refused in one line naming the shard, its segment and the chunk (tile
        // and tree, byte offset), and the output stays as it was. The links alone
        // cost metadata; this reads each shard's bytes once, tile by tile, its
        // pages released again.
        for (size_t i = 0; i < n; ++i) {
            const CacheReader& shard = *shards[i];
            for (uint32_t t = 0; t < shard.tileCount(); ++t) {
                try {
                    shard.tile(t);
                } catch (const CorruptCacheError& e) {
                    throw CorruptCacheError(
                        e.file(), e.element(), e.offset(),
                        fmt::format("{}: shard {} ({}) is damaged, nothing merged: rebuild it with "
                                    "its command",
                                    e.message(), i, shardDirs[i]));
                }
                shard.releaseTile(t);
            }
        }
        for (size_t f = 0; f < files.size(); ++f) {
            const auto& [from, to] = files[f];
            const uint64_t bytes = m.segments[firstLinked + f].fileSize;
            if (options.copy) {
                // Created exclusively, never through a link planted at `to` (io.h).
                detail::copyToNewFile(from, to, options.syncToDisk);
                report.bytesCopied += bytes;
            } else {
                if (::link(from.c_str(), to.c_str()) != 0) {
                    const int error = errno;
                    throw CacheIoError(to, "", kNoOffset,
                                       "hard-linking " + from + ": " + std::strerror(error) +
                                           (error == EXDEV ? " (the shard is on another file "
                                                             "system: merge with --copy)"
                                                           : ""));
                }
                report.bytesLinked += bytes;
            }
        }
        m.crashPoint("segments-linked");
        m.writing([&] { m.writeManifest(); });
    } catch (...) {
        // Nothing of the merge stays: the shards are untouched (links and
        // copies are new names), the output holds no manifest (or, for an
        // append, the cache's manifest as it was).
        for (const auto& entry : files) ::unlink(entry.second.c_str());
        m.lock.release();
        if (!existed) ::rmdir(output.c_str());
        throw;
    }
    report.manifestBytes = std::filesystem::file_size(detail::joinPath(output, kManifestFileName));
    return report;
}

}  // namespace relume::cache
