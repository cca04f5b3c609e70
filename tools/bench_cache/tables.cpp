// The subcommands of relume-bench-cache (tables.h).
#include "tables.h"

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include "relume/cache_format/reader.h"
#include "relume/cache_format/rgbe.h"
#include "relume/cache_format/writer.h"
#include "relume/core/stopwatch.h"

using namespace relume::cache;

namespace relume::bench_cache {
namespace {

std::string statusField(const char* field) {
    std::ifstream in("/proc/self/status");
    std::string line;
    while (std::getline(in, line)) {
        if (line.rfind(field, 0) == 0) return line.substr(std::strlen(field) + 1);
    }
    return "?";
}

uint64_t splitmix(uint64_t& state) {
    uint64_t z = (state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

// A deterministic weight per tree, as the player would compute from x1, n1, D.
std::vector<float> treeWeights(size_t trees) {
    std::vector<float> w(3 * trees);
    uint64_t state = 7;
    for (auto& v : w) v = static_cast<float>(splitmix(state) % 1000) * 1e-3f;
    return w;
}

// Random mantissas; exponents of realistic radiance (E in 116..131, values
// ~2^-20..2^-5): random exponent bytes would make denormals and infinities,
// whose slow arithmetic no real cache has.
void fillChunk(uint64_t& state, uint8_t* chunk) {
    for (uint32_t i = 0; i < kChunkBytes; i += 8) {
        uint64_t v = splitmix(state) & 0x00ffffff00ffffffull;
        v |= (116ull + (v & 15)) << 24 | (116ull + ((v >> 32) & 15)) << 56;
        std::memcpy(chunk + i, &v, 8);
    }
}

// The synthetic image and camera of `make` and `merge`.
CacheSetup syntheticSetup(uint32_t width, uint32_t height) {
    CacheSetup setup;
    setup.width = width;
    setup.height = height;
    setup.sceneHash = 0xbe7c4;
    setup.camera.worldFromCamera[0] = setup.camera.worldFromCamera[4] =
        setup.camera.worldFromCamera[8] = 1.0f;
    setup.camera.yfovRad = 0.7f;
    return setup;
}

// Combines tiles taken from `nextTile` (shared by the threads, so each thread
// reads forward through the segments) into a per-thread accumulator.
double combineTiles(const CacheReader& reader, const std::vector<float>& weights,
                    std::atomic<uint32_t>& nextTile, bool release, uint64_t* chunksDone) {
    std::vector<float> acc(3 * kPixelsPerTile);
    double checksum = 0.0;
    uint64_t chunks = 0;
    for (uint32_t tile = nextTile++; tile < reader.tileCount(); tile = nextTile++) {
        std::fill(acc.begin(), acc.end(), 0.0f);
        for (const TileRun& run : reader.tile(tile)) {
            chunks += accumulateRgbeRun(run.chunks, run.treeIndices, run.chunkCount, weights.data(),
                                        acc.data());
        }
        checksum += static_cast<double>(acc[tile % acc.size()]);
        if (release) reader.releaseTile(tile);  // keeps the resident set to the tiles in flight
    }
    *chunksDone = chunks;
    return checksum;
}

struct Timed {
    double seconds;
    uint64_t chunks;
};

// One full combine of every tile with `threads` threads.
Timed combinePass(const CacheReader& reader, const std::vector<float>& weights, unsigned threads,
                  bool release = false) {
    const Stopwatch start;
    std::atomic<uint32_t> nextTile{0};
    std::vector<uint64_t> chunks(threads, 0);
    std::vector<double> sums(threads, 0.0);
    std::vector<std::thread> pool;
    for (unsigned t = 0; t < threads; ++t) {
        pool.emplace_back(
            [&, t] { sums[t] = combineTiles(reader, weights, nextTile, release, &chunks[t]); });
    }
    for (auto& th : pool) th.join();
    Timed result{start.seconds(), 0};
    for (uint64_t c : chunks) result.chunks += c;
    if (sums[0] == -1.0) std::printf("(impossible)\n");
    return result;
}

// Drops these files (only these) from the page cache, so the next read comes
// from the disk: the out-of-core case, without touching anyone else's cache.
void evictFromPageCache(const std::vector<std::string>& files) {
    for (const auto& f : files) {
        const int fd = ::open(f.c_str(), O_RDONLY);
        if (fd < 0) throw std::runtime_error("cannot open " + f);
        ::fdatasync(fd);
        ::posix_fadvise(fd, 0, 0, POSIX_FADV_DONTNEED);
        ::close(fd);
    }
}

double catFiles(const std::vector<std::string>& files) {
    const Stopwatch start;
    const pid_t pid = ::fork();
    if (pid == 0) {
        const int devnull = ::open("/dev/null", O_WRONLY);
        ::dup2(devnull, 1);
        std::vector<char*> argv{const_cast<char*>("cat")};
        for (const auto& f : files) argv.push_back(const_cast<char*>(f.c_str()));
        argv.push_back(nullptr);
        ::execv("/bin/cat", argv.data());
        ::_exit(127);
    }
    int status = 0;
    ::waitpid(pid, &status, 0);
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) throw std::runtime_error("cat failed");
    return start.seconds();
}

double memoryRead(uint64_t bytes) {
    std::vector<uint64_t> buffer(bytes / 8, 1);
    uint64_t sum = 0;
    const Stopwatch start;
    for (uint64_t v : buffer) sum += v;
    const double seconds = start.seconds();
    if (sum == 42) std::printf("(impossible)\n");
    return seconds;
}

}  // namespace

// merge: K synthetic shards of about N GiB in all (every tree present in
// every tile), written as relume-precompute --shard writes them, then joined
// by CacheWriter::mergeShards (hard links; --copy yes also times copies).
int merge(const Args& args) {
    const std::string out = args.get("--out", "");
    const double gib = std::stod(args.get("--gib", "1"));
    const auto shards = static_cast<uint32_t>(std::stoul(args.get("--shards", "4")));
    const auto width = static_cast<uint32_t>(std::stoul(args.get("--width", "1280")));
    const auto height = static_cast<uint32_t>(std::stoul(args.get("--height", "720")));
    const bool copy = args.get("--copy", "no") == "yes";
    const uint32_t tiles = tilesAlong(width) * tilesAlong(height);
    const double chunks = gib * double(uint64_t{1} << 30) / kChunkBytes;
    const uint32_t trees = std::max<uint32_t>(shards, static_cast<uint32_t>(chunks / tiles + 0.5));
    std::vector<LayerSetup> layers(shards);
    for (uint32_t k = 0; k < shards; ++k) {
        layers[k].seed = 1;
        layers[k].settings = "{\"synthetic\": true, \"shard\": [" + std::to_string(k) + ", " +
                             std::to_string(shards) + "]}";
        const uint32_t begin = uint32_t(uint64_t{trees} * k / shards),
                       end = uint32_t(uint64_t{trees} * (k + 1) / shards);
        layers[k].trees.resize(
            end - begin, TreeRecord{0, 0, {0, 0, 0}, {0, 1, 0}, {0.5f, 0.5f, 0.5f}, 0, 1.0, 0});
    }
    layers[0].keys.push_back(
        KeyRecord{{0, 1, 0}, {0, -1, 0}, 0, trees, 0, 0, 0.0795774715f, {1, 1, 1}, 0, 0});
    std::vector<std::string> dirs;
    std::filesystem::create_directories(out);
    const Stopwatch writeStart;
    uint64_t state = 1, bytes = 0;
    std::vector<uint8_t> chunk(kChunkBytes);
    for (uint32_t k = 0; k < shards; ++k) {
        dirs.push_back(out + "/shard-" + std::to_string(k));
        WriterOptions options;
        options.segmentNumberFirst = k;
        options.segmentNumberStride = shards;
        options.layerToWrite = k;
        // Every shard holds the same G-buffer (one sample per pixel, as a real one).
        CacheWriter writer = CacheWriter::create(
            dirs.back(), syntheticSetup(width, height),
            std::vector<GBufferSample>(uint64_t{width} * height), layers, options);
        const uint32_t first = writer.layer().firstTree, count = writer.layer().treeCount;
        for (uint32_t tile = 0; tile < tiles; ++tile) {
            writer.beginTile(tile);
            for (uint32_t t = first; t < first + count; ++t) {
                fillChunk(state, chunk.data());
                writer.addChunk(t, chunk.data());
                bytes += kChunkBytes;
            }
            writer.endTile();
        }
        writer.commit();
    }
    const double writeSeconds = writeStart.seconds();
    auto timed = [&](const std::string& to, bool copying) {
        MergeOptions options;
        options.copy = copying;
        const Stopwatch start;
        const MergeReport r = CacheWriter::mergeShards(dirs, to, options);
        const double seconds = start.seconds();
        return std::make_pair(r, seconds);
    };
    const auto [linked, linkSeconds] = timed(out + "/merged", false);
    std::string copyText = "—";
    if (copy) {
        const double seconds = timed(out + "/copied", true).second;
        copyText = std::to_string(seconds).substr(0, 6) + " s (" +
                   std::to_string(static_cast<int>(double(bytes) / seconds / 1e6)) + " MB/s)";
    }
    std::printf(
        "| segment GiB | shards | trees | tiles | segments | manifest MiB | writing the "
        "shards | merge (hard links) | merge --copy |\n");
    std::printf("| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n");
    std::printf("| %.2f | %u | %u | %u | %llu | %.1f | %.1f s (%.0f MB/s) | %.3f s | %s |\n",
                double(bytes) / double(uint64_t{1} << 30), shards, trees, tiles,
                static_cast<unsigned long long>(linked.segments),
                double(linked.manifestBytes) / double(1 << 20), writeSeconds,
                double(bytes) / writeSeconds / 1e6, linkSeconds, copyText.c_str());
    return 0;
}

int make(const Args& args) {
    const std::string out = args.get("--out", "");
    const double gib = std::stod(args.get("--gib", "1"));
    const uint32_t width = static_cast<uint32_t>(std::stoul(args.get("--width", "512")));
    const uint32_t height = static_cast<uint32_t>(std::stoul(args.get("--height", "512")));
    const double density = std::stod(args.get("--density", "0.5"));
    const uint32_t tiles = tilesAlong(width) * tilesAlong(height);
    const double chunks = gib * double(uint64_t{1} << 30) / kChunkBytes;
    const uint32_t trees = static_cast<uint32_t>(chunks / tiles / density + 0.5);

    const CacheSetup setup = syntheticSetup(width, height);
    LayerSetup layer;
    layer.seed = 1;
    layer.settings = "{\"synthetic\": true}";
    layer.keys.push_back(KeyRecord{
        {0, 1, 0}, {0, -1, 0}, 0, trees, 0, 0, 0.0795774715f, {1, 1, 1}, 0, 0});  // peak density
                                                                                  // 1/4π
    layer.trees.resize(trees,
                       TreeRecord{0, 0, {0, 0, 0}, {0, 1, 0}, {0.5f, 0.5f, 0.5f}, 0, 1.0, 0});
    std::vector<GBufferSample> gbuffer(uint64_t{width} * height);
    WriterOptions options;  // default 4 GiB segments, fsync on commit
    const Stopwatch start;
    CacheWriter writer =
        CacheWriter::create(out, setup, std::move(gbuffer), std::move(layer), options);
    std::vector<uint8_t> chunk(kChunkBytes);
    uint64_t state = 1, written = 0;
    const uint64_t threshold = static_cast<uint64_t>(density * double(UINT32_MAX));
    for (uint32_t tile = 0; tile < tiles; ++tile) {
        writer.beginTile(tile);
        for (uint32_t tree = 0; tree < trees; ++tree) {
            if ((splitmix(state) & 0xffffffffu) > threshold) continue;
            fillChunk(state, chunk.data());
            writer.addChunk(tree, chunk.data());
            ++written;
        }
        writer.endTile();
    }
    writer.commit();
    const double seconds = start.seconds();
    std::printf("| cache | tiles | trees | chunks | GiB | seconds | MB/s written |\n");
    std::printf("| --- | ---: | ---: | ---: | ---: | ---: | ---: |\n");
    std::printf("| %s | %u | %u | %llu | %.2f | %.1f | %.0f |\n", out.c_str(), tiles, trees,
                static_cast<unsigned long long>(written),
                double(written) * kChunkBytes / double(uint64_t{1} << 30), seconds,
                double(written) * kChunkBytes / seconds / 1e6);
    return 0;
}

int combine(const Args& args) {
    const std::string cache = args.get("--cache", "");
    const unsigned threads = static_cast<unsigned>(std::stoul(args.get("--threads", "1")));
    const int repeat = std::stoi(args.get("--repeat", "2"));
    std::vector<std::string> files;
    uint64_t bytes = 0;
    {
        const CacheReader reader(cache);
        files = reader.segmentPaths();
        bytes = reader.segmentFileBytes();
    }
    std::printf("cache %s: %zu segment files, %.2f GiB; SIMD path %s\n\n", cache.c_str(),
                files.size(), double(bytes) / double(uint64_t{1} << 30),
                simdPathName(bestSimdPath()));
    catFiles(files);  // warm the page cache
    const double gb = double(bytes) / 1e9;
    std::printf("| what | seconds | GB/s | vs cat |\n| --- | ---: | ---: | ---: |\n");
    auto row = [&](const std::string& what, double seconds, double cat) {
        std::printf("| %s | %.3f | %.2f | %.2f |\n", what.c_str(), seconds, gb / seconds,
                    cat / seconds);
    };
    for (int r = 0; r < repeat; ++r) {
        const double cat = catFiles(files);
        row("cat SEGMENTS > /dev/null", cat, cat);
        for (unsigned t : {1u, threads}) {
            for (bool verify : {false, true}) {
                // A fresh reader: the first pass maps every page (what one
                // frame costs a new process); the second is a player's next frame.
                ReaderOptions options;
                options.verifyChecksums = verify;
                const Stopwatch start;
                const CacheReader reader(cache, options);
                const double openSeconds = start.seconds();
                const std::vector<float> weights = treeWeights(reader.trees().size());
                const Timed first = combinePass(reader, weights, t);
                const Timed second = combinePass(reader, weights, t);
                const std::string label = "combine, " + std::to_string(t) + " thread" +
                                          (t > 1 ? "s" : "") + ", checksums " +
                                          (verify ? "verified on first use" : "skipped");
                row(label + ", open + first pass", openSeconds + first.seconds, cat);
                row(label + ", second pass", second.seconds, cat);
            }
            if (threads == 1) break;
        }
    }
    {
        // Releasing each tile once combined bounds the resident set, as a
        // player must for a cache larger than RAM; measured in a child so that
        // VmHWM is this pass's alone.
        std::fflush(stdout);
        const pid_t pid = ::fork();
        if (pid == 0) {
            ReaderOptions options;
            options.verifyChecksums = false;
            const Stopwatch start;
            const CacheReader reader(cache, options);
            combinePass(reader, treeWeights(reader.trees().size()), threads, true);
            const double seconds = start.seconds();
            row("combine, " + std::to_string(threads) +
                    " thread(s), open + pass, releaseTile "
                    "after each (VmHWM " +
                    statusField("VmHWM:") + ")",
                seconds, catFiles(files));
            std::fflush(stdout);
            ::_exit(0);
        }
        int status = 0;
        ::waitpid(pid, &status, 0);
    }
    if (args.get("--cold", "no") == "yes") {
        // Out of core: each row starts with the files evicted from the page cache.
        evictFromPageCache(files);
        const double cat = catFiles(files);
        row("cold: cat SEGMENTS > /dev/null (from disk)", cat, cat);
        evictFromPageCache(files);
        ReaderOptions options;
        options.verifyChecksums = false;
        const Stopwatch start;
        const CacheReader reader(cache, options);
        const Timed first = combinePass(reader, treeWeights(reader.trees().size()), threads);
        row("cold: combine, " + std::to_string(threads) + " thread(s), open + pass (from disk)",
            start.seconds(), cat);
        (void)first;
    }
    const uint64_t ram = uint64_t{1} << 30;
    const double mem = memoryRead(ram);
    std::printf("| streaming read of 1 GiB of RAM (one thread) | %.3f | %.2f | |\n", mem,
                double(ram) / 1e9 / mem);
    return 0;
}

int openOneTile(const Args& args) {
    const std::string cache = args.get("--cache", "");
    const uint32_t tile = static_cast<uint32_t>(std::stoul(args.get("--tile", "0")));
    if (args.get("--cold", "no") == "yes") {
        const CacheReader probe(cache);
        std::vector<std::string> files = probe.segmentPaths();
        files.push_back(probe.directory() + "/" + kManifestFileName);
        evictFromPageCache(files);
    }
    const std::string before = statusField("VmRSS:");
    const Stopwatch start;
    const CacheReader reader(cache);
    const double openSeconds = start.seconds();
    const std::string afterOpen = statusField("VmRSS:");
    const std::vector<float> weights = treeWeights(reader.trees().size());
    std::vector<float> acc(3 * kPixelsPerTile, 0.0f);
    const Stopwatch combineStart;
    uint64_t chunks = 0;
    for (const TileRun& run : reader.tile(tile)) {
        for (uint32_t i = 0; i < run.chunkCount; ++i) {
            accumulateRgbeChunk(run.chunk(i), &weights[3 * size_t{run.treeIndices[i]}], acc.data());
        }
        chunks += run.chunkCount;
    }
    const double combineSeconds = combineStart.seconds();
    std::printf(
        "| cache | on disk GiB | tiles | trees | tile %u chunks | open s | combine s | VmRSS start "
        "| VmRSS after open | VmRSS after combine | VmHWM |\n",
        tile);
    std::printf("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n");
    std::printf("| %s | %.2f | %u | %zu | %llu | %.3f | %.3f | %s | %s | %s | %s |\n",
                cache.c_str(), double(reader.segmentFileBytes()) / double(uint64_t{1} << 30),
                reader.tileCount(), reader.trees().size(), static_cast<unsigned long long>(chunks),
                openSeconds, combineSeconds, before.c_str(), afterOpen.c_str(),
                statusField("VmRSS:").c_str(), statusField("VmHWM:").c_str());
    std::printf("(tile checksum %g)\n", static_cast<double>(acc[0] + acc[1024] + acc[2048]));
    return 0;
}

}  // namespace relume::bench_cache
