// tprobe: the one error type thrown inside the library and caught once in the CLI's main.
#pragma once

#include <stdexcept>
#include <string>

namespace tprobe {

struct Error : std::runtime_error {
    explicit Error(const std::string& what) : std::runtime_error(what) {}
};

// A bake stopped on request (SIGINT/SIGTERM); the message says what was saved and how to resume.
struct Interrupted : Error {
    explicit Interrupted(const std::string& what) : Error(what) {}
};

} // namespace tprobe
