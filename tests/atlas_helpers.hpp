// Test helper: brick-atlas bytes with a forged header (runtime_atlas.hpp), the checksum fixed.
#pragma once

#include <tprobe/runtime/runtime_atlas.hpp>

#include <cstring>
#include <string>

namespace tprobe_test {

// The header with `edit` applied (it may also change the bytes) and the checksum fixed, so that
// only the structural checks stand guard. (A copy made here rather than a parameter taken by
// value: GCC 12 warns, wrongly, that moving the returned parameter reads past its small-string
// buffer.)
template <typename Edit> std::string forge_atlas(const std::string& original, Edit&& edit) {
    std::string b = original;
    tprobe::rt::AtlasHeader h;
    std::memcpy(&h, b.data(), sizeof h);
    edit(h, b);
    std::memcpy(&b[0], &h, sizeof h);
    if (b.size() >= sizeof h) {
        h.checksum = tprobe::rt::detail::atlas_checksum(reinterpret_cast<const unsigned char*>(b.data()), b.size());
        std::memcpy(&b[0], &h, sizeof h);
    }
    return b;
}

} // namespace tprobe_test
