#include "atomic_file.hpp"

#include "tprobe/error.hpp"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <unistd.h>

namespace tprobe {

AtomicFile::AtomicFile(std::string final_path) : final_(std::move(final_path)) {
    temp_ = final_ + ".tmp." + std::to_string(::getpid());
}

AtomicFile::~AtomicFile() {
    if (!committed_) std::remove(temp_.c_str());
}

void AtomicFile::commit() {
    const int fd = ::open(temp_.c_str(), O_RDONLY);
    if (fd < 0) throw Error(final_ + ": output was not written (" + std::strerror(errno) + ")");
    ::fsync(fd);
    ::close(fd);
    if (std::rename(temp_.c_str(), final_.c_str()) != 0)
        throw Error(final_ + ": cannot rename temporary output into place (" + std::strerror(errno) + ")");
    committed_ = true;
}

} // namespace tprobe
