// Per-probe error of a raw and a denoised volume against a converged one, over the valid level-0
// probes whose final position has x above a bound (a room of a scene), matched by lattice point:
// relative RMS error of Y, how many probes are at Y = 0 raw, denoised and converged, and their mean Y.
//   bench_probe_error RAW.vdb DENOISED.vdb CONVERGED.vdb [--min-x X]
#include <tprobe/volume_io.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <limits>
#include <stdexcept>

using namespace tprobe;

int main(int argc, char** argv) {
    if (argc < 4) {
        std::fprintf(stderr, "usage: bench_probe_error RAW.vdb DENOISED.vdb CONVERGED.vdb [--min-x X]\n");
        return 2;
    }
    double min_x = -std::numeric_limits<double>::infinity();
    for (int i = 4; i + 1 < argc; i += 2)
        if (!std::strcmp(argv[i], "--min-x")) min_x = std::atof(argv[i + 1]);
    try {
        const ProbeVolume raw = read_volume(argv[1]), den = read_volume(argv[2]), ref = read_volume(argv[3]);
        if (den.probes.size() != raw.probes.size()) throw std::runtime_error("the denoised volume is not the raw one's");
        int n = 0, zero_raw = 0, zero_den = 0, zero_ref = 0, lit_left_dark = 0;
        double e_raw = 0, e_den = 0, s_ref = 0, y_ref = 0, y_ref_left_dark = 0;
        double var_y = 0, var_v = 0, e_v = 0; // the raw records' variances against their actual error
        double y_raw = 0, y_den = 0;          // mean luma: a filter that refuses bright taps darkens it
        int penumbra = 0, unshadowed = 0;     // probes that saw the emitters in penumbra, and unshadowed
        for (size_t i = 0; i < raw.probes.size(); ++i) {
            const ProbeRecord &p = raw.probes[i], &d = den.probes[i];
            if (!p.valid || p.level != 0 || !(raw.position(p).x > min_x)) continue;
            const long q = ref.find(0, p.i, p.j, p.k);
            if (q < 0 || !ref.probes[size_t(q)].valid) continue;
            const ProbeRecord& r = ref.probes[size_t(q)];
            ++n;
            zero_raw += p.t.Y == 0, zero_den += d.t.Y == 0, zero_ref += r.t.Y == 0;
            if (d.t.Y == 0 && r.t.Y > 0) ++lit_left_dark, y_ref_left_dark += r.t.Y;
            e_raw += (p.t.Y - r.t.Y) * (p.t.Y - r.t.Y);
            e_den += (d.t.Y - r.t.Y) * (d.t.Y - r.t.Y);
            const Vec3f dv = p.t.v - r.t.v;
            e_v += double(dot(dv, dv));
            var_y += std::max(0.0f, p.var_luma), var_v += p.var_v >= 0 ? p.var_v : p.var_t_only;
            s_ref += r.t.Y * r.t.Y, y_ref += r.t.Y, y_raw += p.t.Y, y_den += d.t.Y;
            penumbra += p.emitters_sampled, unshadowed += p.delta_emitters.Y > 0;
        }
        if (n == 0 || !(s_ref > 0)) throw std::runtime_error("no lit probe matched");
        std::printf("%d probes: relative RMS error of Y raw %.3f, denoised %.3f; Y = 0 raw %d, denoised %d, converged %d; "
                    "%d left at 0 that the converged bake lights (their mean Y %.3f, all probes' %.3f)\n",
                    n, std::sqrt(e_raw / s_ref), std::sqrt(e_den / s_ref), zero_raw, zero_den, zero_ref, lit_left_dark,
                    lit_left_dark ? y_ref_left_dark / lit_left_dark : 0.0, y_ref / n);
        // Calibration of the variance estimates (1 when they predict the raw error; the converged
        // bake's own error counts in the denominator, about 1/(its rays / raw rays) of it).
        std::printf("variance estimate / squared error of the raw probes: Y %.3f, v %.3f\n", var_y / e_raw, var_v / e_v);
        std::printf("mean Y: raw %.4f, denoised %.4f, converged %.4f\n", y_raw / n, y_den / n, y_ref / n);
        std::printf("raw probes that saw the emitters in penumbra %d, unshadowed %d\n", penumbra, unshadowed);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "bench_probe_error: %s\n", e.what());
        return 1;
    }
}
