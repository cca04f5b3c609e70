// The connection front of http_front.h: one epoll thread reads every
// connection's request under deadlines; workers run httplib's processing.
#include "http_front.h"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <mutex>
#include <string>
#include <thread>
#include <unordered_map>
#include <vector>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <fmt/format.h>

#include "relume/core/log.h"

namespace relume {
namespace {

using Clock = std::chrono::steady_clock;

Clock::duration seconds(double s) {
    return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

// httplib's accept loop enqueues `process_and_close_socket(sock)` for every
// socket; run inline, that only hands the socket to the front.
class InlineQueue final : public httplib::TaskQueue {
  public:
    void enqueue(std::function<void()> fn) override { fn(); }
    void shutdown() override {}
};

// One request's bytes, buffered by the front: httplib reads them from here and
// writes its response straight to the socket, under one deadline.
class BufferedStream final : public httplib::Stream {
  public:
    BufferedStream(int fd, const std::string& in, size_t end, Clock::time_point writeDeadline)
        : fd_(fd), in_(in), end_(end), deadline_(writeDeadline) {}

    bool is_readable() const override { return pos_ < end_; }
    bool is_writable() const override { return waitWritable(); }
    ssize_t read(char* ptr, size_t size) override {
        const size_t n = std::min(size, end_ - pos_);
        std::memcpy(ptr, in_.data() + pos_, n);
        pos_ += n;
        return static_cast<ssize_t>(n);
    }
    ssize_t write(const char* ptr, size_t size) override {
        size_t done = 0;
        while (done < size) {
            const ssize_t n = ::send(fd_, ptr + done, size - done, MSG_NOSIGNAL | MSG_DONTWAIT);
            if (n > 0) {
                done += static_cast<size_t>(n);
                written_ += static_cast<size_t>(n);
                continue;
            }
            if (n < 0 && errno == EINTR) continue;
            if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK) && waitWritable()) continue;
            return -1;  // the peer is gone, or too slow for the response's deadline
        }
        return static_cast<ssize_t>(size);
    }
    void get_remote_ip_and_port(std::string& ip, int& port) const override {
        address(::getpeername, ip, port);
    }
    void get_local_ip_and_port(std::string& ip, int& port) const override {
        address(::getsockname, ip, port);
    }
    socket_t socket() const override { return fd_; }
    size_t written() const { return written_; }

  private:
    // Writable before the deadline, and the peer not gone (POLLERR/POLLHUP:
    // a page that moved the light closed this connection; its passes stop).
    bool waitWritable() const {
        for (;;) {
            const auto left = deadline_ - Clock::now();
            if (left <= Clock::duration::zero()) return false;
            pollfd p{fd_, POLLOUT, 0};
            const int ms = static_cast<int>(
                std::max<int64_t>(1, std::chrono::ceil<std::chrono::milliseconds>(left).count()));
            const int r = ::poll(&p, 1, ms);
            if (r < 0 && errno == EINTR) continue;
            if (r <= 0) return false;
            return (p.revents & (POLLERR | POLLHUP | POLLNVAL)) == 0 && (p.revents & POLLOUT);
        }
    }
    template <typename F>
    void address(F get, std::string& ip, int& port) const {
        sockaddr_storage a{};
        socklen_t len = sizeof(a);
        ip.clear();
        port = 0;
        if (get(fd_, reinterpret_cast<sockaddr*>(&a), &len) != 0) return;
        char text[INET6_ADDRSTRLEN] = {};
        if (a.ss_family == AF_INET) {
            const auto* v4 = reinterpret_cast<const sockaddr_in*>(&a);
            ::inet_ntop(AF_INET, &v4->sin_addr, text, sizeof(text));
            port = ntohs(v4->sin_port);
        } else if (a.ss_family == AF_INET6) {
            const auto* v6 = reinterpret_cast<const sockaddr_in6*>(&a);
            ::inet_ntop(AF_INET6, &v6->sin6_addr, text, sizeof(text));
            port = ntohs(v6->sin6_port);
        }
        ip = text;
    }

