#include "tprobe/probe_volume.hpp"

#include "tprobe/error.hpp"

#include <algorithm>
#include <cstdint>
#include <vector>

namespace tprobe {

long ProbeVolume::find(int level, std::int32_t i, std::int32_t j, std::int32_t k) const {
    if (level < 0 || level >= levels) return -1;
    const auto first = probes.begin() + std::ptrdiff_t(level_begin(level)), last = probes.begin() + std::ptrdiff_t(level_end(level));
    auto it = std::lower_bound(first, last, 0, [&](const ProbeRecord& p, int) { return probe_less(p.i, p.j, p.k, i, j, k); });
    if (it == last || it->i != i || it->j != j || it->k != k) return -1;
    return long(it - probes.begin());
}

void ProbeVolume::sort() {
    if (levels < 1 || levels > kMaxLevels) throw Error("probe volume: " + std::to_string(levels) + " levels (expected 1 to " + std::to_string(kMaxLevels) + ")");
    // Sorting the records themselves moves 228-byte structs n log n times; sort small keys, then
    // put each record in its place once by following the permutation's cycles. (Levels and
    // coordinates are unique, so the order is the same as any sort by probe_less.)
    if (probes.size() > std::uint64_t(UINT32_MAX)) throw Error("probe volume: more than 2^32 probes");
    struct Key {
        std::uint8_t level;
        std::int32_t i, j, k;
        std::uint32_t index;
    };
    std::vector<Key> keys(probes.size());
    for (std::size_t n = 0; n < probes.size(); ++n) keys[n] = {probes[n].level, probes[n].i, probes[n].j, probes[n].k, std::uint32_t(n)};
    std::sort(keys.begin(), keys.end(), [](const Key& a, const Key& b) {
        if (a.level != b.level) return a.level < b.level;
        return probe_less(a.i, a.j, a.k, b.i, b.j, b.k);
    });
    // Position n takes the record now at keys[n].index.
    std::vector<std::uint32_t> from(probes.size());
    for (std::size_t n = 0; n < keys.size(); ++n) from[n] = keys[n].index;
    keys = std::vector<Key>();
    for (std::size_t start = 0; start < from.size(); ++start) {
        if (from[start] == start) continue;
        ProbeRecord held = probes[start];
        std::size_t at = start;
        while (from[at] != start) {
            const std::size_t next = from[at];
            probes[at] = probes[next];
            from[at] = std::uint32_t(at);
            at = next;
        }
        probes[at] = held;
        from[at] = std::uint32_t(at);
    }
    for (const ProbeRecord& p : probes)
        if (p.level >= levels) throw Error("probe volume: a probe of level " + std::to_string(p.level) + " in a volume of " + std::to_string(levels) + " levels");
    std::size_t n = 0;
    for (int l = 0; l <= kMaxLevels; ++l) {
        while (n < probes.size() && probes[n].level < l) ++n;
        level_start_[std::size_t(l)] = l >= levels ? probes.size() : n;
    }
}

} // namespace tprobe
