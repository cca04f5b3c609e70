// Minimal logging: warnings and progress lines go to one sink (stderr by
// default). Thread-safe: lines from several threads never interleave.
#pragma once

#include <functional>
#include <string>

namespace relume::log {

enum class Level { Info, Warning, Error };

// Replaces the sink; returns the previous one. Tests use it to capture warnings.
using Sink = std::function<void(Level, const std::string&)>;
Sink setSink(Sink sink);

void info(const std::string& message);
void warn(const std::string& message);
void error(const std::string& message);

// When false, info() lines are dropped (warnings and errors never are).
void setVerbose(bool verbose);

}  // namespace relume::log
