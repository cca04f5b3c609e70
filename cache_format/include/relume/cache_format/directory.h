// The files of a cache directory as a writer sees them: which names are
// relume's own (docs/cache-format.md §8.1), whether a directory holds only an
// interrupted first build's leftovers, and the writer's advisory lock.
//
// Readers never lock and ignore the lock file. A writer (CacheWriter) holds a
// WriterLock for its whole life: flock(LOCK_EX | LOCK_NB) on `.lock` inside
// the cache directory, which holds the writer's PID as decimal text. The lock
// goes with the process (a killed writer holds nothing); the file is removed
// when the lock is released, and a stale one (after kill -9) is taken over.
#pragma once

#include <cstdint>
#include <string>

namespace relume::cache {

// Hidden, so that listings of a cache show only the format's files.
inline constexpr const char* kLockFileName = ".lock";

enum class CacheFileKind {
    Manifest,           // manifest.rlm
    Segment,            // segment-NNNNNN.rlb (exactly as segmentFileName spells it)
    ManifestTemporary,  // manifest.rlm.tmp
    SegmentTemporary,   // segment-NNNNNN.rlb.tmp
    Lock,               // .lock
    Compact,            // compact.rlc (docs/cache-format.md §10)
    CompactTemporary,   // compact.rlc.tmp
    Other,              // not relume's: never removed by a writer
};

struct CacheFileName {
    CacheFileKind kind = CacheFileKind::Other;
    uint32_t segmentIndex = 0;  // Segment and SegmentTemporary
};

// Classifies a file name (no directory part).
CacheFileName classifyCacheFile(const std::string& name);

// True when `directory` is a directory without manifest.rlm that holds at
// least one file and nothing but relume's own files (a killed first build:
// manifest.rlm.tmp, segments, segment temporaries, a stale lock file).
bool isInterruptedFirstBuild(const std::string& directory);

// The writer's lock on a cache directory (which must exist).
class WriterLock {
  public:
    // Throws CacheIoError "DIRECTORY: in use by PID N (another
    // relume-precompute is writing it)" at once when another writer holds it.
    static WriterLock acquire(const std::string& directory);

    WriterLock() = default;
    WriterLock(WriterLock&& other) noexcept;
    WriterLock& operator=(WriterLock&& other) noexcept;
    WriterLock(const WriterLock&) = delete;
    WriterLock& operator=(const WriterLock&) = delete;
    ~WriterLock();

    bool held() const { return fd_ >= 0; }
    void release() noexcept;  // removes the lock file, then unlocks

  private:
    int fd_ = -1;
    std::string path_;
};

}  // namespace relume::cache
