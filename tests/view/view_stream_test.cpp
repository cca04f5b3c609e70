// relume-view's frame stream (GET /api/stream, a WebSocket) over loopback:
// the handshake on the HTTP port, frames pushed (JPEG while moving, the still
// frame's passes ending in a lossless PNG equal to POST /api/frame's), bad
// and oversized messages closed with a reason while the server goes on, the
// newest state winning over older ones, and a client that never reads
// holding up no one else.
#include <chrono>
#include <cmath>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <sys/socket.h>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <nlohmann/json.hpp>

#include "view_fixture.h"

using namespace relume;
using nlohmann::json;
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;

namespace {

struct Received {
    json meta;
    std::string image;
};

// A page's socket, synchronous: the test reads when it wants to.
class StreamClient {
  public:
    // Connects and upgrades; `origin` empty: no Origin header (not a browser).
    // `receiveBuffer` > 0: the socket's receive buffer, set before connecting.
    explicit StreamClient(int port, const std::string& origin = "", int receiveBuffer = 0)
        : ws_(ioc_) {
        tcp::socket& s = beast::get_lowest_layer(ws_);
        s.open(tcp::v4());
        if (receiveBuffer > 0)
            ::setsockopt(s.native_handle(), SOL_SOCKET, SO_RCVBUF, &receiveBuffer,
                         sizeof(receiveBuffer));
        s.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), static_cast<uint16_t>(port)));
        host_ = fmt::format("127.0.0.1:{}", port);
        ws_.set_option(websocket::stream_base::decorator([origin](websocket::request_type& req) {
            if (!origin.empty()) req.set(beast::http::field::origin, origin);
        }));
        ws_.handshake(response_, host_, "/api/stream", ec_);
    }
    beast::error_code handshakeError() const { return ec_; }
    const websocket::response_type& response() const { return response_; }

    void sendText(const std::string& text) {
        ws_.text(true);
        ws_.write(asio::buffer(text));
    }
    void sendBinary(const std::string& bytes) {
        ws_.binary(true);
        ws_.write(asio::buffer(bytes));
    }
    // The next frame, or nothing when the socket closed (closeReason() says why).
    std::optional<Received> next() {
        beast::flat_buffer buffer;
        beast::error_code ec;
        ws_.read(buffer, ec);
        if (ec) return std::nullopt;
        const std::string bytes = beast::buffers_to_string(buffer.data());
        EXPECT_FALSE(ws_.got_text());
        EXPECT_GE(bytes.size(), 4u);
        size_t n = 0;
        for (int i = 0; i < 4; ++i) n |= size_t{static_cast<unsigned char>(bytes[i])} << (8 * i);
        Received r;
        r.meta = json::parse(bytes.substr(4, n));
        r.image = bytes.substr(4 + n);
        return r;
    }
    // Frames until the final one of state `seq` (nothing when the socket closes first).
    std::vector<Received> untilFinal(uint64_t seq) {
        std::vector<Received> out;
        for (;;) {
            std::optional<Received> r = next();
            if (!r) return out;
            out.push_back(*r);
            if (r->meta["seq"] == seq && r->meta["final"] == true) return out;
        }
    }
    websocket::close_reason closeReason() const { return ws_.reason(); }

  private:
    asio::io_context ioc_;
    websocket::stream<tcp::socket> ws_;
    websocket::response_type response_;
    beast::error_code ec_;
    std::string host_;
};

std::string state(uint64_t seq, double x, bool still = false) {
    return json{{"seq", seq},
                {"still", still},
                {"lights", json::array({{{"pos", {x, 1.6, 0.9}}, {"intensity", 2}}})}}
        .dump();
}

bool isJpeg(const std::string& b) {
    return b.size() > 3 && static_cast<unsigned char>(b[0]) == 0xff &&
           static_cast<unsigned char>(b[1]) == 0xd8;
}
bool isPng(const std::string& b) {
    return b.size() > 8 && b.compare(0, 8, "\x89PNG\r\n\x1a\n") == 0;
}

class ViewStream : public test::ViewFixture {
  protected:
    void SetUp() override { startServer(ViewOptions{}); }
};

