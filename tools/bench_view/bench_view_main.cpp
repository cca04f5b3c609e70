// relume-bench-view: a bounded load test of relume-view's API on loopback.
// Starts a ViewServer over CACHE in this process (or uses --url's server),
// runs --clients threads, each POSTing /api/frame with its own random lights
// in the keys' box, until --seconds have passed or --max-requests have been
// made, and prints requests/s, latency percentiles and errors, next to the
// rate of the same frames rendered directly (no HTTP, no PNG): the machine's
// own limit for this cache. With --stream, the frame stream instead
// (stream_bench.h): states at --rate per second on one WebSocket, latency to
// the frame received and frames received per second. Exits 1 when any
// request failed.
#include <algorithm>
#include <atomic>
#include <cstdio>
#include <mutex>
#include <random>
#include <thread>

#include <fmt/format.h>
#include <httplib.h>
#include <nlohmann/json.hpp>

#include "relume/cache_format/reader.h"
#include "relume/core/cli.h"
#include "relume/core/error.h"
#include "relume/core/image.h"
#include "relume/core/memory.h"
#include "relume/core/stopwatch.h"
#include "relume/view/view.h"
#include "stream_bench.h"

using namespace relume;

namespace {

struct Sample {
    double ms;
    bool ok;
};

double percentile(std::vector<double> v, double p) {
    if (v.empty()) return 0;
    std::sort(v.begin(), v.end());
    const size_t i = std::min(v.size() - 1, static_cast<size_t>(p * static_cast<double>(v.size())));
    return v[i];
}

}  // namespace

