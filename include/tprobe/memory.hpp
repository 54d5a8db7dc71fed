// tprobe: process memory readings (Linux /proc), for the bake summary and benchmarks.
#pragma once

#include <cstdint>

namespace tprobe {
std::uint64_t current_rss_bytes(); // VmRSS
std::uint64_t peak_rss_bytes();    // VmHWM
void release_free_memory();        // malloc_trim: return freed heap pages to the system
} // namespace tprobe
