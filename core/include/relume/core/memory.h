// Memory refused up front: every allocation whose size comes from input
// (resolution × samples, G-buffers, tree counts) is checked before it is made,
// so that an absurd request ends in a one-line error that says how much it
// would need, not in std::bad_alloc or the OOM killer.
#pragma once

#include <cstddef>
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

// Makes the heap keep freed buffers of up to `bytes` (glibc: M_MMAP_THRESHOLD
// and M_TRIM_THRESHOLD) instead of unmapping them, so that a program that
// makes and drops frame-sized images every frame (relume-player, relume-view)
// reuses their pages instead of faulting fresh ones in each time (a fault a
// page: about 3 ms a frame at 256×256 on a virtual machine). Call once, at the
// start of a program; no-op elsewhere than glibc.
void reuseFreedBuffersUpTo(size_t bytes);

// "1.5 GiB", "320.0 MiB", ...
std::string humanBytes(double bytes);

// Text input files read whole (trajectories, key lists): at most this size,
// whatever the memory (a key list or a trajectory is kilobytes; 256 MiB is
// millions of lights).
inline constexpr uint64_t kMaxTextFileBytes = uint64_t{256} << 20;

// What a text input takes in memory once parsed, per byte of the file, at
// most (with the file's own bytes): a JSON document up to 40 × its size
// (nlohmann::json, measured: 37 × for nesting "[[[...]]]", 24 × for
// "[{"a":0},...]", 16 × for "[0,0,...]", 15 × for a trajectory of lights);
// a CSV trajectory up to 48 × (a frame's light, about 240 bytes with its
// name and its frame list, per line of 6 bytes, "0,0,0\n": 40 × measured).
inline constexpr double kJsonBytesPerByte = 41.0;
inline constexpr double kCsvBytesPerByte = 49.0;

// The whole of the text file `path`, refused up front in one line,
// FileError(path, "file", ...) naming its size, when it is larger than
// kMaxTextFileBytes, or when `bytesPerByte` × its size exceeds the memory
// budget (memoryBudgetBytes(), and the address space this process may still
// take under ulimit -v): JSON's parser cannot fail cleanly once memory runs
// out (nlohmann::json's destructor allocates, and std::bad_alloc inside it
// ends the process). `kind` names the format in the message ("JSON"). A
// file whose size is unknown (a pipe) is read up to the cap, then checked.
std::string readTextFile(const std::string& path, double bytesPerByte, const std::string& kind);

}  // namespace relume
