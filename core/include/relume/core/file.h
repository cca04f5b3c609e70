// Output files written safely into directories that others may write to: a
// temporary created exclusively beside the final name, written through its
// descriptor, then renamed onto the final name (or linked there only when no
// file of that name exists).
//
// Why: a hostile user who can write into an output directory can plant a
// symbolic link at the temporary's name (ln -s /elsewhere/victim out/x.exr.tmp);
// opening that name with O_CREAT | O_TRUNC, or through a library that opens
// files by name, would overwrite the victim. Here the temporary is created
// with O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC (mode 0644), so that any
// name already there, a link included, is refused rather than followed, under
// a name unique to the process and the call (FINAL.PID.N.tmp: no two writers
// of one name share a temporary, and a killed run's leftovers still end in
// .tmp). rename() then replaces whatever is at the final name, a link
// included, without following it.
//
// cache_format has a twin of this in cache_format/src/io.* (createTemporary):
// it depends on nothing else of ours (the module rule), and keeps the exact
// temporary names its recovery code classifies (manifest.rlm.tmp, ...).
#pragma once

#include <cstddef>
#include <cstdint>
#include <exception>
#include <streambuf>
#include <string>
#include <vector>

namespace relume {

// A temporary file beside `finalPath`, removed on destruction unless committed.
// Every failure throws IoError naming the file and the errno text.
class TemporaryFile {
  public:
    // Creates FINAL.PID.N.tmp in the final name's directory (which must
    // exist). A name that is taken (planted, or a leftover) is never opened:
    // the next N is tried, a few times, before IoError "TEMP: cannot create
    // the temporary file: File exists (a link or file is in the way)".
    explicit TemporaryFile(std::string finalPath);
    ~TemporaryFile();
    TemporaryFile(TemporaryFile&& other) noexcept;
    TemporaryFile& operator=(TemporaryFile&& other) noexcept;
    TemporaryFile(const TemporaryFile&) = delete;
    TemporaryFile& operator=(const TemporaryFile&) = delete;

    int fd() const { return fd_; }                     // -1 once closed
    const std::string& path() const { return path_; }  // the temporary's
    const std::string& finalPath() const { return finalPath_; }

    // Whole writes: at the descriptor's offset, or at `offset` (pwrite).
    void write(const void* data, size_t size);
    void writeAt(uint64_t offset, const void* data, size_t size);
    void sync();  // fsync

    // Closes and renames the temporary onto finalPath(), replacing what is
    // there (a symbolic link is replaced, not followed). On failure the
    // temporary is removed and IoError names finalPath().
    void commit();
    // Closes and gives the temporary the name `finalPath` only when no file
    // (nor link) of that name exists: renameat2(RENAME_NOREPLACE), or link()
    // and unlink() where the file system does not support it. Returns false,
    // keeping the temporary (to try another name, or to be removed on
    // destruction), when the name exists. `finalPath` must be on the
    // temporary's file system (in practice: its directory).
    bool commitNoReplace(const std::string& finalPath);
    bool commitNoReplace() { return commitNoReplace(finalPath_); }
    // Closes and removes the temporary (what the destructor does).
    void discard() noexcept;

  private:
    void closeFile();
    std::string finalPath_, path_;
    int fd_ = -1;
    bool committed_ = false;
};

// A std::streambuf writing into a TemporaryFile (for libraries that write to a
// std::ostream: OpenVDB, tinygltf), seekable (tellp, seekp). A failed write
// is kept, the stream set bad, and rethrown by finish(), which flushes.
class TemporaryFileBuffer : public std::streambuf {
  public:
    explicit TemporaryFileBuffer(TemporaryFile& file);
    // Flushes; rethrows the first write error.
    void finish();

  protected:
    int_type overflow(int_type c) override;
    std::streamsize xsputn(const char* s, std::streamsize n) override;
    int sync() override;
    pos_type seekoff(off_type off, std::ios_base::seekdir dir,
                     std::ios_base::openmode which) override;
    pos_type seekpos(pos_type pos, std::ios_base::openmode which) override;

  private:
    bool flushBuffer();
    TemporaryFile& file_;
    std::vector<char> buffer_;
    std::exception_ptr error_;
};

// `bytes` into `path` through a TemporaryFile, committed by rename (fsync'd
// first when `sync`). Throws IoError.
void writeFileAtomically(const std::string& path, const void* data, size_t size, bool sync = false);
inline void writeFileAtomically(const std::string& path, const std::string& bytes,
                                bool sync = false) {
    writeFileAtomically(path, bytes.data(), bytes.size(), sync);
}

// Renames `from` to `to` only when `to` does not exist (a dangling link
// counts as existing): renameat2 with RENAME_NOREPLACE, falling back to
// link() + unlink() when the file system says EINVAL or ENOSYS. Returns false
// (nothing changed) when `to` exists; IoError for any other failure.
bool renameNoReplace(const std::string& from, const std::string& to);

namespace detail {
// renameNoReplace's fallback alone (tests call it directly).
bool linkNoReplace(const std::string& from, const std::string& to);
// The name TemporaryFile(finalPath) would try first if created now, or
// `ahead` names after it (tests plant links there).
std::string nextTemporaryPath(const std::string& finalPath, uint64_t ahead = 0);
}  // namespace detail

}  // namespace relume
