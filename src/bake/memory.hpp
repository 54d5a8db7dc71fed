// tprobe: process memory readings (Linux /proc), for the bake summary and benchmarks.
#pragma once

#include "tprobe/bake.hpp" // peak_rss_bytes

#include <cstdint>

namespace tprobe {
std::uint64_t current_rss_bytes(); // VmRSS
void release_free_memory();        // malloc_trim: return freed heap pages to the system
} // namespace tprobe
