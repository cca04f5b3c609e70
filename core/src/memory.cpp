#include "relume/core/memory.h"

#include <unistd.h>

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

}  // namespace relume
