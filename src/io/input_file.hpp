// tprobe: the one check every input file passes before it is read.
#pragma once

#include <string>

namespace tprobe {

// Throws tprobe::Error naming `path` unless it is an existing regular file: a directory gives a
// confusing parse error, and a device or FIFO (/dev/zero, a pipe) would be read forever.
// `what` says what was expected there ("OBJ file", "volume", ...).
void require_regular_file(const std::string& path, const std::string& what);

} // namespace tprobe
