// Helpers shared by the test binaries: temporary files, captured warnings, and
// the paths of the project's and the shared data.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "relume/core/log.h"

namespace relume::test {

// A fresh directory under the system temp dir, removed on destruction.
class TempDir {
  public:
    TempDir();
    ~TempDir();
    std::string file(const std::string& name) const { return (path_ / name).string(); }

  private:
    std::filesystem::path path_;
};

// Captures relume::log warnings for its lifetime.
class CapturedLog {
  public:
    CapturedLog();
    ~CapturedLog();
    const std::vector<std::string>& warnings() const { return warnings_; }
    bool contains(const std::string& text) const;

  private:
    std::vector<std::string> warnings_;
    log::Sink previous_;
};

std::string sourceDir();
std::string badScene(const std::string& name);  // tests/data/bad-scenes/NAME
// ../shared/scenes/NAME relative to the source tree; empty if absent.
std::string sharedScene(const std::string& relative);

}  // namespace relume::test
