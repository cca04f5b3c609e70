// relume-bench-view --stream (stream_bench.h): one Beast client, all of its
// reads and writes asynchronous on one thread.
#include "stream_bench.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <map>
#include <vector>

#include <fmt/format.h>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>

namespace relume {
namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;
using Clock = std::chrono::steady_clock;

double msBetween(Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double, std::milli>(b - a).count();
}

double percentile(std::vector<double> v, double p) {
    if (v.empty()) return 0;
    std::sort(v.begin(), v.end());
    return v[std::min(v.size() - 1, static_cast<size_t>(p * static_cast<double>(v.size())))];
}

}  // namespace

StreamBenchResult runStreamBench(const StreamBenchOptions& o) {
    StreamBenchResult out;
    asio::io_context ioc;
    websocket::stream<tcp::socket> ws(ioc);
    beast::error_code ec;
    beast::get_lowest_layer(ws).connect(
        tcp::endpoint(asio::ip::make_address("127.0.0.1"), static_cast<uint16_t>(o.port)), ec);
    if (!ec) ws.handshake(fmt::format("127.0.0.1:{}", o.port), "/api/stream", ec);
    if (ec) {
        out.error = "cannot open the frame stream: " + ec.message();
        return out;
    }
    const uint64_t states = std::max<uint64_t>(2, static_cast<uint64_t>(o.rate * o.seconds));
    const auto period =
        std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / o.rate));
    // A closed ellipse through the middle of the keys' box, one lap in all.
    auto stateText = [&](uint64_t seq) {
        const double a = 2.0 * M_PI * static_cast<double>(seq) / static_cast<double>(states);
        nlohmann::json pos = nlohmann::json::array();
        for (int c = 0; c < 3; ++c) {
            const double lo = o.keyBoundsMin[c].get<double>(), hi = o.keyBoundsMax[c].get<double>();
            const double wave = c == 0 ? std::sin(a) : c == 1 ? 0.0 : 1.0 - std::cos(a);
            pos.push_back(0.5 * (lo + hi) + 0.2 * (hi - lo) * wave);
        }
        return nlohmann::json{{"seq", seq}, {"lights", {{{"pos", pos}, {"intensity", 1.0}}}}}
            .dump();
    };

    std::map<uint64_t, Clock::time_point> sentAt;  // states not yet in a received frame
    std::vector<double> latencies, renderMs, encodeMs;
    std::deque<std::string> outbox;
    bool writing = false, done = false;
    uint64_t next = 1;
    Clock::time_point start = Clock::now(), lastSent{};
    asio::steady_timer tick(ioc), deadline(ioc);
    beast::flat_buffer buffer;

    std::function<void()> write = [&] {
        if (writing || outbox.empty() || done) return;
        writing = true;
        ws.text(true);
        ws.async_write(asio::buffer(outbox.front()), [&](beast::error_code e, size_t) {
            writing = false;
            outbox.pop_front();
            if (e) {
                out.error = "write: " + e.message();
                done = true;
                return;
            }
            write();
        });
    };
    std::function<void()> send = [&] {
        if (done || next > states) return;
        const uint64_t seq = next++;
        lastSent = Clock::now();
        sentAt[seq] = lastSent;
        outbox.push_back(stateText(seq));
        ++out.states;
        write();
        tick.expires_at(start + period * static_cast<int64_t>(seq));
        tick.async_wait([&](beast::error_code e) {
            if (!e) send();
        });
    };
    std::function<void()> read = [&] {
        ws.async_read(buffer, [&](beast::error_code e, size_t) {
            if (e) {
                if (!done) out.error = "read: " + e.message();
                done = true;
                return;
            }
            const auto now = Clock::now();
            const std::string bytes = beast::buffers_to_string(buffer.data());
            buffer.consume(buffer.size());
            size_t n = 0;
            for (int i = 0; i < 4 && bytes.size() >= 4; ++i)
                n |= size_t{static_cast<unsigned char>(bytes[i])} << (8 * i);
            const nlohmann::json meta = nlohmann::json::parse(bytes.substr(4, n), nullptr, false);
            const uint64_t seq = meta.value("seq", uint64_t{0});
            ++out.frames;
            for (auto it = sentAt.begin(); it != sentAt.end() && it->first <= seq;) {
                latencies.push_back(msBetween(it->second, now));
                it = sentAt.erase(it);
            }
            const bool last = next > states;
            if (meta.value("kind", "") == "moving" && !last) {
                ++out.movingFrames;
                renderMs.push_back(meta.value("ms", 0.0));
                encodeMs.push_back(meta.value("encodeMs", 0.0));
            }
            if (last) ++out.passesAfter;
            if (meta.value("format", "") == "jpeg") {
                ++out.jpegFrames;
                out.jpegBytes += bytes.size() - 4 - n;
            }
            if (last && seq == states && meta.value("final", false)) {
                out.finalMs = msBetween(lastSent, now);
                done = true;
                tick.cancel();
                deadline.cancel();
                ws.async_close(websocket::close_code::normal, [](beast::error_code) {});
                return;
            }
            read();
        });
    };
    deadline.expires_after(std::chrono::duration_cast<Clock::duration>(
        std::chrono::duration<double>(o.seconds + 60.0)));
    deadline.async_wait([&](beast::error_code e) {
        if (e) return;
        out.error = "no final frame within 60 s of the last state";
        done = true;
        beast::get_lowest_layer(ws).close();
    });
    start = Clock::now();
    send();
    read();
    ioc.run();
    const double sendingMs = msBetween(start, lastSent);
    out.sentPerSecond = sendingMs > 0 ? 1e3 * static_cast<double>(out.states - 1) / sendingMs : 0;
    out.framesPerSecond =
        sendingMs > 0 ? 1e3 * static_cast<double>(out.movingFrames) / sendingMs : 0;
    out.latencyP50 = percentile(latencies, 0.5);
    out.latencyP95 = percentile(latencies, 0.95);
    out.renderMsP50 = percentile(renderMs, 0.5);
    out.encodeMsP50 = percentile(encodeMs, 0.5);
    out.latencyMax = latencies.empty() ? 0 : *std::max_element(latencies.begin(), latencies.end());
    return out;
}

}  // namespace relume
