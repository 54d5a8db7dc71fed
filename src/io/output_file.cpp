#include "io/output_file.hpp"

#include "tprobe/error.hpp"
#include "tprobe/output_paths.hpp"

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <sys/stat.h>
#include <unistd.h>
#include <vector>

namespace tprobe {

// Buffered writes at a file position of its own; seeks flush first. Errors are held (a streambuf
// that throws would leave the library writing through it in an unknown state).
class OutputFile::Buffer : public std::streambuf {
  public:
    explicit Buffer(OutputFile& f) : file_(f), buf_(1 << 20) { setp(buf_.data(), buf_.data() + buf_.size()); }
    int error() const { return error_; }
    int flush_now() {
        const std::size_t n = std::size_t(pptr() - pbase());
        if (n && !error_) {
            error_ = file_.raw_write(pos_, pbase(), n);
            pos_ += n;
        }
        setp(buf_.data(), buf_.data() + buf_.size());
        return error_ ? -1 : 0;
    }

  protected:
    int_type overflow(int_type c) override {
        if (flush_now() != 0) return traits_type::eof();
        if (!traits_type::eq_int_type(c, traits_type::eof())) {
            *pptr() = traits_type::to_char_type(c);
            pbump(1);
        }
        return traits_type::not_eof(c);
    }
    int sync() override { return flush_now(); }
    pos_type seekoff(off_type off, std::ios_base::seekdir dir, std::ios_base::openmode which) override {
        if (!(which & std::ios_base::out) || flush_now() != 0) return pos_type(off_type(-1));
        std::int64_t base = dir == std::ios_base::beg ? 0 : dir == std::ios_base::cur ? std::int64_t(pos_) : std::int64_t(file_.end_);
        if (base + off < 0) return pos_type(off_type(-1));
        pos_ = std::uint64_t(base + off);
        return pos_type(off_type(pos_));
    }
    pos_type seekpos(pos_type p, std::ios_base::openmode which) override { return seekoff(off_type(p), std::ios_base::beg, which); }

