#include "tprobe/probe_volume.hpp"

#include "tprobe/error.hpp"

#include <algorithm>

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
    std::sort(probes.begin(), probes.end(), [](const ProbeRecord& a, const ProbeRecord& b) {
        if (a.level != b.level) return a.level < b.level;
        return probe_less(a.i, a.j, a.k, b.i, b.j, b.k);
    });
    for (const ProbeRecord& p : probes)
        if (p.level >= levels) throw Error("probe volume: a probe of level " + std::to_string(p.level) + " in a volume of " + std::to_string(levels) + " levels");
    std::size_t n = 0;
    for (int l = 0; l <= kMaxLevels; ++l) {
        while (n < probes.size() && probes[n].level < l) ++n;
        level_start_[std::size_t(l)] = l >= levels ? probes.size() : n;
    }
}

} // namespace tprobe
