// Memory refused up front: every allocation whose size comes from input
// (resolution × samples, G-buffers, tree counts) is checked before it is made,
// so that an absurd request ends in a one-line error that says how much it
// would need, not in std::bad_alloc or the OOM killer.
#pragma once

#include <cstdint>
#include <string>

namespace relume {

// Physical memory of this machine in bytes (sysconf), 0 when unknown.
uint64_t physicalMemoryBytes();

// The most one program lets input-sized buffers take: 80 % of physical memory.
uint64_t memoryBudgetBytes();

// Throws UsageError(option, ...) when `bytes` exceeds memoryBudgetBytes():
// "<what> would need 94.0 GiB; this machine has 23.4 GiB (relume uses at most 80 %)".
void requireMemory(uint64_t bytes, const std::string& option, const std::string& what);

// "1.5 GiB", "320.0 MiB", ...
std::string humanBytes(double bytes);

}  // namespace relume
