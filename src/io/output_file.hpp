// tprobe (internal): the one way an output reaches the disk.
//
// Bytes go to a temporary file beside the file the final path names (links followed; a device,
// FIFO or folder there is refused, tprobe/output_paths.hpp), in its folder so that rename(2) is
// atomic, through pwrite(2) calls whose every result is checked. commit() checks the file's size against what was
// written, fsyncs and closes it (each checked), runs the caller's verification of the finished
// temporary, renames it over the final name and fsyncs the folder. Any failure throws
// tprobe::Error naming the final path and the operating system's reason ("No space left on
// device", "File too large"); the destructor then removes the temporary, so a file that was at
// the final name before is left as it was.
#pragma once

#include <cstdint>
#include <functional>
#include <streambuf>
#include <string>

namespace tprobe {

class OutputFile {
  public:
    explicit OutputFile(std::string final_path); // creates the temporary; throws on failure
    ~OutputFile();                               // removes the temporary unless commit() succeeded
    OutputFile(const OutputFile&) = delete;
    OutputFile& operator=(const OutputFile&) = delete;

    const std::string& path() const { return final_; }
    const std::string& temp_path() const { return temp_; }

    // Appends at the end of what was written so far.
    void write(const void* data, std::size_t n);
    void write(const std::string& bytes) { write(bytes.data(), bytes.size()); }
    // Overwrites bytes already written (a header patched after the body).
    void write_at(std::uint64_t offset, const void* data, std::size_t n);
    // Reads back bytes already written (for checksums over what is really in the file).
    void read_at(std::uint64_t offset, void* data, std::size_t n);
    std::uint64_t size() const { return end_; }

    // A buffered, seekable stream buffer over the same file, for libraries that write to a
    // std::ostream and seek back to patch offsets (OpenVDB's archive writer). Its write errors are
    // held, not thrown; call check_stream() after the library returns.
    std::streambuf& stream_buffer();
    void check_stream();

    // `verify` gets the temporary's path after it is complete and synced, before the rename.
    void commit(const std::function<void(const std::string& temp_path)>& verify = {});

    [[noreturn]] void fail(const std::string& what, int err) const;

  private:
    class Buffer;
    int raw_write(std::uint64_t offset, const char* p, std::size_t n); // 0 or errno
    std::string final_, target_, temp_;                                // the path given, the file it names (links followed), the temporary
    int fd_ = -1;
    std::uint64_t end_ = 0;
    bool committed_ = false;
    Buffer* buffer_ = nullptr;
};

// Writes `text` (or bytes) to `path` through an OutputFile.
void write_file_atomically(const std::string& path, const std::string& bytes);

// A folder an export may fill: absent, or an empty folder (replaced by the new one). Throws
// tprobe::Error "<what> <dir>: ..." otherwise.
void check_new_or_empty_folder(const std::string& dir, const std::string& what);

// A folder written whole or not at all: `fill` writes every file into a new folder of our own
// beside `dir` (its path is fill's argument), which is then renamed to `dir` (an empty folder
// there is replaced). `dir` must be new or empty before and after (check_new_or_empty_folder).
// On any failure the new folder is removed and nothing is left at `dir`; errors name `what dir`.
void write_folder_atomically(const std::string& dir, const std::string& what, const std::function<void(const std::string& staging)>& fill);

} // namespace tprobe