TEST_F(ViewStream, FramesArriveJpegWhileMovingAndTheFinalIsThePng) {
    StreamClient c(port_);
    ASSERT_FALSE(c.handshakeError()) << c.handshakeError().message();
    EXPECT_EQ(c.response().result_int(), 101);
    c.sendText(state(7, 0.8));
    const std::vector<Received> frames = c.untilFinal(7);
    ASSERT_GE(frames.size(), 2u);
    EXPECT_EQ(frames.front().meta["kind"], "moving");
    EXPECT_EQ(frames.front().meta["format"], "jpeg");
    EXPECT_EQ(frames.front().meta["pass"], 0);
    EXPECT_EQ(frames.front().meta["final"], false);
    EXPECT_TRUE(isJpeg(frames.front().image));
    EXPECT_EQ(frames.front().meta["width"], 40);
    const Received& last = frames.back();
    EXPECT_EQ(last.meta["format"], "png");
    EXPECT_TRUE(isPng(last.image));
    EXPECT_EQ(last.meta["coverage"].size(), 1u);
    // The still frame is POST /api/frame's, byte for byte (the same render, the same PNG).
    httplib::Client http("127.0.0.1", port_);
    const json body = {{"lights", json::array({{{"pos", {0.8, 1.6, 0.9}}, {"intensity", 2}}})}};
    const auto res = http.Post("/api/frame", body.dump(), "application/json");
    ASSERT_TRUE(res);
    ASSERT_EQ(res->status, 200);
    EXPECT_EQ(res->body, last.image);
}

TEST_F(ViewStream, APlainGetIsToldToUpgrade) {
    httplib::Client http("127.0.0.1", port_);
    const auto res = http.Get("/api/stream");
    ASSERT_TRUE(res);
    EXPECT_EQ(res->status, 426);
    EXPECT_NE(res->body.find("WebSocket"), std::string::npos);
}

TEST_F(ViewStream, AnotherSitesPageIsRefused) {
    StreamClient c(port_, "http://attacker.example");
    EXPECT_EQ(c.handshakeError(), websocket::error::upgrade_declined);
    // The answer, as a plain HTTP client sees it.
    httplib::Client http("127.0.0.1", port_);
    const httplib::Headers upgrade = {{"Upgrade", "websocket"},
                                      {"Connection", "Upgrade"},
                                      {"Sec-WebSocket-Key", "dGhlIHNhbXBsZSBub25jZQ=="},
                                      {"Sec-WebSocket-Version", "13"},
                                      {"Origin", "http://attacker.example"}};
    const auto res = http.Get("/api/stream", upgrade);
    ASSERT_TRUE(res);
    EXPECT_EQ(res->status, 403);
    EXPECT_NE(res->body.find("Origin"), std::string::npos) << res->body;
    StreamClient own(port_, fmt::format("http://127.0.0.1:{}", port_));
    EXPECT_FALSE(own.handshakeError()) << own.handshakeError().message();
}

TEST_F(ViewStream, BadMessagesAreClosedWithAReasonAndTheServerGoesOn) {
    struct Case {
        std::string send;
        bool binary;
        websocket::close_code code;
        std::string reason;
    };
    const std::vector<Case> cases = {
        {"{not json", false, websocket::close_code::policy_error, "message: malformed JSON"},
        {"[1, 2]", false, websocket::close_code::policy_error, "message: expected a JSON object"},
        {R"({"seq": 1, "lights": [], "x": 1})", false, websocket::close_code::policy_error,
         "message: unknown field 'x'"},
        {R"({"seq": -3, "lights": [{"pos": [0, 1, 0]}]})", false,
         websocket::close_code::policy_error, "seq: expected an integer >= 0"},
        {R"({"lights": [{"pos": [1e30, 1, 0]}]})", false, websocket::close_code::policy_error,
         "lights[0]"},
        {"\x01\x02", true, websocket::close_code::unknown_data, "binary messages are not accepted"},
        {std::string(70 * 1024, ' '), false, websocket::close_code::too_big, ""},
    };
    for (const Case& k : cases) {
        StreamClient c(port_);
        ASSERT_FALSE(c.handshakeError());
        if (k.binary)
            c.sendBinary(k.send);
        else
            c.sendText(k.send);
        EXPECT_FALSE(c.next()) << k.send.substr(0, 40);
        EXPECT_EQ(c.closeReason().code, k.code) << k.send.substr(0, 40);
        const std::string reason(c.closeReason().reason.data(), c.closeReason().reason.size());
        EXPECT_NE(reason.find(k.reason), std::string::npos) << reason;
    }
    // The server goes on: a good state gets its frames.
    StreamClient good(port_);
    good.sendText(state(1, 1.0, true));
    const std::vector<Received> frames = good.untilFinal(1);
    ASSERT_FALSE(frames.empty());
    EXPECT_EQ(frames.back().meta["final"], true);
}

