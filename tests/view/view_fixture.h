// The fixture relume-view's suites share: one small box cache per suite
// (40×36, 11 trees), a ViewServer on a free loopback port, stopped after each
// case.
#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <thread>

#include <gtest/gtest.h>

#include "box_cache.h"
#include "relume/view/view.h"
#include "test_support.h"

namespace relume::test {

class ViewFixture : public ::testing::Test {
  protected:
    static void SetUpTestSuite() {
        dir_ = new TempDir();
        cacheDir_ = buildBoxCache(*dir_, 40, 36, 11);
        std::filesystem::create_directories(dir_->file("exports"));
    }
    static void TearDownTestSuite() {
        delete dir_;
        dir_ = nullptr;
    }

    // Serves the suite's cache with `options` on port 0 (the port bound goes
    // to port_), on 2 player threads, from a thread of its own.
    void startServer(ViewOptions options) {
        options.port = 0;
        options.player.threads = 2;
        server_ = std::make_unique<ViewServer>(cacheDir_, options);
        port_ = server_->bind();
        thread_ = std::thread([this] { server_->serve(); });
    }
    void TearDown() override {
        if (server_) server_->stop();
        if (thread_.joinable()) thread_.join();
    }
    static std::string exportDir() { return dir_->file("exports"); }

    static inline TempDir* dir_ = nullptr;
    static inline std::string cacheDir_;
    std::unique_ptr<ViewServer> server_;
    std::thread thread_;
    int port_ = 0;
};

}  // namespace relume::test
