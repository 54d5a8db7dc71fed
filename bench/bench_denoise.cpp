// Error of raw and denoised volumes against `tprobe reference`, for several ray budgets, and the
// equal-error ray ratio (how many rays the raw bake needs to match the denoised one).
//   bench_denoise SCENE.json [--rays 16,32,64,128,256,512,1024] [--points 48] [--ref 8192] [--basis ahd]
#include <tprobe/bake.hpp>
#include <tprobe/compare.hpp>
#include <tprobe/denoise.hpp>
#include <tprobe/scene.hpp>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <sstream>
#include <string>
#include <vector>

using namespace tprobe;

int main(int argc, char** argv) {
    if (argc < 2) {
        std::fprintf(stderr, "usage: bench_denoise SCENE.json [--rays list] [--points P] [--ref S] [--basis NAME] [--spacing H]\n");
        return 2;
    }
    std::vector<std::uint32_t> rays{16, 32, 64, 128, 256, 512, 1024};
    EvalSettings es;
    es.points = 48;
    es.ref_samples = 8192;
    Basis basis = Basis::tvec_ahd;
    double spacing = 0;
    DenoiseOptions dm;
    for (int i = 2; i + 1 < argc; i += 2) {
        if (!std::strcmp(argv[i], "--rays")) {
            rays.clear();
            std::stringstream ss(argv[i + 1]);
            std::string t;
            while (std::getline(ss, t, ',')) rays.push_back(std::uint32_t(std::stoul(t)));
        } else if (!std::strcmp(argv[i], "--points")) es.points = std::stoul(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--ref")) es.ref_samples = std::stoull(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--basis")) basis = parse_basis(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--spacing")) spacing = std::stod(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--centres")) es.centres_only = std::stoi(argv[i + 1]) != 0;
        else if (!std::strcmp(argv[i], "--iterations")) dm.iterations = std::stoi(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--sigma-l")) dm.sigma_l = std::stof(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--sigma-v")) dm.sigma_v = std::stof(argv[i + 1]);
    }
    try {
        const Scene scene = load_scene(argv[1]);
        BakeOptions o;
        o.rays = rays.front();
        o.spacing = spacing;
        o = resolve_options(scene, o);
        es.bounces = o.bounces;
        BakeStats st0;
        const std::vector<EvalPoint> pts = make_eval_points(scene, bake(scene, o, st0), es);
        std::printf("scene %s, basis %s, %zu evaluation lookups, reference %llu samples each\n", argv[1], basis_name(basis), pts.size(),
                    (unsigned long long)es.ref_samples);
        std::printf("%8s %12s %16s %16s\n", "rays", "raw relRMSE", "denoised(meas.)", "denoised(seed)");
        std::vector<double> raw, den_m, den_s;
        for (std::uint32_t n : rays) {
            o.rays = n;
            BakeStats st;
            const ProbeVolume v = bake(scene, o, st);
            DenoiseOptions dsd = dm;
            dsd.variance = VarianceSource::seed;
            DenoiseStats s1, s2;
            raw.push_back(measure_error(v, basis, pts).rel_rmse);
            den_m.push_back(measure_error(denoise(v, dm, s1), basis, pts).rel_rmse);
            den_s.push_back(measure_error(denoise(v, dsd, s2), basis, pts).rel_rmse);
            std::printf("%8u %12.4f %16.4f %16.4f\n", n, raw.back(), den_m.back(), den_s.back());
            std::fflush(stdout);
        }
        // Equal-error ratio: the raw ray count (log-log interpolated) whose error equals the
        // denoised error at n rays; ">" when raw never gets that low within the sweep.
        std::printf("equal-error ray ratio (raw rays needed / denoised rays), measured variance:\n");
        for (size_t i = 0; i < rays.size(); ++i) {
            const double target = den_m[i];
            double need = -1;
            for (size_t j = 0; j + 1 < rays.size(); ++j)
                if (raw[j] >= target && raw[j + 1] <= target) {
                    const double t = (std::log(raw[j]) - std::log(target)) / (std::log(raw[j]) - std::log(raw[j + 1]));
                    need = std::exp(std::log(double(rays[j])) + t * (std::log(double(rays[j + 1])) - std::log(double(rays[j]))));
                    break;
                }
            if (raw.front() <= target) need = rays.front();
            if (need > 0) std::printf("  %u rays: %.1fx\n", rays[i], need / rays[i]);
            else std::printf("  %u rays: > %.1fx (raw at %u rays: %.4f)\n", rays[i], double(rays.back()) / rays[i], rays.back(), raw.back());
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "bench_denoise: %s\n", e.what());
        return 1;
    }
}
