#include "options.hpp"

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace tprobe::cli {

namespace {

std::string text_of(double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%.10g", v);
    return b;
}

std::string range_text(const std::string& lo, const std::string& hi, bool lo_open) {
    return std::string(lo_open ? "(" : "[") + lo + ", " + hi + "]";
}

// strtoull/strtoll accept leading spaces, a sign and hexadecimal prefixes; an option does not.
bool digits_only(const std::string& s, bool allow_minus) {
    if (s.empty()) return false;
    size_t i = allow_minus && s[0] == '-' ? 1 : 0;
    if (i == s.size()) return false;
    for (; i < s.size(); ++i)
        if (s[i] < '0' || s[i] > '9') return false;
    return true;
}

} // namespace

CLI::Validator number_in(double lo, double hi, bool lo_open) {
    const std::string range = range_text(text_of(lo), text_of(hi), lo_open);
    return CLI::Validator(
        [lo, hi, lo_open, range](std::string& s) -> std::string {
            char* end = nullptr;
            errno = 0;
            const double v = std::strtod(s.c_str(), &end);
            if (s.empty() || end != s.c_str() + s.size() || std::isspace(static_cast<unsigned char>(s[0])))
                return "expected a number in " + range + ", got '" + s + "'";
            if (!std::isfinite(v) || errno == ERANGE) return "expected a finite number in " + range + ", got '" + s + "'";
            if (v < lo || v > hi || (lo_open && v == lo)) return "expected a number in " + range + ", got " + s;
            return {};
        },
        "in " + range);
}

CLI::Validator whole_in(std::uint64_t lo, std::uint64_t hi) {
    const std::string range = range_text(std::to_string(lo), std::to_string(hi), false);
    return CLI::Validator(
        [lo, hi, range](std::string& s) -> std::string {
            if (!digits_only(s, false)) return "expected a whole number in " + range + ", got '" + s + "'";
            errno = 0;
            const unsigned long long v = std::strtoull(s.c_str(), nullptr, 10);
            if (errno == ERANGE || v < lo || v > hi) return "expected a whole number in " + range + ", got " + s;
            return {};
        },
        "in " + range);
}

CLI::Validator integer_in(long long lo, long long hi) {
    const std::string range = range_text(std::to_string(lo), std::to_string(hi), false);
    return CLI::Validator(
        [lo, hi, range](std::string& s) -> std::string {
            if (!digits_only(s, true)) return "expected a whole number in " + range + ", got '" + s + "'";
            errno = 0;
            const long long v = std::strtoll(s.c_str(), nullptr, 10);
            if (errno == ERANGE || v < lo || v > hi) return "expected a whole number in " + range + ", got " + s;
            return {};
        },
        "in " + range);
}

} // namespace tprobe::cli