    int fd_;
    const std::string& in_;
    size_t end_, pos_ = 0, written_ = 0;
    Clock::time_point deadline_;
};

struct Connection {
    int fd = -1;
    std::string in;  // received, not yet processed
    enum class Phase { Idle, Header, Body, Busy } phase = Phase::Idle;
    Clock::time_point deadline;      // of the phase
    Clock::time_point waitingSince;  // eviction order: the longest-waiting goes first
    size_t scanned = 0;              // bytes of `in` searched for the blank line
    size_t headerEnd = 0;            // 0: not found yet
    size_t contentLength = 0;
    bool closeAfter = false;  // the request said "Connection: close"
    bool upgrade = false;     // "Upgrade: websocket" on the upgrade path (setUpgradeHandler)
    size_t served = 0;
};

// METHOD SP TARGET SP HTTP/1.x: a method of capital letters, a target without
// white space or control characters (other bytes are the router's to refuse).
bool wellFormedRequestLine(const std::string& line) {
    const size_t sp1 = line.find(' ');
    const size_t sp2 = line.rfind(' ');
    if (sp1 == std::string::npos || sp1 == 0 || sp1 > 16 || sp2 <= sp1 + 1) return false;
    for (size_t i = 0; i < sp1; ++i)
        if (line[i] < 'A' || line[i] > 'Z') return false;
    for (size_t i = sp1 + 1; i < sp2; ++i) {
        const auto b = static_cast<unsigned char>(line[i]);
        if (b <= 0x20 || b == 0x7f) return false;
    }
    const std::string version = line.substr(sp2 + 1);
    return version == "HTTP/1.1" || version == "HTTP/1.0";
}

// What the buffered bytes amount to.
struct Verdict {
    enum class Kind { NeedMore, Ready, Refuse } kind = Kind::NeedMore;
    int status = 0;
    std::string message;
};

char lower(char c) {
    return c >= 'A' && c <= 'Z' ? static_cast<char>(c - 'A' + 'a') : c;
}

std::string trim(const std::string& s) {
    size_t b = 0, e = s.size();
    while (b < e && (s[b] == ' ' || s[b] == '\t')) ++b;
    while (e > b && (s[e - 1] == ' ' || s[e - 1] == '\t' || s[e - 1] == '\r')) --e;
    return s.substr(b, e - b);
}

const char* reason(int status) {
    switch (status) {
        case 400:
            return "Bad Request";
        case 403:
            return "Forbidden";
        case 408:
            return "Request Timeout";
        case 413:
            return "Payload Too Large";
        case 431:
            return "Request Header Fields Too Large";
        case 500:
            return "Internal Server Error";
        case 501:
            return "Not Implemented";
        case 503:
            return "Service Unavailable";
        default:
            return "Error";
    }
}

// A whole response in one send, best effort (the connection closes after it).
// `message` is ASCII (the front's own text).
void sendAndForget(int fd, int status, const std::string& message) {
    std::string body = "{\"error\":\"" + message + "\"}";
    const std::string response = fmt::format(
        "HTTP/1.1 {} {}\r\nContent-Type: application/json\r\nContent-Length: "
        "{}\r\nConnection: close\r\n\r\n{}",
        status, reason(status), body.size(), body);
    (void)!::send(fd, response.data(), response.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    // Read what the client has sent meanwhile: a socket closed with unread
    // bytes sends a reset, and a reset may reach the client before it has
    // read this answer.
    char discard[16384];
    for (int i = 0; i < 64 && ::recv(fd, discard, sizeof(discard), MSG_DONTWAIT) > 0; ++i) {
    }
}

}  // namespace

struct GuardedHttpServer::Front {
    GuardedHttpServer& server;
    ConnectionLimits limits;
    int epoll = -1, wake = -1;
    mutable std::mutex mutex;
    std::condition_variable readyChanged;
    std::unordered_map<int, std::unique_ptr<Connection>> connections;
    std::deque<Connection*> ready;
    bool stopping = false;
    FrontCounters counters;
    std::string upgradePath;
    UpgradeHandler upgradeHandler;
    std::thread poller;
    std::vector<std::thread> workers;

