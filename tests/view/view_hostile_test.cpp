// relume-view under hostile clients, over raw loopback sockets: no request
// ends the server (every byte 0x80–0xFF in every part of every endpoint's
// request is answered with valid JSON), and clients that send nothing or
// dribble their headers neither hold its workers nor keep a well-behaved
// client from its frames.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "box_cache.h"
#include "relume/core/file.h"
#include "relume/view/view.h"
#include "test_support.h"
#include "view_fixture.h"

using namespace relume;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

namespace {

int connectTo(int port) {
    const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd < 0) return -1;
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) != 0) {
        ::close(fd);
        return -1;
    }
    return fd;
}

struct RawResponse {
    int status = 0;  // 0: no response
    std::string body;
};

// Sends `request` on a new connection and reads until the server closes it
// (the request says "Connection: close"), for at most 60 s.
RawResponse sendAndRead(int port, const std::string& request) {
    RawResponse r;
    const int fd = connectTo(port);
    if (fd < 0) return r;
    size_t sent = 0;
    while (sent < request.size()) {
        const ssize_t n = ::send(fd, request.data() + sent, request.size() - sent, MSG_NOSIGNAL);
        if (n <= 0) break;
        sent += static_cast<size_t>(n);
    }
    std::string in;
    char buffer[65536];
    const auto deadline = Clock::now() + std::chrono::seconds(60);
    while (Clock::now() < deadline) {
        pollfd p{fd, POLLIN, 0};
        if (::poll(&p, 1, 1000) <= 0) continue;
        const ssize_t n = ::recv(fd, buffer, sizeof(buffer), 0);
        if (n <= 0) break;
        in.append(buffer, static_cast<size_t>(n));
    }
    ::close(fd);
    if (in.rfind("HTTP/1.1 ", 0) != 0 || in.size() < 12) return r;
    r.status = std::atoi(in.c_str() + 9);
    const size_t end = in.find("\r\n\r\n");
    if (end != std::string::npos) r.body = in.substr(end + 4);
    return r;
}

std::string request(const std::string& method, const std::string& target,
                    const std::string& body = "") {
    std::string r = method + " " + target + " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n";
    if (!body.empty() || method == "POST")
        r += fmt::format("Content-Type: application/json\r\nContent-Length: {}\r\n", body.size());
    return r + "\r\n" + body;
}

// Whether the server has closed `fd` (EOF or reset), without blocking.
bool closedByServer(int fd) {
    char c;
    const ssize_t n = ::recv(fd, &c, 1, MSG_DONTWAIT);
    if (n == 0) return true;
    if (n > 0) {  // a 408 arrived: read on to the close
        char rest[4096];
        for (int i = 0; i < 100; ++i) {
            pollfd p{fd, POLLIN, 0};
            if (::poll(&p, 1, 50) > 0 && ::recv(fd, rest, sizeof(rest), 0) <= 0) return true;
        }
        return false;
    }
    return errno != EAGAIN && errno != EWOULDBLOCK;
}

const char* const kFrameBody = R"({"lights": [{"pos": [0.8, 1.6, 0.9], "intensity": 2}]})";

class ViewHostile : public test::ViewFixture {
  protected:
    void start(ViewOptions options = {}) {
        if (options.exportDir.empty()) options.exportDir = exportDir();
        startServer(options);
    }
    // One frame on a fresh connection: its latency in seconds, or -1 without a PNG.
    double frameSeconds() const {
        const auto t = Clock::now();
        const RawResponse r = sendAndRead(port_, request("POST", "/api/frame", kFrameBody));
        if (r.status != 200 || r.body.size() < 8 || r.body.compare(1, 3, "PNG") != 0) return -1;
        return std::chrono::duration<double>(Clock::now() - t).count();
    }
};

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

}  // namespace

