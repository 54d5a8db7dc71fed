#include "bake/memory.hpp"

#include <cstdio>
#include <cstring>
#include <malloc.h>

namespace tprobe {

namespace {
std::uint64_t read_status_kb(const char* key) {
    std::FILE* f = std::fopen("/proc/self/status", "r");
    if (!f) return 0;
    char line[256];
    std::uint64_t kb = 0;
    const size_t n = std::strlen(key);
    while (std::fgets(line, sizeof line, f))
        if (std::strncmp(line, key, n) == 0) {
            std::sscanf(line + n, " %llu", reinterpret_cast<unsigned long long*>(&kb));
            break;
        }
    std::fclose(f);
    return kb * 1024;
}
} // namespace

std::uint64_t current_rss_bytes() {
    return read_status_kb("VmRSS:");
}
std::uint64_t peak_rss_bytes() {
    return read_status_kb("VmHWM:");
}
void release_free_memory() {
    malloc_trim(0);
}

} // namespace tprobe