    Front(GuardedHttpServer& s, const ConnectionLimits& l) : server(s), limits(l) {
        epoll = ::epoll_create1(EPOLL_CLOEXEC);
        wake = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
        if (epoll < 0 || wake < 0)
            throw std::runtime_error(fmt::format(
                "relume-view: cannot create the connection poller: {}", std::strerror(errno)));
        epoll_event e{};
        e.events = EPOLLIN;
        e.data.fd = wake;
        ::epoll_ctl(epoll, EPOLL_CTL_ADD, wake, &e);
    }
    ~Front() {
        for (auto& [fd, c] : connections) ::close(fd);
        if (wake >= 0) ::close(wake);
        if (epoll >= 0) ::close(epoll);
    }

    void watch(int fd) {
        epoll_event e{};
        e.events = EPOLLIN;
        e.data.fd = fd;
        ::epoll_ctl(epoll, EPOLL_CTL_ADD, fd, &e);
    }

    // Under `mutex`. The connection must not be with a worker.
    void close(Connection& c) {
        const int fd = c.fd;
        ::epoll_ctl(epoll, EPOLL_CTL_DEL, fd, nullptr);
        ::close(fd);
        connections.erase(fd);  // destroys c
        counters.open = connections.size();
    }

    void adopt(int fd) {
        const int flags = ::fcntl(fd, F_GETFL, 0);
        ::fcntl(fd, F_SETFL, flags | O_NONBLOCK);
        const int one = 1;
        ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
        const auto now = Clock::now();
        std::lock_guard<std::mutex> lock(mutex);
        ++counters.accepted;
        if (stopping) {
            ::close(fd);
            return;
        }
        if (connections.size() >= limits.maxConnections) {
            // Full: the connection that has waited longest for a request goes
            // (an idle keep-alive, a client that never sent a byte); a browser
            // reopens its connection, a flood only pushes out its own.
            Connection* oldest = nullptr;
            for (auto& [cfd, c] : connections)
                if (c->phase != Connection::Phase::Busy &&
                    (!oldest || c->waitingSince < oldest->waitingSince))
                    oldest = c.get();
            if (!oldest) {  // every one is being answered
                sendAndForget(fd, 503, "too many connections: try again");
                ::close(fd);
                ++counters.evicted;
                return;
            }
            close(*oldest);
            ++counters.evicted;
        }
        auto c = std::make_unique<Connection>();
        c->fd = fd;
        c->deadline = now + seconds(limits.idleSeconds);
        c->waitingSince = now;
        connections.emplace(fd, std::move(c));
        counters.open = connections.size();
        watch(fd);
    }

