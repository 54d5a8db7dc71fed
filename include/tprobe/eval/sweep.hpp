// tprobe: the speed/accuracy trade. Bakes a scene at each setting (rays per probe, denoise on or
// off, uniform or variance-driven sampling), times each bake, and measures every representation's
// error against `tprobe reference` at one fixed set of evaluation points, as `compare` does.
#pragma once

#include "../denoise.hpp"
#include "../scene.hpp"
#include "compare.hpp"
#include "query.hpp"

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace tprobe {

struct SweepSettings {
    std::vector<std::uint32_t> rays{16, 32, 64, 128, 256, 512, 1024};
    std::vector<bool> denoise{false, true};
    std::vector<double> target_errors{0}; // 0: a uniform budget; > 0: --target-error with --rays as the cap
    double spacing = 0;                   // 0: the scene's
    EvalSettings eval;
    DenoiseOptions denoise_options;
};

struct SweepRow {
    std::uint32_t rays = 0;
    bool denoised = false;
    double target_error = 0;
    double seconds = 0; // placement + tracing (+ denoising): what the user waits for
    std::uint64_t samples = 0;
    Basis basis = kDefaultBasis;
    ErrorFigures error;
};

// Rows ordered by target error, rays, denoise, then basis. `log` (optional) hears one line per bake.
std::vector<SweepRow> sweep(const Scene& scene, const SweepSettings& s, const std::function<void(const std::string&)>& log = {});

std::string sweep_csv(const std::vector<SweepRow>& rows);
// Relative RMSE against bake seconds, log-log, one curve per representation, denoise setting and
// sampling mode, with the 5% and 2% lines.
std::string sweep_chart_svg(const std::vector<SweepRow>& rows, const std::string& title, bool at_centres = false);

// The fastest row of `basis` whose relative RMSE (overall, or at probe centres) is at most `limit`;
// nullptr if none reaches it.
// Writes DIR/sweep.csv, DIR/sweep.svg and DIR/sweep-centres.svg (each atomically), creating DIR;
// `name` titles the charts. Throws tprobe::Error naming the file that could not be written.
void write_sweep_files(const std::vector<SweepRow>& rows, const std::string& dir, const std::string& name);

const SweepRow* cheapest_reaching(const std::vector<SweepRow>& rows, Basis basis, double limit, bool at_centres = false);

} // namespace tprobe
