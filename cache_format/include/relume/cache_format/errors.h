// Errors at the boundary of the cache library.
//
// Two tiers, as tev has them: NotACacheError ("this is not a relume cache at
// all": wrong magic, no manifest) and CorruptCacheError ("a relume cache, but
// damaged": bad size, offset, checksum, missing segment). UnsupportedCacheError
// is a CorruptCacheError for a cache written by a newer relume (unknown
// version or required feature), so callers that only know the two tiers still
// catch it. CacheIoError is the operating system refusing (permissions, disk
// full). Every what() is one line: file, element (the chunk: "header",
// "section TREE", "tile 3 tree 17"), byte offset where known, and what was
// expected versus found.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>

namespace relume::cache {

inline constexpr uint64_t kNoOffset = ~uint64_t{0};

class CacheError : public std::runtime_error {
  public:
    CacheError(const std::string& file, const std::string& element, uint64_t offset,
               const std::string& message);
    const std::string& file() const { return file_; }
    const std::string& element() const { return element_; }
    uint64_t offset() const { return offset_; }  // kNoOffset when not about one place
    const std::string& message() const { return message_; }

  private:
    std::string file_;
    std::string element_;
    uint64_t offset_;
    std::string message_;
};

class NotACacheError : public CacheError {
  public:
    using CacheError::CacheError;
};

class CorruptCacheError : public CacheError {
  public:
    using CacheError::CacheError;
};

class UnsupportedCacheError : public CorruptCacheError {
  public:
    using CorruptCacheError::CorruptCacheError;
};

class CacheIoError : public CacheError {
  public:
    using CacheError::CacheError;
};

// Shards given to a merge that do not form one distributed build: another
// build's shard, a shard twice, one missing or not finished. The file is the
// shard's directory.
class ShardMismatchError : public CacheError {
  public:
    using CacheError::CacheError;
};

}  // namespace relume::cache