    // Looks at what `c` has buffered. Under `mutex`.
    Verdict examine(Connection& c, Clock::time_point now) {
        Verdict v;
        if (c.headerEnd == 0) {
            const size_t from = c.scanned >= 3 ? c.scanned - 3 : 0;
            const size_t at = c.in.find("\r\n\r\n", from);
            if (at == std::string::npos) {
                c.scanned = c.in.size();
                if (c.in.size() > limits.maxHeaderBytes) {
                    v.kind = Verdict::Kind::Refuse;
                    v.status = 431;
                    v.message = fmt::format("request headers over {} bytes", limits.maxHeaderBytes);
                }
                return v;
            }
            c.headerEnd = at + 4;
            if (c.headerEnd > limits.maxHeaderBytes) {
                v.kind = Verdict::Kind::Refuse;
                v.status = 431;
                v.message = fmt::format("request headers over {} bytes", limits.maxHeaderBytes);
                return v;
            }
            const size_t requestLineEnd = c.in.find("\r\n");
            if (!wellFormedRequestLine(c.in.substr(0, requestLineEnd))) {
                // httplib answers 400 but keeps such a connection open.
                v.kind = Verdict::Kind::Refuse;
                v.status = 400;
                v.message = "malformed request line (expected METHOD TARGET HTTP/1.x)";
                return v;
            }
            bool haveLength = false, expectContinue = false, websocket = false;
            // HTTP/1.0: one request per connection (its keep-alive is not offered).
            c.closeAfter = c.in.compare(requestLineEnd - 8, 8, "HTTP/1.0") == 0;
            size_t lineStart = requestLineEnd + 2;
            while (lineStart < c.headerEnd - 2) {
                const size_t lineEnd = c.in.find("\r\n", lineStart);
                const std::string line = c.in.substr(lineStart, lineEnd - lineStart);
                const size_t colon = line.find(':');
                std::string name = colon == std::string::npos ? line : line.substr(0, colon);
                std::transform(name.begin(), name.end(), name.begin(), lower);
                const std::string value =
                    colon == std::string::npos ? "" : trim(line.substr(colon + 1));
                if (name == "content-length") {
                    const bool digits = !value.empty() && value.size() <= 18 &&
                                        std::all_of(value.begin(), value.end(),
                                                    [](char ch) { return ch >= '0' && ch <= '9'; });
                    const size_t length = digits ? std::stoull(value) : 0;
                    if (!digits || (haveLength && length != c.contentLength)) {
                        v.kind = Verdict::Kind::Refuse;
                        v.status = 400;
                        v.message = "Content-Length: expected one decimal length";
                        return v;
                    }
                    haveLength = true;
                    c.contentLength = length;
                } else if (name == "connection") {
                    std::string lowered = value;
                    std::transform(lowered.begin(), lowered.end(), lowered.begin(), lower);
                    c.closeAfter = c.closeAfter || lowered.find("close") != std::string::npos;
                } else if (name == "upgrade") {
                    std::string lowered = value;
                    std::transform(lowered.begin(), lowered.end(), lowered.begin(), lower);
                    websocket = lowered == "websocket";
                } else if (name == "transfer-encoding") {
                    // relume's API takes small JSON bodies: a length up front.
                    v.kind = Verdict::Kind::Refuse;
                    v.status = 501;
                    v.message = "Transfer-Encoding: not supported (send Content-Length)";
                    return v;
                } else if (name == "expect") {
                    std::string lowered = value;
                    std::transform(lowered.begin(), lowered.end(), lowered.begin(), lower);
                    expectContinue = lowered == "100-continue";
                    // Answered here, not by httplib (which would answer after the body).
                    c.in.erase(lineStart, lineEnd + 2 - lineStart);
                    c.headerEnd -= lineEnd + 2 - lineStart;
                    continue;
                }
                lineStart = lineEnd + 2;
            }
            c.upgrade = websocket && upgradeHandler && c.contentLength == 0 &&
                        isUpgradeTarget(c.in.substr(0, requestLineEnd));
            if (c.contentLength > limits.maxBodyBytes) {
                v.kind = Verdict::Kind::Refuse;
                v.status = 413;
                v.message = "request body too large";
                return v;
            }
            c.phase = Connection::Phase::Body;
            c.deadline = now + seconds(limits.bodySeconds);
            if (expectContinue && c.in.size() < c.headerEnd + c.contentLength) {
                static const char kContinue[] = "HTTP/1.1 100 Continue\r\n\r\n";
                (void)!::send(c.fd, kContinue, sizeof(kContinue) - 1, MSG_NOSIGNAL | MSG_DONTWAIT);
            }
        }
        if (c.in.size() >= c.headerEnd + c.contentLength) v.kind = Verdict::Kind::Ready;
        return v;
    }

    // Under `mutex`: acts on a verdict; true when the connection went to a worker.
    void act(Connection& c, const Verdict& v) {
        if (v.kind == Verdict::Kind::Ready && c.upgrade) {
            handOver(c);
        } else if (v.kind == Verdict::Kind::Ready) {
            c.phase = Connection::Phase::Busy;
            ::epoll_ctl(epoll, EPOLL_CTL_DEL, c.fd, nullptr);
            ready.push_back(&c);
            ++counters.requests;
            readyChanged.notify_one();
        } else if (v.kind == Verdict::Kind::Refuse) {
            sendAndForget(c.fd, v.status, v.message);
            ++counters.closedOversize;
            close(c);
        }
    }

    // "GET <upgradePath>[?query] HTTP/1.1".
    bool isUpgradeTarget(const std::string& requestLine) const {
        const std::string prefix = "GET " + upgradePath;
        if (requestLine.compare(0, prefix.size(), prefix) != 0) return false;
        const char next = requestLine.size() > prefix.size() ? requestLine[prefix.size()] : '\0';
        return next == ' ' || next == '?';
    }

