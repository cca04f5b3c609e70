#include "relume/cache_format/directory.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <utility>

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include "io.h"
#include "relume/cache_format/errors.h"
#include "relume/cache_format/format.h"

namespace relume::cache {

CacheFileName classifyCacheFile(const std::string& name) {
    CacheFileName result;
    if (name == kManifestFileName) {
        result.kind = CacheFileKind::Manifest;
    } else if (name == std::string(kManifestFileName) + kTemporarySuffix) {
        result.kind = CacheFileKind::ManifestTemporary;
    } else if (name == kLockFileName) {
        result.kind = CacheFileKind::Lock;
    } else if (name == kCompactFileName) {
        result.kind = CacheFileKind::Compact;
    } else if (name == std::string(kCompactFileName) + kTemporarySuffix) {
        result.kind = CacheFileKind::CompactTemporary;
    } else {
        unsigned index = 0;
        int end = 0;
        if (std::sscanf(name.c_str(), "segment-%u%n", &index, &end) == 1 && end > 0) {
            const std::string segment = detail::segmentFileName(index);
            if (name == segment) {
                result.kind = CacheFileKind::Segment;
                result.segmentIndex = index;
            } else if (name == segment + kTemporarySuffix) {
                result.kind = CacheFileKind::SegmentTemporary;
                result.segmentIndex = index;
            }
        }
    }
    return result;
}

bool isInterruptedFirstBuild(const std::string& directory) {
    std::error_code ec;
    if (!std::filesystem::is_directory(directory, ec)) return false;
    bool any = false;
    for (const auto& entry : std::filesystem::directory_iterator(directory, ec)) {
        const CacheFileKind kind = classifyCacheFile(entry.path().filename().string()).kind;
        if (kind == CacheFileKind::Manifest || kind == CacheFileKind::Other) return false;
        if (!entry.is_regular_file(ec)) return false;
        any = true;
    }
    return any && !ec;
}

namespace {

std::string lockHolder(int fd) {
    char text[32] = {};
    const ssize_t n = ::pread(fd, text, sizeof text - 1, 0);
    if (n <= 0) return "";
    std::string pid(text, static_cast<size_t>(n));
    while (!pid.empty() && (pid.back() == '\n' || pid.back() == ' ')) pid.pop_back();
    for (char c : pid) {
        if (c < '0' || c > '9') return "";
    }
    return pid;
}

}  // namespace

WriterLock WriterLock::acquire(const std::string& directory) {
    const std::string path = detail::joinPath(directory, kLockFileName);
    // The file is removed on release, so the file locked may have been
    // unlinked between open and flock: retry until the locked file is the
    // one at `path`.
    // O_NOFOLLOW: a symbolic link planted at the name (by whoever can write
    // the directory) is refused, not followed: the lock file is truncated
    // and written below, which would otherwise hit the file it points to.
    for (;;) {
        const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_NOFOLLOW | O_CLOEXEC, 0644);
        if (fd < 0) {
            const int error = errno;
            throw CacheIoError(path, "", kNoOffset,
                               std::string("cannot create the writer's lock file: ") +
                                   std::strerror(error) +
                                   (error == ELOOP ? " (a symbolic link is in the way)" : ""));
        }
        if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
            const int error = errno;
            const std::string pid = lockHolder(fd);
            ::close(fd);
            if (error == EWOULDBLOCK) {
                throw CacheIoError(directory, "", kNoOffset,
                                   (pid.empty() ? std::string("in use") : "in use by PID " + pid) +
                                       " (another relume-precompute is writing it)");
            }
            throw CacheIoError(path, "", kNoOffset,
                               std::string("cannot lock: ") + std::strerror(error));
        }
        struct stat opened {};
        struct stat named {};
        if (::fstat(fd, &opened) == 0 && ::lstat(path.c_str(), &named) == 0 &&
            opened.st_dev == named.st_dev && opened.st_ino == named.st_ino) {
            const std::string pid = std::to_string(::getpid()) + "\n";
            if (::ftruncate(fd, 0) != 0 ||
                ::pwrite(fd, pid.data(), pid.size(), 0) != static_cast<ssize_t>(pid.size())) {
                const int error = errno;
                ::unlink(path.c_str());
                ::close(fd);
                throw CacheIoError(
                    path, "", kNoOffset,
                    std::string("cannot write the lock file: ") + std::strerror(error));
            }
            WriterLock lock;
            lock.fd_ = fd;
            lock.path_ = path;
            return lock;
        }
        ::close(fd);  // released and removed meanwhile by its previous holder
    }
}

WriterLock::WriterLock(WriterLock&& other) noexcept
    : fd_(std::exchange(other.fd_, -1)), path_(std::move(other.path_)) {}

WriterLock& WriterLock::operator=(WriterLock&& other) noexcept {
    if (this != &other) {
        release();
        fd_ = std::exchange(other.fd_, -1);
        path_ = std::move(other.path_);
    }
    return *this;
}

WriterLock::~WriterLock() {
    release();
}

void WriterLock::release() noexcept {
    if (fd_ < 0) return;
    ::unlink(path_.c_str());  // while still locked: no one else holds this file
    ::close(fd_);
    fd_ = -1;
}

}  // namespace relume::cache
