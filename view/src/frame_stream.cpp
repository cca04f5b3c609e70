// The frame stream of frame_stream.h: Beast WebSocket sessions on one I/O
// thread, a render thread per session.
#include "frame_stream.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <thread>

#include <sys/socket.h>
#include <unistd.h>

#include <fmt/format.h>
#include <tbb/parallel_for.h>
#include <turbojpeg.h>
#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include "relume/core/image.h"
#include "relume/core/log.h"

namespace relume {
namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;
using Clock = std::chrono::steady_clock;

std::chrono::milliseconds millis(double seconds) {
    return std::chrono::milliseconds(static_cast<int64_t>(std::ceil(1e3 * seconds)));
}

// A close frame's reason holds at most 123 bytes: cut at a character's start.
std::string closeReasonText(const std::string& text) {
    if (text.size() <= 120) return text;
    size_t n = 120;
    while (n > 0 && (static_cast<unsigned char>(text[n]) & 0xc0u) == 0x80u) --n;
    return text.substr(0, n);
}

char lower(char c) {
    return c >= 'A' && c <= 'Z' ? static_cast<char>(c - 'A' + 'a') : c;
}

std::string lowered(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(), lower);
    return s;
}

// A browser sends Origin with every WebSocket; a page of another site must
// not drive this server (its HTTP API is out of such a page's reach: JSON
// POSTs need CORS, which relume-view never grants). No Origin: not a browser.
bool sameOrigin(const http::request<http::empty_body>& req) {
    const auto origin = req.find(http::field::origin);
    if (origin == req.end()) return true;
    std::string o = lowered(std::string(origin->value()));
    for (const char* scheme : {"http://", "https://"})
        if (o.rfind(scheme, 0) == 0) o = o.substr(std::char_traits<char>::length(scheme));
    return o == lowered(std::string(req[http::field::host]));
}

}  // namespace

std::vector<unsigned char> tonemapRows(const ImageRGB& image, float exposureStops) {
    const float scale = std::exp2(exposureStops);
    std::vector<unsigned char> bytes(image.pixels.size() * 3);
    const size_t width = static_cast<size_t>(image.width);
    tbb::parallel_for(0, image.height, [&](int y) {
        const size_t row = static_cast<size_t>(y) * width;
        for (size_t i = row; i < row + width; ++i)
            for (int c = 0; c < 3; ++c)
                bytes[3 * i + static_cast<size_t>(c)] = linearToSrgb8(image.pixels[i][c] * scale);
    });
    return bytes;
}

std::vector<unsigned char> encodeJpeg(const std::vector<unsigned char>& rgb, int width, int height,
                                      int quality) {
    tjhandle handle = tjInitCompress();
    if (!handle) throw std::runtime_error("JPEG: cannot start libjpeg-turbo's encoder");
    unsigned char* out = nullptr;
    unsigned long size = 0;
    const int failed = tjCompress2(handle, rgb.data(), width, 0, height, TJPF_RGB, &out, &size,
                                   TJSAMP_420, std::clamp(quality, 1, 100), TJFLAG_FASTDCT);
    const std::string error = failed ? tjGetErrorStr2(handle) : "";
    std::vector<unsigned char> jpeg;
    if (!failed) jpeg.assign(out, out + size);
    tjFree(out);
    tjDestroy(handle);
    if (failed) throw std::runtime_error("JPEG: " + error);
    return jpeg;
}

struct FrameStreamHub::Impl {
    StreamLimits limits;
    StreamHandlers handlers;
    asio::io_context ioc{1};
    asio::executor_work_guard<asio::io_context::executor_type> work{asio::make_work_guard(ioc)};
    std::thread io;

    struct Session;
    mutable std::mutex mutex;  // guards sessions, counters, stopped
    std::vector<std::shared_ptr<Session>> sessions;
    StreamCounters counters;
    bool stopped = false;
    // The first PNG loads OpenImageIO's module (core/image.h, ~0.4 s of CPU):
    // loaded beside the frames once the first socket opens, so that neither
    // that socket's first frame nor its first still frame waits for it.
    std::thread pngWarmUp;