// type_error.316 once ended the server: the error text quoted the bad byte
// and was dumped as JSON inside the error handler.
TEST_F(ViewHostile, EveryNonAsciiByteInEveryPartOfEveryRequestIsAnswered) {
    start();
    const std::vector<std::string> posts = {"/api/frame", "/api/passes", "/api/pick", "/api/export",
                                            "/api/grow"};
    int answered = 0, total = 0;
    for (int b = 0x80; b <= 0xff; ++b) {
        const std::string raw(1, static_cast<char>(b));
        const std::string escaped = fmt::format("%{:02X}", b);
        std::vector<std::string> requests = {
            request("GET", "/" + raw),
            request("GET", "/" + escaped),
            request("GET", "/api/info" + raw),
            request("GET", "/api/info" + escaped),
            request("GET", "/api/info?q=" + raw),
            request("GET", "/api/info?q=" + escaped),
            request("GET", "/view" + escaped + ".js"),
            request("GET" + raw, "/api/info"),
        };
        for (const std::string& path : posts) {
            requests.push_back(request("POST", path + raw, kFrameBody));
            requests.push_back(request("POST", path + "?" + escaped, kFrameBody));
            // In a string, in a field name, outside any string, the whole body.
            requests.push_back(
                request("POST", path,
                        R"({"lights": [{"pos": [0.8, 1.6, 0.9]}], "session": "s)" + raw + "\"}"));
            requests.push_back(request("POST", path, R"({"x": 1, "y": ")" + raw + "\"}"));
            requests.push_back(request("POST", path, "{\"" + raw + "\": 1}"));
            requests.push_back(request("POST", path, R"({"lights": )" + raw + "}"));
            requests.push_back(request("POST", path, raw));
        }
        for (const std::string& r : requests) {
            ++total;
            const RawResponse res = sendAndRead(port_, r);
            ASSERT_NE(res.status, 0)
                << "no answer to byte " << b << ": "
                << json(r.substr(0, 60)).dump(-1, ' ', true, json::error_handler_t::replace);
            // Whatever the status, an error's body is JSON, hence valid UTF-8.
            if (res.status >= 400) {
                const json error = json::parse(res.body, nullptr, false);
                ASSERT_TRUE(error.is_object() && error.contains("error"))
                    << "byte " << b << ": " << res.status << " "
                    << json(res.body).dump(-1, ' ', true, json::error_handler_t::replace);
            }
            ++answered;
        }
    }
    EXPECT_EQ(answered, total);
    std::printf("[ relume ] %d requests with a byte 0x80-0xFF answered\n", total);
    EXPECT_GT(frameSeconds(), 0.0) << "the server no longer serves frames";
}

// 64 clients dribbling their headers and idle sockets beyond the connection
// cap, while a well-behaved client asks for frames on fresh connections.
// Starvation showed as seconds per frame (every worker held until a read
// timeout); the bound below is 2× the median latency without them, plus
// 20 ms for scheduling noise on a loaded 2-core machine.
TEST_F(ViewHostile, SlowAndIdleClientsDoNotStarveAWellBehavedOne) {
    const rlim_t limit = static_cast<rlim_t>(raiseDescriptorLimit(16384));
    // Each connection costs this process two descriptors (client and server).
    const int idle = static_cast<int>(std::min<rlim_t>(1000, (limit - 300) / 2 - 64));
    ASSERT_GE(idle, 200) << "RLIMIT_NOFILE " << limit << " is too small for this test";
    if (idle < 1000)
        std::printf("[ relume ] %d idle sockets (RLIMIT_NOFILE %lu)\n", idle,
                    static_cast<unsigned long>(limit));
    ViewOptions o;
    o.maxConnections = 512;
    o.headerSeconds = 120;  // the slow clients stay for the whole test; see the next test
    o.idleSeconds = 120;
    start(o);

    // Up to 3 rounds of (frames alone, frames under siege): the latency bound
    // must hold in one. Starvation fails every round (seconds, not ms); a
    // round that another test's load happened to slow is measured again.
    bool withinBound = false;
    for (int round = 0; round < 3 && !withinBound; ++round) {
        std::vector<double> alone;
        for (int i = 0; i < 9; ++i) {
            const double s = frameSeconds();
            ASSERT_GT(s, 0.0);
            alone.push_back(s);
        }
        // The idle ones first: at the cap, the longest-waiting go, so the
        // slow ones opened after them are still there while frames are asked for.
        std::vector<int> idleSockets, slowSockets;
        for (int i = 0; i < idle; ++i) {
            const int fd = connectTo(port_);
            ASSERT_GE(fd, 0) << "connection " << i;
            idleSockets.push_back(fd);
        }
        for (int i = 0; i < 64; ++i) {
            const int fd = connectTo(port_);
            ASSERT_GE(fd, 0);
            const std::string head = "POST /api/frame HTTP/1.1\r\nHost: x\r\n";
            ASSERT_EQ(::send(fd, head.data(), head.size(), MSG_NOSIGNAL),
                      static_cast<ssize_t>(head.size()));
            slowSockets.push_back(fd);
        }
        std::atomic<bool> done{false};
        std::thread dribble([&] {
            while (!done) {
                for (int fd : slowSockets) (void)!::send(fd, "X", 1, MSG_NOSIGNAL | MSG_DONTWAIT);
                std::this_thread::sleep_for(std::chrono::milliseconds(200));
            }
        });
        std::vector<double> besieged;
        for (int i = 0; i < 9; ++i) {
            const double s = frameSeconds();
            EXPECT_GT(s, 0.0) << "frame " << i << " under siege got no PNG";
            besieged.push_back(s);
        }
        done = true;
        dribble.join();

        int slowOpen = 0, idleClosed = 0;
        for (int fd : slowSockets) slowOpen += closedByServer(fd) ? 0 : 1;
        for (int fd : idleSockets) idleClosed += closedByServer(fd) ? 1 : 0;
        for (int fd : slowSockets) ::close(fd);
        for (int fd : idleSockets) ::close(fd);

        const double a = median(alone), b = median(besieged);
        std::printf(
            "[ relume ] round %d: frame latency median %.1f ms alone, %.1f ms beside %d idle and "
            "64 slow clients; %d idle closed at the cap, %d slow still open\n",
            round + 1, 1e3 * a, 1e3 * b, idle, idleClosed, slowOpen);
        withinBound = b <= 2.0 * a + 0.020;
        // The siege was real: the slow clients held their connections
        // throughout, and the cap closed idle ones rather than refusing frames.
        EXPECT_EQ(slowOpen, 64);
        if (idle + 64 > 512) {
            EXPECT_GE(idleClosed, idle + 64 - 512);
        }
    }
    EXPECT_TRUE(withinBound) << "in 3 rounds, frames beside slow and idle clients never came "
                                "within 2x (+20 ms) of their latency alone";
    EXPECT_GT(frameSeconds(), 0.0);
}

