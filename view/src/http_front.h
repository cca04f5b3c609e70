// relume-view's connection front: an httplib::Server whose connections are
// read by one epoll thread under deadlines and handed to a worker only once a
// whole request has arrived.
//
// cpp-httplib serves each connection on one pool thread from accept to close:
// 8 clients that send nothing (or one header byte every few seconds) hold all
// 8 workers, and every other request waits behind them. Here the accept loop
// (httplib's) hands each socket to the front at once; the front buffers the
// request's bytes without a thread per connection, enforces
//   - an idle deadline (no byte of the next request),
//   - a header deadline (first byte to the blank line) and a header size cap,
//   - a body deadline and the body size cap (413),
//   - a cap on open connections (beyond it the longest-waiting one is closed),
// and only then lets a worker run httplib's request processing over the
// buffered bytes (routing, handlers, the response written to the socket under
// a whole-response deadline). A client that sends nothing costs a file
// descriptor, never a worker.
#pragma once
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include <httplib.h>

namespace relume {

struct ConnectionLimits {
    double idleSeconds = 5.0;     // no byte of a request for this long: closed
    double headerSeconds = 10.0;  // first byte → end of the headers
    double bodySeconds = 30.0;    // end of the headers → end of the body
    double writeSeconds = 60.0;   // one whole response (a slow reader is dropped)
    size_t maxHeaderBytes = 16 * 1024;
    size_t maxBodyBytes = 1 << 20;  // larger bodies: 413
    size_t maxConnections = 512;    // open at once; beyond: the longest-waiting closed
    size_t maxRequestsPerConnection = 1000;
    int workers = 8;  // requests processed at once
};

// What the front has done since it started (for tests and the log).
struct FrontCounters {
    uint64_t accepted = 0;
    uint64_t requests = 0;         // handed to a worker
    uint64_t closedIdle = 0;       // idle deadline
    uint64_t closedSlow = 0;       // header or body deadline (408)
    uint64_t closedOversize = 0;   // 413 / 431
    uint64_t evicted = 0;          // closed to stay within maxConnections
    uint64_t handlerFailures = 0;  // an exception escaped httplib's processing (500)
    uint64_t upgraded = 0;         // handed to the upgrade handler (WebSocket)
    size_t open = 0;               // connections open now
};

class GuardedHttpServer : public httplib::Server {
  public:
    explicit GuardedHttpServer(const ConnectionLimits& limits);
    ~GuardedHttpServer() override;
    GuardedHttpServer(const GuardedHttpServer&) = delete;
    GuardedHttpServer& operator=(const GuardedHttpServer&) = delete;

    // After bind_to_port / bind_to_any_port: httplib listens with a backlog
    // of 5, so a burst of connections beyond it waits for the kernel's 1 s
    // SYN-ACK retry (or is refused) before the front ever sees it.
    void widenBacklog();
    // Serves until stop(): starts the front's threads, runs httplib's accept
    // loop (bind first), then closes every connection and joins the threads.
    bool serve();
    // Thread-safe.
    FrontCounters counters() const;

    // A GET of `path` (exactly, or with a query) carrying "Upgrade: websocket"
    // and no body: once its headers have arrived under the front's deadlines
    // and size caps, the socket (non-blocking) and the request's bytes go to
    // `handler` on the front's poller thread, and the front no longer owns
    // the descriptor. The handler returns 0 when it took the socket, else the
    // HTTP status (4xx/5xx) and, in `message`, the one-line reason the front
    // answers with before it closes the socket. Set before serve().
    using UpgradeHandler =
        std::function<int(int fd, const std::string& request, std::string& message)>;
    void setUpgradeHandler(std::string path, UpgradeHandler handler);

  private:
    // Called by httplib's accept loop (through an inline task queue) for
    // every accepted socket: hands it to the front and returns at once.
    bool process_and_close_socket(socket_t sock) override;

    struct Front;
    friend struct Front;
    // httplib's request processing over one buffered request (a worker).
    bool processBuffered(httplib::Stream& stream, bool closeConnection, bool& connectionClosed);

    std::unique_ptr<Front> front_;
};

}  // namespace relume