    // Under `mutex`: the socket and its request go to the upgrade handler
    // (which owns the descriptor from then on), or are refused and closed.
    void handOver(Connection& c) {
        const int fd = c.fd;
        const std::string request = c.in.substr(0, c.headerEnd);
        ::epoll_ctl(epoll, EPOLL_CTL_DEL, fd, nullptr);
        connections.erase(fd);  // destroys c; the descriptor stays open
        counters.open = connections.size();
        std::string message;
        int status = 500;
        try {
            status = upgradeHandler(fd, request, message);
        } catch (const std::exception& e) {
            message = e.what();
        }
        if (status == 0) {
            ++counters.upgraded;
            return;
        }
        sendAndForget(fd, status, message);
        ::close(fd);
        ++counters.closedOversize;
    }

    void pollLoop() {
        std::vector<epoll_event> events(256);
        std::vector<char> buffer(64 * 1024);
        auto lastScan = Clock::now();
        for (;;) {
            const int n = ::epoll_wait(epoll, events.data(), static_cast<int>(events.size()), 100);
            const auto now = Clock::now();
            std::lock_guard<std::mutex> lock(mutex);
            if (stopping) return;
            for (int i = 0; i < n; ++i) {
                const int fd = events[static_cast<size_t>(i)].data.fd;
                if (fd == wake) continue;
                auto it = connections.find(fd);
                if (it == connections.end() || it->second->phase == Connection::Phase::Busy)
                    continue;
                Connection& c = *it->second;
                // One read per event: a fast sender cannot hold the poller.
                const ssize_t got = ::recv(fd, buffer.data(), buffer.size(), 0);
                if (got == 0 ||
                    (got < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) {
                    close(c);  // the peer closed, or the connection broke
                    continue;
                }
                if (got < 0) continue;
                if (c.phase == Connection::Phase::Idle) {
                    c.phase = Connection::Phase::Header;
                    c.deadline = now + seconds(limits.headerSeconds);
                }
                c.in.append(buffer.data(), static_cast<size_t>(got));
                act(c, examine(c, now));
            }
            if (now - lastScan >= std::chrono::milliseconds(100)) {
                lastScan = now;
                std::vector<Connection*> late;
                for (auto& [fd, c] : connections)
                    if (c->phase != Connection::Phase::Busy && c->deadline <= now)
                        late.push_back(c.get());
                for (Connection* c : late) {
                    if (c->phase == Connection::Phase::Idle) {
                        ++counters.closedIdle;
                    } else {
                        sendAndForget(c->fd, 408,
                                      c->phase == Connection::Phase::Header
                                          ? "the request's headers did not arrive in time"
                                          : "the request's body did not arrive in time");
                        ++counters.closedSlow;
                    }
                    close(*c);
                }
            }
        }
    }

    void workerLoop() {
        for (;;) {
            Connection* c = nullptr;
            {
                std::unique_lock<std::mutex> lock(mutex);
                readyChanged.wait(lock, [&] { return stopping || !ready.empty(); });
                if (ready.empty()) return;  // stopping
                c = ready.front();
                ready.pop_front();
            }
            serve(*c);
        }
    }

    // A connection handed over with one whole request buffered: answers it,
    // and any further requests already buffered behind it, then gives the
    // connection back to the poller (or closes it).
    void serve(Connection& c) {
        for (;;) {
            const size_t end = c.headerEnd + c.contentLength;
            bool closeConnection = c.closeAfter || c.served + 1 >= limits.maxRequestsPerConnection;
            {
                std::lock_guard<std::mutex> lock(mutex);
                closeConnection = closeConnection || stopping;
            }
            BufferedStream stream(c.fd, c.in, end, Clock::now() + seconds(limits.writeSeconds));
            bool closed = false, ok = false;
            try {
                ok = server.processBuffered(stream, closeConnection, closed);
            } catch (const std::exception& e) {
                ok = false;
                fail(c, stream, e.what());
            } catch (...) {
                ok = false;
                fail(c, stream, "unknown exception");
            }
            ++c.served;
            // The request's extent is the front's to know: whatever httplib
            // left unread of it (a refused request's body) is dropped.
            c.in.erase(0, end);
            c.scanned = 0;
            c.headerEnd = 0;
            c.contentLength = 0;
            const auto now = Clock::now();
            std::lock_guard<std::mutex> lock(mutex);
            if (!ok || closed || closeConnection || stopping) {
                close(c);
                return;
            }
            c.waitingSince = now;
            if (c.in.empty()) {
                c.phase = Connection::Phase::Idle;
                c.deadline = now + seconds(limits.idleSeconds);
                watch(c.fd);
                return;
            }
            c.phase = Connection::Phase::Header;  // pipelined: the next one is here already
            c.deadline = now + seconds(limits.headerSeconds);
            const Verdict v = examine(c, now);
            if (v.kind == Verdict::Kind::Ready) {
                ++counters.requests;
                c.phase = Connection::Phase::Busy;
                continue;
            }
            if (v.kind == Verdict::Kind::Refuse) {
                act(c, v);
                return;
            }
            watch(c.fd);
            return;
        }
    }

    // The last resort: an exception escaped httplib's own handlers (the error
    // or exception handler threw). Logged; a 500 when nothing was sent yet.
    void fail(Connection& c, const BufferedStream& stream, const char* what) {
        {
            std::lock_guard<std::mutex> lock(mutex);
            ++counters.handlerFailures;
        }
        log::warn(fmt::format("relume-view: a request failed past its handlers: {}",
                              printableText(what)));
        if (stream.written() == 0) sendAndForget(c.fd, 500, "internal error (logged)");
    }

    // Bytes of an exception's text that a terminal shows as they are; others as \xNN.
    static std::string printableText(const char* text) {
        std::string out;
        for (const char* p = text; *p; ++p) {
            const auto b = static_cast<unsigned char>(*p);
            if (b >= 0x20 && b < 0x7f)
                out.push_back(*p);
            else
                out += fmt::format("\\x{:02x}", b);
        }
        return out;
    }

    void start() {
        poller = std::thread([this] { pollLoop(); });
        for (int i = 0; i < std::max(1, limits.workers); ++i)
            workers.emplace_back([this] { workerLoop(); });
    }

    void stop() {
        {
            std::lock_guard<std::mutex> lock(mutex);
            stopping = true;
            // Connections being answered: their writes fail at once.
            for (auto& [fd, c] : connections)
                if (c->phase == Connection::Phase::Busy) ::shutdown(fd, SHUT_RDWR);
        }
        const uint64_t one = 1;
        (void)!::write(wake, &one, sizeof(one));
        readyChanged.notify_all();
        if (poller.joinable()) poller.join();
        for (std::thread& w : workers)
            if (w.joinable()) w.join();
        workers.clear();
        std::lock_guard<std::mutex> lock(mutex);
        for (auto& [fd, c] : connections) ::close(fd);
        connections.clear();
        ready.clear();
        counters.open = 0;
    }
};

GuardedHttpServer::GuardedHttpServer(const ConnectionLimits& limits)
    : front_(std::make_unique<Front>(*this, limits)) {
    new_task_queue = [] { return new InlineQueue; };
    set_payload_max_length(limits.maxBodyBytes);
}

GuardedHttpServer::~GuardedHttpServer() = default;

bool GuardedHttpServer::serve() {
    front_->start();
    const bool ok = listen_after_bind();
    front_->stop();
    return ok;
}

void GuardedHttpServer::widenBacklog() {
    // listen() again on a listening socket sets its backlog (Linux).
    if (svr_sock_ != INVALID_SOCKET) ::listen(svr_sock_, SOMAXCONN);
}

void GuardedHttpServer::setUpgradeHandler(std::string path, UpgradeHandler handler) {
    std::lock_guard<std::mutex> lock(front_->mutex);
    front_->upgradePath = std::move(path);
    front_->upgradeHandler = std::move(handler);
}

FrontCounters GuardedHttpServer::counters() const {
    std::lock_guard<std::mutex> lock(front_->mutex);
    return front_->counters;
}

bool GuardedHttpServer::process_and_close_socket(socket_t sock) {
    front_->adopt(sock);
    return true;
}

bool GuardedHttpServer::processBuffered(httplib::Stream& stream, bool closeConnection,
                                        bool& connectionClosed) {
    return process_request(stream, closeConnection, connectionClosed, nullptr);
}

}  // namespace relume