// The deadlines themselves: a client that sends nothing is closed after
// idleSeconds, one dribbling its headers gets 408 after headerSeconds.
TEST_F(ViewHostile, IdleAndSlowClientsAreClosedAtTheirDeadlines) {
    ViewOptions o;
    o.idleSeconds = 0.5;
    o.headerSeconds = 0.5;
    start(o);
    const int idleFd = connectTo(port_);
    const int slowFd = connectTo(port_);
    ASSERT_GE(idleFd, 0);
    ASSERT_GE(slowFd, 0);
    ASSERT_EQ(::send(slowFd, "GET / HTTP/1.1\r\n", 16, MSG_NOSIGNAL), 16);
    std::string answer;
    bool idleClosed = false, slowClosed = false;
    // Generous: closed at 0.5 s (the poller looks every 0.1 s); 30 s means never.
    const auto deadline = Clock::now() + std::chrono::seconds(30);
    while (Clock::now() < deadline && !(idleClosed && slowClosed)) {
        (void)!::send(slowFd, "X", 1, MSG_NOSIGNAL | MSG_DONTWAIT);
        idleClosed = idleClosed || closedByServer(idleFd);
        char buffer[4096];
        const ssize_t n = slowClosed ? -1 : ::recv(slowFd, buffer, sizeof(buffer), MSG_DONTWAIT);
        if (n > 0) answer.append(buffer, static_cast<size_t>(n));
        if (n == 0) slowClosed = true;
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ::close(idleFd);
    ::close(slowFd);
    EXPECT_TRUE(idleClosed);
    EXPECT_TRUE(slowClosed);
    EXPECT_EQ(answer.rfind("HTTP/1.1 408", 0), 0u) << answer;
    EXPECT_NE(answer.find("did not arrive in time"), std::string::npos) << answer;
    EXPECT_GT(frameSeconds(), 0.0);
}

// Requests beyond the limits the front enforces before any handler runs.
TEST_F(ViewHostile, OversizedAndChunkedRequestsAreRefusedBeforeTheyAreRead) {
    ViewOptions o;
    o.maxBodyBytes = 4096;
    start(o);
    struct Case {
        std::string request;
        int status;
        std::string message;
    };
    const std::vector<Case> cases = {
        {"GET / HTTP/1.1\r\nHost: x\r\nX-Pad: " + std::string(20000, 'a') + "\r\n\r\n", 431,
         "headers over"},
        {"POST /api/frame HTTP/1.1\r\nHost: x\r\nContent-Length: 999999999\r\n\r\n", 413,
         "too large"},
        {"POST /api/frame HTTP/1.1\r\nHost: x\r\nContent-Length: 12x\r\n\r\n", 400,
         "Content-Length"},
        {"POST /api/frame HTTP/1.1\r\nHost: x\r\nContent-Length: 2\r\nContent-Length: 3\r\n\r\n{}",
         400, "Content-Length"},
        {"POST /api/frame HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n0\r\n\r\n", 501,
         "Transfer-Encoding"},
    };
    for (const Case& c : cases) {
        const RawResponse r = sendAndRead(port_, c.request);
        EXPECT_EQ(r.status, c.status) << c.request.substr(0, 60);
        const json error = json::parse(r.body, nullptr, false);
        ASSERT_TRUE(error.is_object() && error.contains("error")) << r.body;
        EXPECT_NE(error["error"].get<std::string>().find(c.message), std::string::npos) << r.body;
    }
    // Expect: 100-continue is answered by the front before the body is sent.
    const int fd = connectTo(port_);
    ASSERT_GE(fd, 0);
    const std::string body = kFrameBody;
    const std::string head = fmt::format(
        "POST /api/frame HTTP/1.1\r\nHost: x\r\nConnection: close\r\nExpect: 100-continue\r\n"
        "Content-Length: {}\r\n\r\n",
        body.size());
    ASSERT_EQ(::send(fd, head.data(), head.size(), MSG_NOSIGNAL),
              static_cast<ssize_t>(head.size()));
    char buffer[256];
    pollfd p{fd, POLLIN, 0};
    ASSERT_GT(::poll(&p, 1, 30000), 0);
    const ssize_t n = ::recv(fd, buffer, sizeof(buffer), 0);
    ASSERT_GT(n, 0);
    EXPECT_EQ(std::string(buffer, static_cast<size_t>(n)).rfind("HTTP/1.1 100", 0), 0u);
    ::send(fd, body.data(), body.size(), MSG_NOSIGNAL);
    std::string in;
    for (;;) {
        pollfd q{fd, POLLIN, 0};
        if (::poll(&q, 1, 30000) <= 0) break;
        char more[65536];
        const ssize_t m = ::recv(fd, more, sizeof(more), 0);
        if (m <= 0) break;
        in.append(more, static_cast<size_t>(m));
    }
    ::close(fd);
    EXPECT_EQ(in.rfind("HTTP/1.1 200", 0), 0u) << in.substr(0, 200);
}

namespace {
std::string slurp(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
}
}  // namespace

// Someone who can write into the export directory plants links at the names
// an export will use; and a restarted server once began again at view_0001.
TEST_F(ViewHostile, ExportNeverFollowsALinkNorReplacesAnEarlierSessionsFile) {
    namespace fs = std::filesystem;
    const std::string exports = dir_->file("hostile-exports");
    fs::create_directories(exports);
    const std::string victim = dir_->file("victim.txt");
    std::ofstream(victim) << "precious";
    std::ofstream(exports + "/view_0001.exr") << "an earlier session's export";
    fs::create_symlink(victim, exports + "/x.exr");
    fs::create_symlink(victim, exports + "/x.exr.tmp");
    for (uint64_t ahead = 0; ahead < 4; ++ahead) {
        fs::create_symlink(victim, detail::nextTemporaryPath(exports + "/x.exr", ahead));
        fs::create_symlink(victim, detail::nextTemporaryPath(exports + "/view_export.exr", ahead));
    }
    ViewOptions o;
    o.exportDir = exports;
    start(o);
    const RawResponse first = sendAndRead(port_, request("POST", "/api/export", kFrameBody));
    ASSERT_EQ(first.status, 200) << first.body;
    const std::string firstFile = json::parse(first.body)["file"];
    EXPECT_EQ(firstFile, "view_0002.exr");
    const std::string named = R"({"lights": [{"pos": [0.8, 1.6, 0.9]}], "name": "x"})";
    const RawResponse second = sendAndRead(port_, request("POST", "/api/export", named));
    ASSERT_EQ(second.status, 200) << second.body;
    EXPECT_EQ(slurp(victim), "precious");
    EXPECT_EQ(slurp(exports + "/view_0001.exr"), "an earlier session's export");
    EXPECT_FALSE(fs::is_symlink(exports + "/x.exr"));
    EXPECT_TRUE(fs::is_regular_file(exports + "/x.exr"));
    EXPECT_GT(fs::file_size(exports + "/x.exr"), 1000u);
    EXPECT_GT(fs::file_size(exports + "/" + firstFile), 1000u);
    // Every link planted is still a link (none was opened), and no temporary is left.
    for (const auto& e : fs::directory_iterator(exports)) {
        const std::string name = e.path().filename().string();
        if (name.size() > 4 && name.compare(name.size() - 4, 4, ".tmp") == 0) {
            EXPECT_TRUE(e.is_symlink()) << name;
        }
    }
}
