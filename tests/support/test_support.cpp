#include "test_support.h"

#include <atomic>
#include <random>

namespace relume::test {

TempDir::TempDir() {
    static std::atomic<int> counter{0};
    std::random_device rd;
    path_ = std::filesystem::temp_directory_path() /
            ("relume-test-" + std::to_string(rd()) + "-" + std::to_string(counter++));
    std::filesystem::create_directories(path_);
}

TempDir::~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
}

CapturedLog::CapturedLog() {
    previous_ = log::setSink([this](log::Level level, const std::string& m) {
        if (level != log::Level::Info) warnings_.push_back(m);
    });
}

CapturedLog::~CapturedLog() {
    log::setSink(previous_);
}

bool CapturedLog::contains(const std::string& text) const {
    for (const auto& w : warnings_)
        if (w.find(text) != std::string::npos) return true;
    return false;
}

std::string sourceDir() {
    return RELUME_SOURCE_DIR;
}

std::string badScene(const std::string& name) {
    return sourceDir() + "/tests/data/bad-scenes/" + name;
}

std::string sharedScene(const std::string& relative) {
    std::filesystem::path p =
        std::filesystem::path(sourceDir()) / ".." / "shared" / "scenes" / relative;
    return std::filesystem::exists(p) ? p.string() : std::string();
}

}  // namespace relume::test
