#include "relume/core/memory.h"

#include <malloc.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>

#include <fmt/format.h>

#include "relume/core/error.h"

namespace relume {

uint64_t physicalMemoryBytes() {
    const long pages = sysconf(_SC_PHYS_PAGES), pageSize = sysconf(_SC_PAGESIZE);
    if (pages <= 0 || pageSize <= 0) return 0;
    return static_cast<uint64_t>(pages) * static_cast<uint64_t>(pageSize);
}

uint64_t memoryBudgetBytes() {
    const uint64_t physical = physicalMemoryBytes();
    return physical ? physical / 5 * 4 : uint64_t{1} << 40;
}

void reuseFreedBuffersUpTo(size_t bytes) {
#if defined(__GLIBC__)
    const int b = static_cast<int>(std::min<size_t>(bytes, size_t{1} << 30));
    mallopt(M_MMAP_THRESHOLD, b);
    mallopt(M_TRIM_THRESHOLD, 2 * b);
#else
    (void)bytes;
#endif
}

std::string humanBytes(double bytes) {
    const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB", "PiB"};
    int u = 0;
    while (bytes >= 1024.0 && u < 5) bytes /= 1024.0, ++u;
    return fmt::format("{:.1f} {}", bytes, units[u]);
}

void requireMemory(uint64_t bytes, const std::string& option, const std::string& what) {
    if (bytes <= memoryBudgetBytes()) return;
    throw UsageError(option,
                     fmt::format("{} would need {}; this machine has {} (relume uses at most 80 %)",
                                 what, humanBytes(static_cast<double>(bytes)),
                                 humanBytes(static_cast<double>(physicalMemoryBytes()))));
}

namespace {

// Bytes this process may still map under its address-space limit (ulimit -v,
// RLIMIT_AS), or UINT64_MAX without one.
uint64_t addressSpaceLeftBytes() {
    rlimit limit{};
    if (getrlimit(RLIMIT_AS, &limit) != 0 || limit.rlim_cur == RLIM_INFINITY) return UINT64_MAX;
    unsigned long long pages = 0;  // VmSize, the first field of statm
    if (FILE* statm = std::fopen("/proc/self/statm", "r")) {
        if (std::fscanf(statm, "%llu", &pages) != 1) pages = 0;
        std::fclose(statm);
    }
    const uint64_t used = pages * static_cast<uint64_t>(sysconf(_SC_PAGESIZE));
    const auto cap = static_cast<uint64_t>(limit.rlim_cur);
    return used < cap ? cap - used : 0;
}

}  // namespace

std::string readTextFile(const std::string& path, double bytesPerByte, const std::string& kind) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw FileError(path, "file", "cannot open");
    auto require = [&](uint64_t bytes) {
        if (bytes > kMaxTextFileBytes)
            throw FileError(path, "file",
                            fmt::format("{} of {}, more than the {} a text input may have",
                                        humanBytes(double(bytes)), kind,
                                        humanBytes(double(kMaxTextFileBytes))));
        const double need = bytesPerByte * double(bytes);
        const uint64_t budget = memoryBudgetBytes(), left = addressSpaceLeftBytes();
        if (need <= double(budget) && need <= double(left)) return;
        throw FileError(
            path, "file",
            fmt::format("{} of {} would need up to {} once read ({} takes up to {:g} × its size "
                        "in memory); {}",
                        humanBytes(double(bytes)), kind, humanBytes(need), kind, bytesPerByte,
                        need > double(budget)
                            ? fmt::format("this machine has {} (relume uses at most 80 %)",
                                          humanBytes(double(physicalMemoryBytes())))
                            : fmt::format("this process may take {} more (ulimit -v)",
                                          humanBytes(double(left)))));
    };
    struct stat st {};
    const bool sized = ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
    std::string text;
    if (sized) {
        require(static_cast<uint64_t>(st.st_size));
        text.reserve(static_cast<size_t>(st.st_size));
    }
    // A pipe (or a file still growing) is read up to the cap, then checked.
    char buffer[1 << 16];
    while (in.read(buffer, sizeof buffer) || in.gcount() > 0) {
        text.append(buffer, static_cast<size_t>(in.gcount()));
        if (text.size() > kMaxTextFileBytes) require(text.size());
    }
    if (in.bad())
        throw FileError(path, "file", std::string("cannot read: ") + std::strerror(errno));
    if (!sized) require(text.size());
    return text;
}

}  // namespace relume
