// relume-bench-compact-kernel NAME=CACHE...: the compact combine
// (CachePlayer::combineCompact) with each kernel this CPU runs, on prebuilt
// caches with a current compact part. Per cache and kernel: ms per frame
// (median of --frames, after one untimed frame), the factor bytes read per
// frame over that time (GB/s) and its ratio to a streaming read of the same
// bytes measured in the same run (alternated with the frames), and GFLOP/s
// against the FMA peak of this machine's threads measured here too.
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <immintrin.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/task_arena.h>

#include "compact_kernel.h"
#include "relume/cache_format/compact.h"
#include "relume/cache_format/format.h"
#include "relume/cache_format/reader.h"
#include "relume/core/cli.h"
#include "relume/core/cpu.h"
#include "relume/core/error.h"
#include "relume/core/log.h"
#include "relume/core/stopwatch.h"
#include "relume/player/player.h"

using namespace relume;

namespace {

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

// Σ of `count` halves as 64-bit words, 64 bytes a step (AVX2 loads).
__attribute__((target("avx2"))) uint64_t sumHalves(const uint16_t* at, size_t count) {
    __m256i a = _mm256_setzero_si256(), b = _mm256_setzero_si256();
    size_t i = 0;
    for (; i + 32 <= count; i += 32) {
        a = _mm256_add_epi64(a, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(at + i)));
        b = _mm256_add_epi64(b, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(at + i + 16)));
    }
    alignas(32) uint64_t lanes[4];
    _mm256_store_si256(reinterpret_cast<__m256i*>(lanes), _mm256_add_epi64(a, b));
    uint64_t sum = lanes[0] + lanes[1] + lanes[2] + lanes[3];
    for (; i < count; ++i) sum += at[i];
    return sum;
}

// Reads every tile's U and Vᵀ (contiguous in the part: cache-format.md §10),
// tile-parallel as the combine is: the streaming read of the bytes the
// kernels read.
uint64_t streamRead(const cache::CompactView& view, tbb::task_arena& arena) {
    uint64_t total = 0;
    arena.execute([&] {
        total = tbb::parallel_reduce(
            tbb::blocked_range<uint32_t>(0, static_cast<uint32_t>(view.tiles.size()), 1),
            uint64_t{0},
            [&](const tbb::blocked_range<uint32_t>& r, uint64_t acc) {
                for (uint32_t t = r.begin(); t < r.end(); ++t) {
                    const cache::CompactTileEntry& e = view.tiles[t];
                    acc += sumHalves(view.u(t), size_t{e.rank} * (cache::kCompactRows + e.columns));
                }
                return acc;
            },
            std::plus<uint64_t>());
    });
    return total;
}

// Independent FMA chains (10, enough to cover FMA's latency) on one thread:
// a value that keeps them from being optimised away.
__attribute__((target("avx2,fma"))) float fmaChains8(int iterations) {
    __m256 a[10];
    for (int k = 0; k < 10; ++k) a[k] = _mm256_set1_ps(static_cast<float>(k));
    const __m256 x = _mm256_set1_ps(0.999f), y = _mm256_set1_ps(1e-3f);
    for (int i = 0; i < iterations; ++i)
        for (int k = 0; k < 10; ++k) a[k] = _mm256_fmadd_ps(a[k], x, y);
    float s = 0;
    for (int k = 0; k < 10; ++k) s += _mm256_cvtss_f32(a[k]);
    return s;
}

__attribute__((target("avx512f"))) float fmaChains16(int iterations) {
    __m512 a[10];
    for (int k = 0; k < 10; ++k) a[k] = _mm512_set1_ps(static_cast<float>(k));
    const __m512 x = _mm512_set1_ps(0.999f), y = _mm512_set1_ps(1e-3f);
    for (int i = 0; i < iterations; ++i)
        for (int k = 0; k < 10; ++k) a[k] = _mm512_fmadd_ps(a[k], x, y);
    alignas(64) float lanes[16];
    float s = 0;
    for (int k = 0; k < 10; ++k) _mm512_store_ps(lanes, a[k]), s += lanes[0];
    return s;
}

// The FMA peak of the arena's threads, flops per second, for `width` lanes.
double fmaPeak(tbb::task_arena& arena, int threads, int width) {
    constexpr int kIterations = 20'000'000;
    std::vector<float> sinks(static_cast<size_t>(threads));
    Stopwatch t;
    arena.execute([&] {
        tbb::parallel_for(0, threads, [&](int i) {
            sinks[static_cast<size_t>(i)] =
                width == 16 ? fmaChains16(kIterations) : fmaChains8(kIterations);
        });
    });
    const double seconds = t.seconds();
    volatile float sink = sinks[0];
    (void)sink;
    return 2.0 * width * 10 * double{kIterations} * threads / seconds;
}