TEST_F(ViewStream, TheNewestStateWins) {
    StreamClient c(port_);
    ASSERT_FALSE(c.handshakeError());
    const int states = 50;
    for (int i = 1; i <= states; ++i) c.sendText(state(static_cast<uint64_t>(i), 0.6 + 0.01 * i));
    const std::vector<Received> frames = c.untilFinal(states);
    ASSERT_FALSE(frames.empty());
    uint64_t moving = 0, lastSeq = 0;
    for (const Received& f : frames) {
        const uint64_t seq = f.meta["seq"].get<uint64_t>();
        EXPECT_GE(seq, lastSeq);  // never an older state after a newer one
        lastSeq = seq;
        moving += f.meta["kind"] == "moving";
    }
    EXPECT_EQ(frames.back().meta["seq"], states);
    EXPECT_EQ(frames.back().meta["final"], true);
    // The render thread takes the newest state each time: with 50 states
    // sent back to back, most are replaced before they are rendered.
    std::printf("[ stream   ] %d states sent, %llu moving frames rendered, %zu passes\n", states,
                static_cast<unsigned long long>(moving), frames.size());
    EXPECT_LT(moving, static_cast<uint64_t>(states / 2));
}

// The still frame's direct passes take more samples each, up to the
// recorded count, and only the last pass is final.
TEST_F(ViewStream, TheStillFramesDirectLayerRefinesPassByPass) {
    StreamClient c(port_);
    ASSERT_FALSE(c.handshakeError());
    c.sendText(state(3, 0.9, true));
    const std::vector<Received> frames = c.untilFinal(3);
    ASSERT_GE(frames.size(), 2u);
    EXPECT_EQ(frames.front().meta["directSamples"], 1);
    const auto S = server_->player()->directSamplesPerPixel();
    uint32_t samples = 0, directPasses = 0;
    for (size_t i = 1; i < frames.size(); ++i) {
        const json& m = frames[i].meta;
        EXPECT_EQ(m["pass"], i);
        EXPECT_EQ(m["final"], i + 1 == frames.size());
        if (m["kind"] != "direct") continue;
        ++directPasses;
        EXPECT_GT(m["directSamples"].get<uint32_t>(), samples);
        samples = m["directSamples"].get<uint32_t>();
    }
    EXPECT_EQ(samples, S);
    EXPECT_EQ(directPasses,
              S <= 2 ? 1u : 1u + static_cast<uint32_t>(std::ceil(std::log2(S / 2.0))));
}

// Dynamic resolution with a budget no frame meets: each moving frame halves
// the next one's resolution per axis, down to a quarter; the still frame is
// at full resolution. (A ViewStream case, so that the TSan pass runs it.)
TEST_F(ViewStream, WithABudgetMovingFramesGoDownToAQuarterAndTheStillFrameIsFull) {
    TearDown();  // the fixture's server; then one with the budget
    ViewOptions o;
    o.movingBudgetMs = 1e-9;
    startServer(o);
    StreamClient c(port_);
    ASSERT_FALSE(c.handshakeError());
    const int scales[] = {1, 2, 4, 4};
    for (uint64_t seq = 1; seq <= 4; ++seq) {
        c.sendText(state(seq, 0.7 + 0.05 * static_cast<double>(seq)));
        const std::vector<Received> frames = c.untilFinal(seq);
        ASSERT_GE(frames.size(), 2u);
        const json& moving = frames.front().meta;
        const int scale = scales[seq - 1];
        EXPECT_EQ(moving["kind"], "moving");
        EXPECT_EQ(moving["scale"], scale);
        EXPECT_EQ(moving["width"], (40 + scale - 1) / scale);
        EXPECT_EQ(moving["height"], (36 + scale - 1) / scale);
        EXPECT_TRUE(isJpeg(frames.front().image));
        EXPECT_EQ(frames.back().meta["width"], 40);
        EXPECT_EQ(frames.back().meta["height"], 36);
        EXPECT_TRUE(isPng(frames.back().image));
    }
}

TEST_F(ViewStream, AClientThatNeverReadsDoesNotBlockOthers) {
    // A small receive buffer, many states, and never a read: its frames
    // back up behind its socket.
    StreamClient stuck(port_, "", 2048);
    ASSERT_FALSE(stuck.handshakeError());
    for (int i = 1; i <= 200; ++i) {
        stuck.sendText(state(static_cast<uint64_t>(i), 0.5 + 0.004 * i, i % 2 == 0));
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    // Another page gets every frame it asks for meanwhile.
    StreamClient other(port_);
    ASSERT_FALSE(other.handshakeError());
    for (uint64_t seq = 1; seq <= 3; ++seq) {
        other.sendText(state(seq, 0.9 + 0.05 * static_cast<double>(seq), true));
        const std::vector<Received> frames = other.untilFinal(seq);
        ASSERT_FALSE(frames.empty());
        EXPECT_EQ(frames.back().meta["final"], true);
    }
}

}  // namespace
