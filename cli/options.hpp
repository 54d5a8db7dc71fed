// Option validators that read the option's own text before CLI11 converts it: a number must be
// finite and inside its range (CLI::Range lets NaN through, since every comparison with NaN is
// false), a whole number takes no sign or fraction (CLI11 turns "-1" into 2^64 - 1 for an
// unsigned option), and the range is printed as people write it ("1e+12", not 309 digits).
#pragma once

#include <tprobe/limits.hpp>

#include <CLI/CLI.hpp>

#include <cstdint>
#include <string>

namespace tprobe::cli {

// A finite number in [lo, hi] (with lo_open, in (lo, hi]).
CLI::Validator number_in(double lo, double hi, bool lo_open = false);
// A whole number in [lo, hi], digits only.
CLI::Validator whole_in(std::uint64_t lo, std::uint64_t hi);
// A signed whole number in [lo, hi].
CLI::Validator integer_in(long long lo, long long hi);

// The largest seed an option takes: 2^64 - 2 (2^64 - 1 means "the scene's" inside the library).
constexpr std::uint64_t kMaxSeed = ~std::uint64_t(0) - 1;

} // namespace tprobe::cli
