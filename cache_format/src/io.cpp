#include "io.h"

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <utility>
#include <vector>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <fmt/format.h>

#include "relume/cache_format/errors.h"
#include "relume/cache_format/format.h"

namespace relume::cache::detail {

namespace {

[[noreturn]] void throwErrno(const std::string& path, const std::string& what) {
    throw CacheIoError(path, "", kNoOffset, what + ": " + std::strerror(errno));
}

}  // namespace

std::string joinPath(const std::string& directory, const std::string& name) {
    if (directory.empty()) return name;
    return directory.back() == '/' ? directory + name : directory + "/" + name;
}

std::string segmentFileName(uint32_t segmentIndex) {
    return fmt::format("{}{:06}{}", kSegmentFilePrefix, segmentIndex, kSegmentFileSuffix);
}

FileDescriptor::FileDescriptor(FileDescriptor&& other) noexcept
    : fd_(std::exchange(other.fd_, -1)), path_(std::move(other.path_)) {}

FileDescriptor& FileDescriptor::operator=(FileDescriptor&& other) noexcept {
    if (this != &other) {
        if (fd_ >= 0) ::close(fd_);
        fd_ = std::exchange(other.fd_, -1);
        path_ = std::move(other.path_);
    }
    return *this;
}

FileDescriptor::~FileDescriptor() {
    if (fd_ >= 0) ::close(fd_);
}

void FileDescriptor::close() {
    if (fd_ < 0) return;
    const int fd = std::exchange(fd_, -1);
    if (::close(fd) != 0) throwErrno(path_, "close failed");
}

FileDescriptor openForReading(const std::string& path) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) {
        if (errno == ENOENT) return FileDescriptor();
        throwErrno(path, "cannot open for reading");
    }
    return FileDescriptor(fd, path);
}

namespace {

constexpr int kCreateFlags = O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC;

[[noreturn]] void throwCreateError(const std::string& path, int error) {
    // EEXIST (ELOOP from O_NOFOLLOW): a name planted or left there.
    throw CacheIoError(
        path, "", kNoOffset,
        std::string("cannot create the temporary file: ") + std::strerror(error) +
            (error == EEXIST || error == ELOOP ? " (a link or file is in the way)" : ""));
}

}  // namespace

FileDescriptor createTemporary(const std::string& path) {
    for (int attempt = 0;; ++attempt) {
        const int fd = ::open(path.c_str(), kCreateFlags, 0644);
        if (fd >= 0) return FileDescriptor(fd, path);
        const int error = errno;
        if ((error != EEXIST && error != ELOOP) || attempt > 0) throwCreateError(path, error);
        // A leftover regular file or a symbolic link (never followed: lstat,
        // unlink) goes; anything else stays and is the error.
        struct stat st;
        if (::lstat(path.c_str(), &st) != 0 || !(S_ISREG(st.st_mode) || S_ISLNK(st.st_mode)) ||
            ::unlink(path.c_str()) != 0) {
            throwCreateError(path, error);
        }
    }
}

void copyToNewFile(const std::string& from, const std::string& to, bool sync) {
    FileDescriptor in = openForReading(from);
    if (!in.isOpen()) {
        errno = ENOENT;
        throwErrno(from, "cannot open for reading");
    }
    const int fd = ::open(to.c_str(), kCreateFlags, 0644);
    if (fd < 0) throwErrno(to, "cannot create (copying " + from + ")");
    FileDescriptor out(fd, to);
    std::vector<uint8_t> buffer(uint64_t{1} << 20);
    for (uint64_t offset = 0, size = fileSizeOf(in); offset < size;) {
        const uint64_t n = std::min<uint64_t>(buffer.size(), size - offset);
        readAt(in, offset, buffer.data(), n);
        writeAll(out, buffer.data(), n);
        offset += n;
    }
    if (sync) syncFile(out);
    out.close();
}

uint64_t fileSizeOf(const FileDescriptor& file) {
    struct stat st;
    if (::fstat(file.get(), &st) != 0) throwErrno(file.path(), "stat failed");
    if (!S_ISREG(st.st_mode)) {
        throw CacheIoError(file.path(), "", kNoOffset, "not a regular file");
    }
    return static_cast<uint64_t>(st.st_size);
}

std::pair<uint64_t, uint64_t> fileIdentityOf(const FileDescriptor& file) {
    struct stat st;
    if (::fstat(file.get(), &st) != 0) throwErrno(file.path(), "stat failed");
    return {static_cast<uint64_t>(st.st_dev), static_cast<uint64_t>(st.st_ino)};
}

