// Parsing and printing shared by the commands: X,Y,Z triples, durations, the progress bar, the
// accuracy table (Markdown, CSV or JSON), denoise options.
#pragma once

#include <tprobe/core/vec3.hpp>
#include <tprobe/denoise.hpp>
#include <tprobe/eval/compare.hpp>
#include <tprobe/eval/query.hpp>
#include <tprobe/output_paths.hpp>
#include <tprobe/probe_volume.hpp>
#include <tprobe/scene.hpp>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace tprobe::cli {

// A volume's light-group layers in one line: each group and its share of the valid probes' luma.
std::string layer_summary(const ProbeVolume& vol);

Vec3d parse_triple(const std::string& s, const char* what); // "X,Y,Z", finite; else tprobe::Error naming `what`
// A point: parse_triple within +-limits::kMaxCoordinate (what a ray may start from).
Vec3d parse_point(const std::string& s, const char* what);
// The scene of the volume at `volume_path`: `scene_path`, else the scene file the bake recorded;
// tprobe::Error naming the volume when it records none or that file is not here.
Scene load_volume_scene(const std::string& volume_path, const ProbeVolume& vol, const std::string& scene_path);
// The scene file and every file it read, as the inputs check_output_paths protects.
std::vector<NamedPath> scene_inputs(const std::string& scene_path, const Scene& scene);
std::string human_seconds(double s);
std::string strip_extension(const std::string& path);
void print_progress(std::uint64_t done, std::uint64_t total, std::uint64_t rays, double elapsed); // to stderr

// A progress bar on stderr for a long step ("reference", "render"), drawn only when stderr is a
// terminal and at most 4 times a second; finish() ends its line. callback() is what the library's
// progress parameters take: (units done, units in all).
class ProgressBar {
  public:
    ProgressBar(const char* what, bool quiet);
    std::function<void(std::uint64_t, std::uint64_t)> callback();
    void finish();
    ~ProgressBar() { finish(); }

  private:
    std::string what_;
    bool shown_ = false, drawn_ = false;
    double start_ = 0, last_ = -1;
};
void print_json(const nlohmann::json& j); // one line on stdout (strings escaped)
nlohmann::json rgb_json(const Vec3d& v);

void add_threads_option(CLI::App* cmd, int& threads);
// The denoiser's product options (DenoiseOptions without its Research switches).
void add_denoise_options(CLI::App* cmd, DenoiseOptions& d);
void print_denoise(const DenoiseStats& d);

// One row of compare's and compare-env's table.
struct TableRow {
    std::string label; // volume (raw/denoised) or environment map
    Basis basis;
    ErrorFigures f;
};
// format: md, csv or json; `spatial` adds the split at probe centres and between them.
void print_table(const std::vector<TableRow>& rows, const std::string& format, const char* label, bool spatial);

// One row of the glossy tables (compare-env --specular, compare --specular).
struct SpecularTableRow {
    std::string label;
    float roughness = 0;
    specular::Method method{};
    Basis stored{}; // the representation it reads, for its size
    ErrorFigures f;
};
void print_specular_table(const std::vector<SpecularTableRow>& rows, const std::string& format, const char* label);

} // namespace tprobe::cli
