// tprobe's command line: one file per command (cmd_*.cpp). Each registers its options into a
// settings struct its runner owns; main() parses, runs the chosen command and turns every
// library error into one line on stderr and a non-zero exit status.
#pragma once

#include <CLI/CLI.hpp>

#include <functional>

namespace tprobe::cli {

// A subcommand's parser and what runs when the user chose it.
struct Command {
    CLI::App* app = nullptr;
    std::function<int()> run;
};

// Options several commands share.
struct Common {
    int threads = 0; // 0: all cores
};

Command add_bake(CLI::App& app, Common& common);
Command add_denoise(CLI::App& app, Common& common);
Command add_export(CLI::App& app, Common& common);
Command add_render(CLI::App& app, Common& common);
Command add_compare(CLI::App& app, Common& common);
Command add_compare_env(CLI::App& app, Common& common);
Command add_sweep(CLI::App& app, Common& common);
Command add_info(CLI::App& app, Common& common);
Command add_query(CLI::App& app, Common& common);
Command add_reference(CLI::App& app, Common& common);
Command add_merge(CLI::App& app, Common& common);
Command add_view(CLI::App& app, Common& common);

} // namespace tprobe::cli