void readAt(const FileDescriptor& file, uint64_t offset, void* data, uint64_t size) {
    auto* out = static_cast<uint8_t*>(data);
    while (size > 0) {
        const ssize_t n = ::pread(file.get(), out, size, static_cast<off_t>(offset));
        if (n < 0) {
            if (errno == EINTR) continue;
            throwErrno(file.path(), "read failed at byte " + std::to_string(offset));
        }
        if (n == 0) {
            throw CacheIoError(file.path(), "", offset, "file ended while reading (it changed?)");
        }
        out += n;
        offset += static_cast<uint64_t>(n);
        size -= static_cast<uint64_t>(n);
    }
}

void writeAll(const FileDescriptor& file, const void* data, uint64_t size) {
    const auto* in = static_cast<const uint8_t*>(data);
    while (size > 0) {
        const ssize_t n = ::write(file.get(), in, size);
        if (n < 0) {
            if (errno == EINTR) continue;
            throwErrno(file.path(), "write failed");
        }
        in += n;
        size -= static_cast<uint64_t>(n);
    }
}

void writeAt(const FileDescriptor& file, uint64_t offset, const void* data, uint64_t size) {
    const auto* in = static_cast<const uint8_t*>(data);
    while (size > 0) {
        const ssize_t n = ::pwrite(file.get(), in, size, static_cast<off_t>(offset));
        if (n < 0) {
            if (errno == EINTR) continue;
            throwErrno(file.path(), "write failed at byte " + std::to_string(offset));
        }
        in += n;
        offset += static_cast<uint64_t>(n);
        size -= static_cast<uint64_t>(n);
    }
}

void syncFile(const FileDescriptor& file) {
    if (::fsync(file.get()) != 0) throwErrno(file.path(), "fsync failed");
}

void syncDirectory(const std::string& directory) {
    const int fd = ::open(directory.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd < 0) throwErrno(directory, "cannot open directory to fsync it");
    const int rc = ::fsync(fd);
    const int savedErrno = errno;
    ::close(fd);
    errno = savedErrno;
    if (rc != 0) throwErrno(directory, "fsync of directory failed");
}

void renameFile(const std::string& from, const std::string& to) {
    if (::rename(from.c_str(), to.c_str()) != 0) throwErrno(from, "rename to " + to + " failed");
}

void removeFileIfExists(const std::string& path) {
    if (::unlink(path.c_str()) != 0 && errno != ENOENT) throwErrno(path, "cannot remove");
}

bool pathExists(const std::string& path) {
    struct stat st;
    return ::stat(path.c_str(), &st) == 0;
}

bool isDirectory(const std::string& path) {
    struct stat st;
    return ::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

void makeDirectory(const std::string& path) {
    if (::mkdir(path.c_str(), 0755) != 0 && errno != EEXIST) {
        throwErrno(path, "cannot create directory");
    }
}

MappedFile::MappedFile(const FileDescriptor& file) : size_(fileSizeOf(file)) {
    if (size_ == 0) return;
    void* p = ::mmap(nullptr, size_, PROT_READ, MAP_SHARED, file.get(), 0);
    if (p == MAP_FAILED) throwErrno(file.path(), "mmap failed");
    data_ = static_cast<const uint8_t*>(p);
}

MappedFile::MappedFile(MappedFile&& other) noexcept
    : data_(std::exchange(other.data_, nullptr)), size_(std::exchange(other.size_, 0)) {}

MappedFile& MappedFile::operator=(MappedFile&& other) noexcept {
    if (this != &other) {
        if (data_) ::munmap(const_cast<uint8_t*>(data_), size_);
        data_ = std::exchange(other.data_, nullptr);
        size_ = std::exchange(other.size_, 0);
    }
    return *this;
}

MappedFile::~MappedFile() {
    if (data_) ::munmap(const_cast<uint8_t*>(data_), size_);
}

void MappedFile::advise(uint64_t offset, uint64_t size, int advice) const {
    if (!data_ || offset >= size_ || size == 0) return;
    if (size > size_ - offset) size = size_ - offset;
    const uint64_t page = static_cast<uint64_t>(::sysconf(_SC_PAGESIZE));
    const uint64_t begin = offset / page * page;
    (void)::madvise(const_cast<uint8_t*>(data_) + begin, offset + size - begin, advice);
}

void MappedFile::adviseSequential() const {
    advise(0, size_, MADV_SEQUENTIAL);
}
void MappedFile::adviseWillNeed(uint64_t offset, uint64_t size) const {
    advise(offset, size, MADV_WILLNEED);
}
void MappedFile::adviseDontNeed(uint64_t offset, uint64_t size) const {
    advise(offset, size, MADV_DONTNEED);
}

}  // namespace relume::cache::detail