  private:
    OutputFile& file_;
    std::vector<char> buf_;
    std::uint64_t pos_ = 0;
    int error_ = 0;
};

namespace {
std::atomic<unsigned> g_temp_counter{0};

// "dir/" of "dir/name", "" of "name".
std::string folder_of(const std::string& path) {
    const auto slash = path.find_last_of('/');
    return slash == std::string::npos ? "" : path.substr(0, slash + 1);
}
} // namespace

OutputFile::OutputFile(std::string final_path) : final_(std::move(final_path)) {
    // A link is followed (the file it names is replaced, the link stays); a device, FIFO or folder
    // at the path is refused, since the rename would replace it.
    target_ = output_target(final_);
    // Hidden, beside the file it replaces, and never longer than a name the file system takes: a
    // final name near NAME_MAX (255) must not fail only because of the suffix.
    const std::string folder = folder_of(target_);
    const std::string base = target_.substr(folder.size()).substr(0, 200);
    temp_ = folder + "." + base + ".tmp." + std::to_string(::getpid()) + "." + std::to_string(g_temp_counter.fetch_add(1));
    fd_ = ::open(temp_.c_str(), O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd_ < 0) fail("cannot create the output file", errno);
    struct stat st {};
    if (::stat(target_.c_str(), &st) == 0) ::fchmod(fd_, st.st_mode & 07777); // a replaced file keeps its permissions
}

OutputFile::~OutputFile() {
    delete buffer_;
    if (fd_ >= 0) ::close(fd_);
    if (!committed_) ::unlink(temp_.c_str());
}

void OutputFile::fail(const std::string& what, int err) const {
    throw Error(final_ + ": " + what + " (" + std::strerror(err) +
                "); the output was not written (a file already at this path is unchanged)");
}

int OutputFile::raw_write(std::uint64_t offset, const char* p, std::size_t n) {
    while (n > 0) {
        const ssize_t w = ::pwrite(fd_, p, n, off_t(offset));
        if (w < 0) {
            if (errno == EINTR) continue;
            return errno;
        }
        if (w == 0) return ENOSPC; // a regular file makes no progress only when the device is full
        p += w, n -= std::size_t(w), offset += std::uint64_t(w);
        if (offset > end_) end_ = offset;
    }
    return 0;
}

void OutputFile::write(const void* data, std::size_t n) {
    check_stream(); // bytes still buffered in the stream come first
    if (const int err = raw_write(end_, static_cast<const char*>(data), n)) fail("write failed", err);
}

void OutputFile::write_at(std::uint64_t offset, const void* data, std::size_t n) {
    check_stream();
    if (offset + n > end_) throw Error(final_ + ": internal error: patch beyond the written bytes");
    if (const int err = raw_write(offset, static_cast<const char*>(data), n)) fail("write failed", err);
}

void OutputFile::read_at(std::uint64_t offset, void* data, std::size_t n) {
    check_stream();
    auto* p = static_cast<char*>(data);
    while (n > 0) {
        const ssize_t r = ::pread(fd_, p, n, off_t(offset));
        if (r < 0 && errno == EINTR) continue;
        if (r <= 0) fail("cannot read back what was written", r < 0 ? errno : EIO);
        p += r, n -= std::size_t(r), offset += std::uint64_t(r);
    }
}

std::streambuf& OutputFile::stream_buffer() {
    if (!buffer_) buffer_ = new Buffer(*this);
    return *buffer_;
}

void OutputFile::check_stream() {
    if (!buffer_) return;
    buffer_->flush_now();
    if (buffer_->error()) fail("write failed", buffer_->error());
}

void OutputFile::commit(const std::function<void(const std::string&)>& verify) {
    check_stream();
    struct stat st {};
    if (::fstat(fd_, &st) != 0) fail("cannot stat the written file", errno);
    if (std::uint64_t(st.st_size) != end_)
        throw Error(final_ + ": the written file holds " + std::to_string(st.st_size) + " bytes, expected " + std::to_string(end_) +
                    "; nothing was written to " + final_);
    if (::fsync(fd_) != 0) fail("cannot flush the output to the disk", errno);
    const int fd = fd_;
    fd_ = -1;
    if (::close(fd) != 0) fail("cannot close the output", errno);
    if (verify) verify(temp_);
    if (std::rename(temp_.c_str(), target_.c_str()) != 0) fail("cannot rename the temporary output into place", errno);
    committed_ = true;
    // The rename itself is durable only once the folder is synced; a failure here cannot undo it.
    const std::string folder = folder_of(target_);
    const int dir = ::open(folder.empty() ? "." : folder.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (dir >= 0) {
        ::fsync(dir);
        ::close(dir);
    }
}

void write_file_atomically(const std::string& path, const std::string& bytes) {
    OutputFile f(path);
    f.write(bytes);
    f.commit();
}

void check_new_or_empty_folder(const std::string& dir, const std::string& what) {
    std::error_code ec;
    const std::filesystem::file_status st = std::filesystem::symlink_status(dir, ec);
    if (!std::filesystem::exists(st)) return;
    if (!std::filesystem::is_directory(st)) throw Error(what + " " + dir + ": exists and is not a folder; expected a new or empty folder");
    if (!std::filesystem::is_empty(dir, ec) || ec)
        throw Error(what + " " + dir + ": the folder is not empty; expected a new or empty folder");
}

void write_folder_atomically(const std::string& dir, const std::string& what, const std::function<void(const std::string& staging)>& fill) {
    namespace fs = std::filesystem;
    check_new_or_empty_folder(dir, what);
    const fs::path final_path = fs::absolute(fs::path(dir)).lexically_normal();
    // A new folder of our own beside it (mkdir fails on an existing name; the umask applies).
    std::string staging;
    for (int attempt = 0; staging.empty(); ++attempt) {
        const std::string name = (final_path.parent_path() / ("." + final_path.filename().string() + ".partial-" +
                                                              std::to_string(::getpid()) + "-" + std::to_string(attempt)))
                                     .string();
        if (::mkdir(name.c_str(), 0777) == 0)
            staging = name;
        else if (errno != EEXIST || attempt > 1000)
            throw Error(what + " " + dir + ": cannot create a folder beside it: " + std::strerror(errno));
    }
    try {
        fill(staging);
        check_new_or_empty_folder(dir, what);
        std::error_code ec;
        if (fs::exists(fs::symlink_status(dir, ec))) fs::remove(dir, ec); // empty (checked)
        fs::rename(staging, final_path, ec);
        if (ec) throw Error(what + " " + dir + ": cannot move the new folder into place: " + ec.message());
    } catch (...) {
        std::error_code ec;
        fs::remove_all(staging, ec);
        throw;
    }
}

} // namespace tprobe