int main(int argc, char** argv) {
    // The heap as relume-view keeps it (view_main.cpp): freed frame buffers
    // reused, not fresh pages per frame.
    reuseFreedBuffersUpTo(size_t{64} << 20);
    return cli::guardedMain("relume-bench-view", [&]() -> int {
        cli::Args args("relume-bench-view",
                       "Load test of relume-view's POST /api/frame on loopback: concurrent clients "
                       "with random lights,\nbounded in time and count; prints requests/s and "
                       "latency percentiles.");
        args.positional("CACHE", "a cache directory written by relume-precompute");
        args.value("--clients", "N", "concurrent clients (default 8)");
        args.value("--seconds", "S", "stop after S seconds (default 30)");
        args.value("--max-requests", "N", "stop after N requests in all (default 100000)");
        args.value("--threads", "T", "the server's render threads (default: all cores)");
        args.value("--seed", "N", "seeds the lights (default 1)");
        args.flag("--exact", "the server plays without the compact part");
        args.flag("--stream",
                  "measure the frame stream (GET /api/stream, one WebSocket) instead of POSTs");
        args.value("--rate", "HZ", "with --stream: light states sent per second (default 60)");
        args.value("--moving-budget", "MS",
                   "with --stream: the server's dynamic resolution of moving frames "
                   "(relume-view --moving-budget; default 0: off)");
        if (!args.parse(argc, argv)) return 0;
        for (const char* flag : {"--rate", "--moving-budget"})
            if (args.has(flag) && !args.has("--stream"))
                throw UsageError(flag, "only applies with --stream");
        const double streamRate = args.number("--rate", 60.0, 1.0, 1000.0);
        const int clients = static_cast<int>(args.integer("--clients", 8, 1, 256));
        const double seconds = args.number("--seconds", 30.0, 0.1, 3600.0);
        const long maxRequests = args.integer("--max-requests", 100000, 1, 100000000);
        const auto seed = static_cast<uint64_t>(args.integer("--seed", 1, 0, 1L << 40));

        ViewOptions options;
        options.port = 0;
        options.player.threads = static_cast<int>(args.integer("--threads", 0, 0, 1024));
        options.player.useCompact = !args.has("--exact");
        options.httpThreads = clients;
        options.movingBudgetMs = args.number("--moving-budget", 0.0, 0.0, 1e6);
        ViewServer server(args.positionals()[0], options);
        const int port = server.bind();
        std::thread serving([&] { server.serve(); });

        // Lights: uniform in the keys' box, one per request.
        const nlohmann::json info = server.info();
        auto lo = info["keyBounds"]["min"], hi = info["keyBounds"]["max"];
        auto body = [&](std::mt19937_64& rng) {
            std::uniform_real_distribution<double> u(0.0, 1.0);
            nlohmann::json pos = nlohmann::json::array();
            for (int c = 0; c < 3; ++c) {
                const double a = lo[c].get<double>(), b = hi[c].get<double>();
                pos.push_back(a + (b - a) * u(rng));
            }
            return nlohmann::json{{"lights", {{{"pos", pos}, {"intensity", 1.0}}}}}.dump();
        };

        auto heading = [&](const char* what) {
            const std::shared_ptr<CachePlayer> p = server.player();
            std::printf("## relume-view %s: %s (%d×%d, %zu trees%s)\n\n", what,
                        args.positionals()[0].c_str(), p->width(), p->height(),
                        p->reader().trees().size(), p->playsCompact() ? ", compact" : "");
        };
        if (args.has("--stream")) {
            const StreamBenchResult r = runStreamBench({port, streamRate, seconds, lo, hi});
            server.stop();
            serving.join();
            heading("frame stream");
            std::printf(
                "| states | states/s | frames/s received | p50 ms | p95 ms | max ms | server: "
                "frame ms + JPEG ms | passes after | final after last state, ms | JPEG KiB |\n");
            std::printf("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
            std::printf(
                "| %llu | %.1f | %.1f | %.2f | %.2f | %.2f | %.2f + %.2f | %llu | %.1f | %.1f |\n",
                static_cast<unsigned long long>(r.states), r.sentPerSecond, r.framesPerSecond,
                r.latencyP50, r.latencyP95, r.latencyMax, r.renderMsP50, r.encodeMsP50,
                static_cast<unsigned long long>(r.passesAfter), r.finalMs,
                r.jpegFrames
                    ? static_cast<double>(r.jpegBytes) / 1024.0 / static_cast<double>(r.jpegFrames)
                    : 0.0);
            if (!r.error.empty()) std::fprintf(stderr, "relume-bench-view: %s\n", r.error.c_str());
            return r.error.empty() && r.finalMs >= 0 ? 0 : 1;
        }

        // The limit: the same kind of frames rendered directly, one after another.
        double directMs = 0, renderMs = 0, pngMs = 0;
        {
            std::mt19937_64 rng(seed ^ 0x5eedu);
            const int n = 8;
            for (int i = 0; i < n; ++i) {
                FrameRequest r = server.parseFrameRequest(body(rng));
                Stopwatch phase;
                ViewServer::Rendered f = server.render(r);
                renderMs += 1e3 * phase.lap() / n;
                (void)encodePngPreview(f.image, 0.0f);
                pngMs += 1e3 * phase.lap() / n;
            }
            directMs = renderMs + pngMs;
        }

        std::atomic<long> issued{0};
        std::mutex mutex;
        std::vector<Sample> samples;
        std::vector<std::string> errors;
        const Stopwatch start;
        std::vector<std::thread> threads;
        for (int c = 0; c < clients; ++c)
            threads.emplace_back([&, c] {
                httplib::Client client("127.0.0.1", port);
                client.set_read_timeout(60, 0);
                std::mt19937_64 rng(seed + static_cast<uint64_t>(c) * 7919u);
                std::vector<Sample> mine;
                while (start.seconds() < seconds && issued.fetch_add(1) < maxRequests) {
                    const std::string b = body(rng);
                    const Stopwatch request;
                    auto res = client.Post("/api/frame", b, "application/json");
                    const double ms = request.milliseconds();
                    const bool ok = res && res->status == 200 &&
                                    res->get_header_value("Content-Type") == "image/png" &&
                                    res->body.size() > 8;
                    mine.push_back({ms, ok});
                    if (!ok) {
                        std::lock_guard<std::mutex> lock(mutex);
                        if (errors.size() < 5)
                            errors.push_back(res ? fmt::format("HTTP {}: {}", res->status,
                                                               res->body.substr(0, 200))
                                                 : "no response: " +
                                                       httplib::to_string(res.error()));
                    }
                }
                std::lock_guard<std::mutex> lock(mutex);
                samples.insert(samples.end(), mine.begin(), mine.end());
            });
        for (auto& t : threads) t.join();
        const double wall = start.seconds();
        server.stop();
        serving.join();

        std::vector<double> ms;
        size_t failed = 0;
        for (const Sample& s : samples) {
            ms.push_back(s.ms);
            failed += !s.ok;
        }
        const double rate = static_cast<double>(samples.size()) / wall;
        heading("load test");
        std::printf(
            "| clients | requests | seconds | requests/s | p50 ms | p99 ms | max ms | errors "
            "| direct: frame ms + PNG ms | requests/s × direct ms |\n");
        std::printf("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
        std::printf("| %d | %zu | %.2f | %.1f | %.2f | %.2f | %.2f | %zu | %.2f + %.2f | %.2f |\n",
                    clients, samples.size(), wall, rate, percentile(ms, 0.50), percentile(ms, 0.99),
                    ms.empty() ? 0.0 : *std::max_element(ms.begin(), ms.end()), failed, renderMs,
                    pngMs, rate * directMs * 1e-3);
        for (const std::string& e : errors)
            std::fprintf(stderr, "relume-bench-view: %s\n", e.c_str());
        return failed == 0 && !samples.empty() ? 0 : 1;
    });
}
