// POSIX file plumbing of the cache library: RAII descriptors and read-only
// mappings, whole writes, fsync and atomic rename. Every failure throws
// CacheIoError naming the path and the errno text.
#pragma once

#include <cstdint>
#include <string>
#include <utility>

namespace relume::cache::detail {

std::string joinPath(const std::string& directory, const std::string& name);
std::string segmentFileName(uint32_t segmentIndex);

class FileDescriptor {
  public:
    FileDescriptor() = default;
    FileDescriptor(int fd, std::string path) : fd_(fd), path_(std::move(path)) {}
    FileDescriptor(FileDescriptor&& other) noexcept;
    FileDescriptor& operator=(FileDescriptor&& other) noexcept;
    FileDescriptor(const FileDescriptor&) = delete;
    FileDescriptor& operator=(const FileDescriptor&) = delete;
    ~FileDescriptor();

    int get() const { return fd_; }
    const std::string& path() const { return path_; }
    bool isOpen() const { return fd_ >= 0; }
    void close();  // throws CacheIoError when close reports a write error

  private:
    int fd_ = -1;
    std::string path_;
};

// Opens for reading; returns a closed descriptor when the file does not exist.
FileDescriptor openForReading(const std::string& path);
// Creates a temporary (manifest.rlm.tmp, segment-NNNNNN.rlb.tmp,
// compact.rlc.tmp: the exact names classifyCacheFile knows) for writing with
// O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, mode 0644. Why: a hostile user
// who can write into the cache directory may plant a symbolic link at the
// name, and O_TRUNC would overwrite the file it points to. A name that is
// taken (a killed writer's leftover, or a planted link) is removed with
// unlink(), which never follows a link, and the create tried once more;
// anything else there (a directory) is an error. The writer holds the
// directory's lock, so no other writer of ours uses the name.
// core/include/relume/core/file.h is the twin for the other outputs (the
// cache library depends on nothing else of ours).
FileDescriptor createTemporary(const std::string& path);
// Copies `from` to the new file `to` (created as createTemporary creates,
// but never removing what is there: an existing `to` is an error), fsync'd
// when `sync`.
void copyToNewFile(const std::string& from, const std::string& to, bool sync);

uint64_t fileSizeOf(const FileDescriptor& file);
// The open file's device and inode: the same pair is the same file, whatever
// its path names now.
std::pair<uint64_t, uint64_t> fileIdentityOf(const FileDescriptor& file);
void readAt(const FileDescriptor& file, uint64_t offset, void* data, uint64_t size);
void writeAll(const FileDescriptor& file, const void* data, uint64_t size);
void writeAt(const FileDescriptor& file, uint64_t offset, const void* data, uint64_t size);
void syncFile(const FileDescriptor& file);
void syncDirectory(const std::string& directory);
void renameFile(const std::string& from, const std::string& to);
void removeFileIfExists(const std::string& path);
bool pathExists(const std::string& path);
bool isDirectory(const std::string& path);
void makeDirectory(const std::string& path);

// A read-only shared mapping of a whole file (nothing mapped when empty).
class MappedFile {
  public:
    MappedFile() = default;
    explicit MappedFile(const FileDescriptor& file);
    MappedFile(MappedFile&& other) noexcept;
    MappedFile& operator=(MappedFile&& other) noexcept;
    MappedFile(const MappedFile&) = delete;
    MappedFile& operator=(const MappedFile&) = delete;
    ~MappedFile();

    const uint8_t* data() const { return data_; }
    uint64_t size() const { return size_; }

    // madvise on the pages covering [offset, offset + size); advice failures
    // are ignored (advice is only a hint).
    void adviseSequential() const;
    void adviseWillNeed(uint64_t offset, uint64_t size) const;
    void adviseDontNeed(uint64_t offset, uint64_t size) const;

  private:
    void advise(uint64_t offset, uint64_t size, int advice) const;
    const uint8_t* data_ = nullptr;
    uint64_t size_ = 0;
};

}  // namespace relume::cache::detail