void cacheRows(const std::string& name, const std::string& dir, int threads, int frames,
               double peak8, double peak16) {
    PlayerOptions probe;
    probe.threads = threads;
    probe.verifyChecksums = false;
    CachePlayer first(dir, probe);
    if (!first.playsCompact())
        throw UsageError(name, dir + " has no current compact part (run relume-compact first)");
    cache::CompactFile file(dir, first.reader().manifest());
    const cache::CompactView& view = file.view();
    uint64_t uBytes = 0, vBytes = 0, otherBytes = 0, flops = 0, ranks = 0, columns = 0;
    for (const cache::CompactTileEntry& e : view.tiles) {
        uBytes += 2 * uint64_t{cache::kCompactRows} * e.rank;
        vBytes += 2 * uint64_t{e.rank} * e.columns;
        otherBytes += 4 * uint64_t{e.rank} + 4 * uint64_t{e.columns};  // σ, tree ids
        // A multiply-add is 2 flops: 3 channels of Vᵀ·w, then U·y.
        flops += 2 * uint64_t{e.rank} * (3 * uint64_t{e.columns} + cache::kCompactRows);
        ranks += e.rank, columns += e.columns;
    }
    const uint64_t halfBytes = uBytes + vBytes;
    const size_t tiles = view.tiles.size();
    std::mt19937 rng(1);
    std::uniform_real_distribution<float> unit(0.0f, 1.0f);
    std::vector<float> w(first.reader().trees().size() * 3);
    for (float& x : w) x = unit(rng);
    tbb::task_arena arena(threads);
    volatile uint64_t sink = 0;
    sink = sink + streamRead(view, arena);  // page cache and mappings warm
    for (CompactKernel kernel :
         {CompactKernel::Scalar, CompactKernel::F16c, CompactKernel::Avx2, CompactKernel::Avx512}) {
        if (!detail::compactKernelSupported(kernel)) continue;
        PlayerOptions o = probe;
        o.compactKernel = kernel;
        CachePlayer player(dir, o);
        player.combineCompact(w);
        // Alternate read and frame, so that drift of this shared machine
        // hits both alike; the ratio is the median of the pairs'.
        std::vector<double> reads, combines, ratios;
        for (int i = 0; i < frames; ++i) {
            Stopwatch t;
            sink = sink + streamRead(view, arena);
            reads.push_back(t.seconds());
            FrameTiming timing;
            player.combineCompact(w, &timing);
            combines.push_back(timing.combine);
        }
        // And back to back, as a player's frames come (no read between).
        std::vector<double> alone;
        for (int i = 0; i < frames; ++i) {
            FrameTiming timing;
            player.combineCompact(w, &timing);
            alone.push_back(timing.combine);
        }
        // The scalar kernel reads float factors: twice the bytes.
        const double bytes = static_cast<double>(
            (kernel == CompactKernel::Scalar ? 2 * halfBytes : halfBytes) + otherBytes);
        const double read = median(reads), combine = median(combines);
        const double readRate = static_cast<double>(halfBytes) / read;
        const double peak = kernel == CompactKernel::Avx512 ? peak16 : peak8;
        std::printf(
            "| %s | %zu | %.1f | %.1f | %.1f MiB (Vᵀ %.0f %%) | %s | %.2f | %.2f | %.1f | %.1f | "
            "%.2f | %.1f | %.3f |\n",
            name.c_str(), tiles, static_cast<double>(columns) / static_cast<double>(tiles),
            static_cast<double>(ranks) / static_cast<double>(tiles),
            static_cast<double>(halfBytes) / 1048576.0,
            100.0 * static_cast<double>(vBytes) / static_cast<double>(halfBytes),
            detail::compactKernelName(kernel), 1e3 * combine, 1e3 * median(alone),
            bytes / combine / 1e9, readRate / 1e9, bytes / combine / readRate,
            static_cast<double>(flops) / combine / 1e9,
            static_cast<double>(flops) / combine / peak);
    }
}

}  // namespace

int main(int argc, char** argv) {
    return cli::guardedMain("relume-bench-compact-kernel", [&] {
        cli::Args args("relume-bench-compact-kernel",
                       "The compact combine's kernels against the streaming read and the FMA "
                       "peak, on prebuilt caches with a compact part.");
        args.positional("NAME=CACHE", "a label and a cache with a current compact part");
        args.lastPositionalRepeats();
        args.value("--threads", "T", "threads (default: all cores)");
        args.value("--frames", "F", "timed frames per kernel (default 15)");
        if (!args.parse(argc, argv)) return 0;
        // The streaming read and the FMA peak use AVX2 + FMA.
        if (!cpu::hasAvx2Fma())
            throw std::runtime_error("relume-bench-compact-kernel: this CPU has no AVX2 + FMA");
        log::setVerbose(false);
        const int threads = static_cast<int>(
            args.integer("--threads", tbb::this_task_arena::max_concurrency(), 1, 1024));
        const int frames = static_cast<int>(args.integer("--frames", 15, 1, 10000));
        tbb::task_arena arena(threads);
        const double peak8 = fmaPeak(arena, threads, 8);
        const double peak16 = cpu::hasAvx512Skx() ? fmaPeak(arena, threads, 16) : peak8;
        std::printf(
            "## The compact combine's kernels (%d threads; FMA peak %.1f GFLOP/s with "
            "AVX2, %.1f with AVX-512; medians of %d frames)\n\n",
            threads, peak8 / 1e9, peak16 / 1e9, frames);
        std::printf(
            "| cache | tiles | columns per tile | mean rank | U + Vᵀ binary16 | kernel | "
            "combine ms | back to back ms | GB/s | streaming read GB/s | / read | GFLOP/s | / FMA "
            "peak |\n"
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
        for (const std::string& spec : args.positionals()) {
            const size_t eq = spec.find('=');
            if (eq == std::string::npos)
                throw UsageError("NAME=CACHE", "expected NAME=CACHE, got '" + spec + "'");
            cacheRows(spec.substr(0, eq), spec.substr(eq + 1), threads, frames, peak8, peak16);
        }
        return 0;
    });
}
