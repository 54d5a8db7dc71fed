// tprobe: the one error type thrown inside the library and caught once in the CLI's main.
#pragma once

#include <stdexcept>
#include <string>

namespace tprobe {

struct Error : std::runtime_error {
    explicit Error(const std::string& what) : std::runtime_error(what) {}
};

} // namespace tprobe