    template <class F>
    void count(F&& f) {
        std::lock_guard<std::mutex> lock(mutex);
        f(counters);
    }

    // Joins the render threads of sessions that have ended. Under `mutex`.
    void reap();
};

// One page's socket. Its WebSocket is touched on the I/O thread only; the
// render thread hands writes over by posting.
struct FrameStreamHub::Impl::Session : std::enable_shared_from_this<Session> {
    Session(Impl& h, tcp::socket socket) : hub(h), ws(std::move(socket)) {}

    Impl& hub;
    websocket::stream<beast::tcp_stream> ws;
    beast::flat_buffer buffer;

    std::mutex mutex;  // guards the fields below
    std::condition_variable changed;
    std::optional<StreamState> pending;   // the newest state not yet rendered
    bool closed = false;                  // no more frames: the socket closes or has closed
    bool writing = false;                 // a frame's write is in flight
    Clock::time_point writeStarted;       // of the write in flight
    std::shared_ptr<std::string> queued;  // the pass that goes out after it
    bool ioDone = false;                  // the read loop has ended

    std::thread renderer;
    bool rendererDone = false;  // under hub.mutex

    // I/O thread.
    void accept(const http::request<http::empty_body>& req) {
        beast::get_lowest_layer(ws).expires_never();
        websocket::stream_base::timeout t;
        t.handshake_timeout = millis(hub.limits.handshakeSeconds);
        t.idle_timeout = millis(hub.limits.idleSeconds);
        t.keep_alive_pings = true;
        ws.set_option(t);
        ws.read_message_max(hub.limits.maxMessageBytes);
        ws.set_option(websocket::stream_base::decorator(
            [](websocket::response_type& res) { res.set(http::field::server, "relume-view"); }));
        ws.async_accept(req, [self = shared_from_this()](beast::error_code ec) {
            if (ec) return self->finish();
            self->read();
        });
    }

    void read() {
        ws.async_read(buffer, [self = shared_from_this()](beast::error_code ec, size_t) {
            if (ec) return self->finish();
            self->received();
        });
    }

    void received() {
        if (!ws.got_text()) {
            buffer.consume(buffer.size());
            return refuse(websocket::close_code::unknown_data,
                          "binary messages are not accepted: send light states as JSON text");
        }
        const std::string text = beast::buffers_to_string(buffer.data());
        buffer.consume(buffer.size());
        StreamState state;
        try {
            state = hub.handlers.parse(text);
        } catch (const RequestError& e) {
            return refuse(websocket::close_code::policy_error, e.message);
        } catch (const std::exception& e) {
            return refuse(websocket::close_code::internal_error, e.what());
        }
        bool replaced = false;
        {
            std::lock_guard<std::mutex> lock(mutex);
            replaced = pending.has_value();
            pending = std::move(state);
        }
        changed.notify_all();
        hub.count([&](StreamCounters& c) {
            ++c.states;
            c.superseded += replaced;
        });
        read();
    }

    // I/O thread: a close frame with `reason`, then the socket closes.
    void refuse(websocket::close_code code, const std::string& reason) {
        hub.count([](StreamCounters& c) { ++c.closedBad; });
        closeWith(code, reason);
    }

    void closeWith(websocket::close_code code, const std::string& reason) {
        markClosed();
        if (!ws.is_open()) return finish();
        ws.async_close(websocket::close_reason(code, closeReasonText(reason)),
                       [self = shared_from_this()](beast::error_code) { self->finish(); });
    }

    void markClosed() {
        {
            std::lock_guard<std::mutex> lock(mutex);
            closed = true;
        }
        changed.notify_all();
    }

    // I/O thread: the read loop (or the close) is over.
    void finish() {
        bool first = false;
        {
            std::lock_guard<std::mutex> lock(mutex);
            closed = true;
            first = !ioDone;
            ioDone = true;
        }
        changed.notify_all();
        beast::error_code ignored;
        beast::get_lowest_layer(ws).socket().close(ignored);
        if (first) hub.count([](StreamCounters& c) { --c.open; });
    }

