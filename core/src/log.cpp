#include "relume/core/log.h"

#include <cstdio>
#include <mutex>

namespace relume::log {
namespace {

std::mutex& sinkMutex() {
    static std::mutex m;
    return m;
}

void stderrSink(Level level, const std::string& message) {
    const char* prefix = level == Level::Warning ? "warning: "
                         : level == Level::Error ? "error: "
                                                 : "";
    std::fprintf(stderr, "relume: %s%s\n", prefix, message.c_str());
}

Sink& currentSink() {
    static Sink sink = stderrSink;
    return sink;
}

bool gVerbose = true;

void emit(Level level, const std::string& message) {
    std::lock_guard<std::mutex> lock(sinkMutex());
    if (level == Level::Info && !gVerbose) return;
    currentSink()(level, message);
}

}  // namespace

Sink setSink(Sink sink) {
    std::lock_guard<std::mutex> lock(sinkMutex());
    Sink previous = currentSink();
    currentSink() = sink ? std::move(sink) : Sink(stderrSink);
    return previous;
}

void setVerbose(bool verbose) {
    std::lock_guard<std::mutex> lock(sinkMutex());
    gVerbose = verbose;
}

void info(const std::string& message) {
    emit(Level::Info, message);
}
void warn(const std::string& message) {
    emit(Level::Warning, message);
}
void error(const std::string& message) {
    emit(Level::Error, message);
}

}  // namespace relume::log
