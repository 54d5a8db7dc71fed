// tprobe runtime: read a .nvdb file from disk into the 32-byte aligned bytes that
// tprobe::rt::Volume::load() needs. Standard C++ only; engines with their own file system read
// the bytes themselves and copy them into an AlignedBytes (or any 32-byte aligned buffer).
#pragma once

#include "runtime.hpp"

#include <filesystem>
#include <fstream>
#include <string>
#include <system_error>

namespace tprobe::rt {

// Reads the whole file. Returns false, leaving `out` empty, when `path` is not a regular file or
// cannot be read in full; a true result says nothing about the contents (Volume::load checks them).
inline bool read_file(const std::string& path, AlignedBytes& out) {
    out = AlignedBytes();
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) return false;
    const std::uintmax_t n = std::filesystem::file_size(path, ec);
    if (ec || n > (std::uintmax_t(std::size_t(-1)) >> 2)) return false;
    std::ifstream f(path, std::ios::binary);
    if (!f) return false;
    AlignedBytes bytes(nullptr, std::size_t(n));
    if (n && !f.read(reinterpret_cast<char*>(bytes.data()), std::streamsize(n))) return false;
    if (f.peek() != std::ifstream::traits_type::eof()) return false; // grew while read
    out = std::move(bytes);
    return true;
}

} // namespace tprobe::rt
