// Parsing and printing shared by the commands: X,Y,Z triples, durations, the progress bar, the
// accuracy table (Markdown, CSV or JSON), denoise options.
#pragma once

#include <tprobe/compare.hpp>
#include <tprobe/core/vec3.hpp>
#include <tprobe/denoise.hpp>
#include <tprobe/query.hpp>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cstdint>
#include <string>
#include <vector>

namespace tprobe::cli {

Vec3d parse_triple(const std::string& s, const char* what); // "X,Y,Z", finite; else tprobe::Error naming `what`
std::string human_seconds(double s);
std::string strip_extension(const std::string& path);
void print_progress(std::uint64_t done, std::uint64_t total, std::uint64_t rays, double elapsed); // to stderr
void print_json(const nlohmann::json& j); // one line on stdout (strings escaped)
nlohmann::json rgb_json(const Vec3d& v);

void add_threads_option(CLI::App* cmd, int& threads);
// The denoiser's options; `variance` is parsed into d.variance once the command line is read.
void add_denoise_options(CLI::App* cmd, DenoiseOptions& d, std::string& variance);
void print_denoise(const DenoiseStats& d);

// One row of compare's and compare-env's table.
struct TableRow {
    std::string label; // volume (raw/denoised) or environment map
    Basis basis;
    ErrorFigures f;
};
// format: md, csv or json; `spatial` adds the split at probe centres and between them.
void print_table(const std::vector<TableRow>& rows, const std::string& format, const char* label, bool spatial);

} // namespace tprobe::cli