    // Render thread: the pass goes out now, or after the write in flight
    // (replacing a pass that waits there already: the newest wins); never
    // blocks. False when the session is closed, or closes now: a write in
    // flight for writeSeconds (a client that does not read).
    bool send(StreamPass&& pass) {
        const std::string meta =
            pass.meta.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
        auto bytes = std::make_shared<std::string>();
        bytes->reserve(4 + meta.size() + pass.image.size());
        for (int i = 0; i < 4; ++i)
            bytes->push_back(static_cast<char>((meta.size() >> (8 * i)) & 0xffu));
        *bytes += meta;
        bytes->append(reinterpret_cast<const char*>(pass.image.data()), pass.image.size());
        std::unique_lock<std::mutex> lock(mutex);
        if (closed) return false;
        if (writing) {
            if (Clock::now() - writeStarted > millis(hub.limits.writeSeconds)) {
                lock.unlock();
                closeSlow();
                return false;
            }
            const bool dropped = queued != nullptr;
            queued = std::move(bytes);
            lock.unlock();
            if (dropped) hub.count([](StreamCounters& c) { ++c.passesDropped; });
            return true;
        }
        writing = true;
        writeStarted = Clock::now();
        lock.unlock();
        asio::post(ws.get_executor(),
                   [self = shared_from_this(), bytes] { self->write(std::move(bytes)); });
        return true;
    }

    // I/O thread.
    void write(std::shared_ptr<std::string> bytes) {
        ws.binary(true);
        const std::string& b = *bytes;
        ws.async_write(asio::buffer(b),
                       [self = shared_from_this(), bytes](beast::error_code ec, size_t) {
                           std::shared_ptr<std::string> next;
                           {
                               std::lock_guard<std::mutex> l(self->mutex);
                               if (ec) self->closed = true;
                               next = ec ? nullptr : std::move(self->queued);
                               self->queued = nullptr;
                               self->writing = next != nullptr;
                               if (next) self->writeStarted = Clock::now();
                           }
                           self->changed.notify_all();
                           if (!ec) self->hub.count([](StreamCounters& c) { ++c.frames; });
                           if (next) self->write(std::move(next));
                       });
    }

    void closeSlow() {
        markClosed();
        hub.count([](StreamCounters& c) { ++c.closedSlow; });
        asio::post(ws.get_executor(), [self = shared_from_this()] { self->finish(); });
    }

    // The render thread: the newest state, its moving frame, and when no
    // newer state comes within stillSeconds (or the state said "still"),
    // its refining passes.
    void renderLoop() {
        uint64_t frameNumber = 0;
        auto emit = [&](StreamPass&& pass) {
            if (!send(std::move(pass))) return false;
            std::lock_guard<std::mutex> lock(mutex);
            return !closed && !pending.has_value();
        };
        for (;;) {
            StreamState state;
            {
                // A pass waiting behind the write in flight: the next frame
                // would only replace it. Wait for the socket to take it.
                std::unique_lock<std::mutex> lock(mutex);
                if (!changed.wait_for(lock, millis(hub.limits.writeSeconds),
                                      [&] { return closed || queued == nullptr; })) {
                    lock.unlock();
                    closeSlow();
                    break;
                }
                changed.wait(lock, [&] { return closed || pending.has_value(); });
                if (closed) break;
                state = std::move(*pending);
                pending.reset();
            }
            try {
                hub.handlers.render(state, frameNumber++, false, emit);
                bool refine = false;
                {
                    std::unique_lock<std::mutex> lock(mutex);
                    const auto quiet = [&] { return closed || pending.has_value(); };
                    if (!state.still)
                        changed.wait_for(lock, millis(hub.limits.stillSeconds), quiet);
                    refine = !quiet();
                }
                if (refine) hub.handlers.render(state, frameNumber, true, emit);
            } catch (const std::exception& e) {
                log::warn(fmt::format("relume-view: frame stream: {}", e.what()));
                const std::string reason = e.what();
                asio::post(ws.get_executor(), [self = shared_from_this(), reason] {
                    self->closeWith(websocket::close_code::internal_error, reason);
                });
                break;
            }
        }
        std::lock_guard<std::mutex> lock(hub.mutex);
        rendererDone = true;
    }
};

