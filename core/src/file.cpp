// Temporaries created exclusively and committed by rename (file.h says why).
// cache_format/src/io.cpp holds the cache's twin (the module rule).
#include "relume/core/file.h"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <utility>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "relume/core/error.h"

namespace relume {

namespace {

// Tries per TemporaryFile before a taken name is an error.
constexpr int kCreateAttempts = 16;

std::atomic<uint64_t> temporaryCounter{0};

std::string temporaryName(const std::string& finalPath, uint64_t n) {
    return finalPath + "." + std::to_string(static_cast<long long>(::getpid())) + "." +
           std::to_string(n) + ".tmp";
}

std::string errnoText(int error) {
    return std::strerror(error);
}

// "File exists (a link or file is in the way)" for the errors a planted name gives.
std::string inTheWay(int error) {
    return errnoText(error) +
           (error == EEXIST || error == ELOOP ? " (a link or file is in the way)" : "");
}

}  // namespace

namespace detail {

std::string nextTemporaryPath(const std::string& finalPath, uint64_t ahead) {
    return temporaryName(finalPath, temporaryCounter.load() + 1 + ahead);
}

bool linkNoReplace(const std::string& from, const std::string& to) {
    // link() never replaces (nor follows) an existing `to`: EEXIST.
    if (::link(from.c_str(), to.c_str()) != 0) {
        if (errno == EEXIST) return false;
        throw IoError(to, "cannot link the temporary file into place: " + errnoText(errno));
    }
    if (::unlink(from.c_str()) != 0 && errno != ENOENT)
        throw IoError(from, "cannot remove the temporary file: " + errnoText(errno));
    return true;
}

}  // namespace detail

bool renameNoReplace(const std::string& from, const std::string& to) {
    if (::renameat2(AT_FDCWD, from.c_str(), AT_FDCWD, to.c_str(), RENAME_NOREPLACE) == 0)
        return true;
    const int error = errno;
    if (error == EEXIST) return false;
    if (error == EINVAL || error == ENOSYS) return detail::linkNoReplace(from, to);
    throw IoError(to, "cannot rename the temporary file into place: " + errnoText(error));
}

TemporaryFile::TemporaryFile(std::string finalPath) : finalPath_(std::move(finalPath)) {
    // O_EXCL refuses any existing name, a symbolic link included (dangling or
    // not); O_NOFOLLOW says the same once more. A taken name is never opened
    // nor removed: it may be another writer's temporary.
    for (int attempt = 0;; ++attempt) {
        path_ = temporaryName(finalPath_, ++temporaryCounter);
        fd_ = ::open(path_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
        if (fd_ >= 0) return;
        const int error = errno;
        if (error != EEXIST || attempt + 1 == kCreateAttempts)
            throw IoError(path_, "cannot create the temporary file: " + inTheWay(error));
    }
}

TemporaryFile::~TemporaryFile() {
    discard();
}

TemporaryFile::TemporaryFile(TemporaryFile&& other) noexcept
    : finalPath_(std::move(other.finalPath_)),
      path_(std::move(other.path_)),
      fd_(std::exchange(other.fd_, -1)),
      committed_(std::exchange(other.committed_, true)) {}

TemporaryFile& TemporaryFile::operator=(TemporaryFile&& other) noexcept {
    if (this != &other) {
        discard();
        finalPath_ = std::move(other.finalPath_);
        path_ = std::move(other.path_);
        fd_ = std::exchange(other.fd_, -1);
        committed_ = std::exchange(other.committed_, true);
    }
    return *this;
}

void TemporaryFile::write(const void* data, size_t size) {
    const auto* in = static_cast<const char*>(data);
    while (size > 0) {
        const ssize_t n = ::write(fd_, in, size);
        if (n < 0) {
            if (errno == EINTR) continue;
            throw IoError(path_, "write failed: " + errnoText(errno));
        }
        in += n;
        size -= static_cast<size_t>(n);
    }
}

void TemporaryFile::writeAt(uint64_t offset, const void* data, size_t size) {
    const auto* in = static_cast<const char*>(data);
    while (size > 0) {
        const ssize_t n = ::pwrite(fd_, in, size, static_cast<off_t>(offset));
        if (n < 0) {
            if (errno == EINTR) continue;
            throw IoError(
                path_, "write failed at byte " + std::to_string(offset) + ": " + errnoText(errno));
        }
        in += n;
        offset += static_cast<uint64_t>(n);
        size -= static_cast<size_t>(n);
    }
}

void TemporaryFile::sync() {
    if (fd_ >= 0 && ::fsync(fd_) != 0) throw IoError(path_, "fsync failed: " + errnoText(errno));
}

void TemporaryFile::closeFile() {
    if (fd_ < 0) return;
    // close() reports a delayed write error (NFS, a full quota).
    if (::close(std::exchange(fd_, -1)) != 0)
        throw IoError(path_, "write failed (on close): " + errnoText(errno));
}

void TemporaryFile::commit() {
    try {
        closeFile();
        if (::rename(path_.c_str(), finalPath_.c_str()) != 0)
            throw IoError(finalPath_,
                          "cannot rename the temporary file into place: " + errnoText(errno));
    } catch (...) {
        discard();
        throw;
    }
    committed_ = true;
}

bool TemporaryFile::commitNoReplace(const std::string& finalPath) {
    try {
        closeFile();
        if (!renameNoReplace(path_, finalPath)) return false;
    } catch (...) {
        discard();
        throw;
    }
    committed_ = true;
    return true;
}

void TemporaryFile::discard() noexcept {
    if (fd_ >= 0) ::close(std::exchange(fd_, -1));
    if (!committed_ && !path_.empty()) ::unlink(path_.c_str());  // unlink never follows
    committed_ = true;
}

TemporaryFileBuffer::TemporaryFileBuffer(TemporaryFile& file) : file_(file), buffer_(1 << 16) {
    setp(buffer_.data(), buffer_.data() + buffer_.size());
}

bool TemporaryFileBuffer::flushBuffer() {
    if (error_) return false;
    try {
        file_.write(pbase(), static_cast<size_t>(pptr() - pbase()));
    } catch (...) {
        error_ = std::current_exception();
        return false;
    }
    setp(buffer_.data(), buffer_.data() + buffer_.size());
    return true;
}

TemporaryFileBuffer::int_type TemporaryFileBuffer::overflow(int_type c) {
    if (!flushBuffer()) return traits_type::eof();
    if (traits_type::eq_int_type(c, traits_type::eof())) return traits_type::not_eof(c);
    *pptr() = traits_type::to_char_type(c);
    pbump(1);
    return c;
}

std::streamsize TemporaryFileBuffer::xsputn(const char* s, std::streamsize n) {
    std::streamsize done = 0;
    while (done < n) {
        if (pptr() == epptr() && !flushBuffer()) break;
        const std::streamsize room = epptr() - pptr();
        const std::streamsize part = std::min(room, n - done);
        std::memcpy(pptr(), s + done, static_cast<size_t>(part));
        pbump(static_cast<int>(part));
        done += part;
    }
    return done;
}

int TemporaryFileBuffer::sync() {
    return flushBuffer() ? 0 : -1;
}

TemporaryFileBuffer::pos_type TemporaryFileBuffer::seekoff(off_type off, std::ios_base::seekdir dir,
                                                           std::ios_base::openmode which) {
    if (!(which & std::ios_base::out) || !flushBuffer()) return pos_type(off_type(-1));
    const int whence = dir == std::ios_base::beg   ? SEEK_SET
                       : dir == std::ios_base::cur ? SEEK_CUR
                                                   : SEEK_END;
    const off_t at = ::lseek(file_.fd(), static_cast<off_t>(off), whence);
    return at < 0 ? pos_type(off_type(-1)) : pos_type(static_cast<off_type>(at));
}

TemporaryFileBuffer::pos_type TemporaryFileBuffer::seekpos(pos_type pos,
                                                           std::ios_base::openmode which) {
    return seekoff(off_type(pos), std::ios_base::beg, which);
}

void TemporaryFileBuffer::finish() {
    flushBuffer();
    if (error_) std::rethrow_exception(error_);
}

void writeFileAtomically(const std::string& path, const void* data, size_t size, bool sync) {
    TemporaryFile file(path);
    file.write(data, size);
    if (sync) file.sync();
    file.commit();
}

}  // namespace relume
