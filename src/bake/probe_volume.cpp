#include "tprobe/probe_volume.hpp"

#include <algorithm>

namespace tprobe {

long ProbeVolume::find(std::int32_t i, std::int32_t j, std::int32_t k) const {
    auto it = std::lower_bound(probes.begin(), probes.end(), 0, [&](const ProbeRecord& p, int) {
        return probe_less(p.i, p.j, p.k, i, j, k);
    });
    if (it == probes.end() || it->i != i || it->j != j || it->k != k) return -1;
    return long(it - probes.begin());
}

void ProbeVolume::sort() {
    std::sort(probes.begin(), probes.end(), [](const ProbeRecord& a, const ProbeRecord& b) {
        return probe_less(a.i, a.j, a.k, b.i, b.j, b.k);
    });
}

} // namespace tprobe