void FrameStreamHub::Impl::reap() {
    for (auto it = sessions.begin(); it != sessions.end();) {
        if ((*it)->rendererDone) {
            (*it)->renderer.join();
            it = sessions.erase(it);
        } else {
            ++it;
        }
    }
}

FrameStreamHub::FrameStreamHub(const StreamLimits& limits, StreamHandlers handlers)
    : impl_(std::make_unique<Impl>()) {
    impl_->limits = limits;
    impl_->handlers = std::move(handlers);
    impl_->io = std::thread([impl = impl_.get()] { impl->ioc.run(); });
}

FrameStreamHub::~FrameStreamHub() {
    stop();
}

int FrameStreamHub::adopt(int fd, const std::string& request, std::string& message) {
    http::request_parser<http::empty_body> parser;
    beast::error_code ec;
    parser.put(asio::buffer(request), ec);
    if (ec || !parser.is_header_done()) {
        message = "malformed upgrade request";
        return 400;
    }
    http::request<http::empty_body> req = parser.release();
    if (!sameOrigin(req)) {
        message = "Origin: not this server's page (the stream serves its own origin only)";
        return 403;
    }
    sockaddr_storage address{};
    socklen_t length = sizeof(address);
    if (::getsockname(fd, reinterpret_cast<sockaddr*>(&address), &length) != 0) {
        message = "the connection is gone";
        return 500;
    }
    std::lock_guard<std::mutex> lock(impl_->mutex);
    if (impl_->stopped) {  // stop() joins the render threads itself
        message = "the server is stopping";
        return 503;
    }
    impl_->reap();
    if (impl_->counters.open >= impl_->limits.maxSessions) {
        message = fmt::format("{} frame streams open already: try again", impl_->counters.open);
        return 503;
    }
    tcp::socket socket(impl_->ioc);
    socket.assign(address.ss_family == AF_INET6 ? tcp::v6() : tcp::v4(), fd, ec);
    if (ec) {
        message = "cannot take over the connection: " + ec.message();
        return 500;
    }
    auto session = std::make_shared<Impl::Session>(*impl_, std::move(socket));
    impl_->sessions.push_back(session);
    ++impl_->counters.sessions;
    ++impl_->counters.open;
    session->renderer = std::thread([s = session.get()] { s->renderLoop(); });
    if (!impl_->pngWarmUp.joinable())
        impl_->pngWarmUp = std::thread([] {
            try {
                (void)encodePngPreview(ImageRGB(1, 1), 0.0f);
            } catch (const std::exception&) {  // the still frame will say why
            }
        });
    asio::post(impl_->ioc, [session, req = std::move(req)] { session->accept(req); });
    return 0;
}

void FrameStreamHub::stop() {
    std::vector<std::shared_ptr<Impl::Session>> sessions;
    {
        std::lock_guard<std::mutex> lock(impl_->mutex);
        if (impl_->stopped) return;
        impl_->stopped = true;
        sessions = impl_->sessions;
    }
    for (const auto& s : sessions) {
        s->markClosed();
        asio::post(impl_->ioc, [s] {
            s->closeWith(websocket::close_code::going_away, "the server is stopping");
        });
    }
    for (const auto& s : sessions) s->renderer.join();
    if (impl_->pngWarmUp.joinable()) impl_->pngWarmUp.join();
    // The close handshakes get a moment; then whatever is left is dropped.
    impl_->work.reset();
    const auto deadline = Clock::now() + std::chrono::milliseconds(500);
    while (Clock::now() < deadline && !impl_->ioc.stopped()) {
        {
            std::lock_guard<std::mutex> lock(impl_->mutex);
            if (impl_->counters.open == 0) break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    impl_->ioc.stop();
    impl_->io.join();
    std::lock_guard<std::mutex> lock(impl_->mutex);
    impl_->sessions.clear();
}

StreamCounters FrameStreamHub::counters() const {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    return impl_->counters;
}

}  // namespace relume
