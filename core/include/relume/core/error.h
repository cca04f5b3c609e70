// Error types at the boundaries of every relume library.
//
// Every error that a user can cause (a bad file, a bad flag) is an exception
// whose what() is one complete line: the file (or flag), the element, and what
// was expected versus found. Programs print it and exit non-zero.
#pragma once

#include <stdexcept>
#include <string>

namespace relume {

// An input file that cannot be used: missing, malformed, or with content that
// relume does not support (a scene, a key list, a trajectory, a cache's
// settings). `file` is the path as given; `element` names the part of it
// ("keys[3].pos", "line 7", "settings").
class FileError : public std::runtime_error {
  public:
    FileError(const std::string& file, const std::string& element, const std::string& message)
        : std::runtime_error(file + ": " + element + ": " + message),
          file_(file),
          element_(element) {}
    const std::string& file() const { return file_; }
    const std::string& element() const { return element_; }

  private:
    std::string file_;
    std::string element_;
};

// A command-line value that cannot be used: `option` names the flag.
class UsageError : public std::runtime_error {
  public:
    UsageError(const std::string& option, const std::string& message)
        : std::runtime_error(option + ": " + message), option_(option) {}
    const std::string& option() const { return option_; }

  private:
    std::string option_;
};

// An output that cannot be written (directory missing, disk full).
class IoError : public std::runtime_error {
  public:
    IoError(const std::string& file, const std::string& message)
        : std::runtime_error(file + ": " + message), file_(file) {}
    const std::string& file() const { return file_; }

  private:
    std::string file_;
};

}  // namespace relume
