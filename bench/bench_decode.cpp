// Nanoseconds per decode_ratio() for each decode, on 4096 random (u, N, z) with |u| uniform in
// [0, 1] and z uniform in its admissible range (tvector.hpp); one thread, median of 7 runs. The
// decode is the part of a runtime lookup that depends on the representation.
//   bench_decode
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <random>
#include <tprobe/core/sampling.hpp>
#include <tprobe/core/tvector.hpp>
#include <vector>
using namespace tprobe;
int main() {
    // Inputs precomputed so that the loop times the decode alone.
    std::mt19937 g(1);
    std::uniform_real_distribution<float> u(0, 1);
    const int n = 4096;
    std::vector<Vec3f> us(n), ns(n);
    std::vector<float> zs(n);
    for (int i = 0; i < n; ++i) {
        float r = u(g);
        us[i] = uniform_sphere(u(g), u(g)) * r;
        ns[i] = uniform_sphere(u(g), u(g));
        zs[i] = 0.5f * (3 * r * r - 1) + u(g) * (1 - 0.5f * (3 * r * r - 1));
    }
    for (int di = 0; di < kDecodeCount; ++di) {
        const Decode d = Decode(di);
        std::vector<double> runs;
        float sink = 0;
        for (int r = 0; r < 7; ++r) {
            auto t0 = std::chrono::steady_clock::now();
            for (int k = 0; k < 2000; ++k)
                for (int i = 0; i < n; ++i)
                    sink += decode_ratio(d, us[i], ns[i], zs[i]);
            runs.push_back(std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count() / (2000.0 * n));
        }
        std::sort(runs.begin(), runs.end());
        std::printf("%-12s %.2f ns per decode (median of 7)\n", decode_name(d), runs[3]);
        if (sink == 12345.678f) std::printf(" ");
    }
}
