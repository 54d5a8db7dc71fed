#include "io/input_file.hpp"

#include "tprobe/error.hpp"

#include <filesystem>

namespace tprobe {

void require_regular_file(const std::string& path, const std::string& what) {
    std::error_code ec;
    const auto st = std::filesystem::status(path, ec);
    if (ec || !std::filesystem::exists(st)) throw Error(path + ": cannot open " + what + " (no such file)");
    if (!std::filesystem::is_regular_file(st))
        throw Error(path + ": not a regular file (expected " + what + "; directories, devices and pipes are refused)");
}

} // namespace tprobe
