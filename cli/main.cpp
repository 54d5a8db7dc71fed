// tprobe command line: parses options into each command's settings (cmd_*.cpp), calls the
// library, prints. Every library error and every bad option arrives here and leaves as one line
// on stderr and exit status 1 (2 for anything unexpected, 130 for an interrupted bake).
#include "command.hpp"
#include "options.hpp"

#include <tprobe/error.hpp>
#include <tprobe/threads.hpp>
#include <tprobe/version.hpp>

#include <CLI/CLI.hpp>

#include <cstdio>
#include <exception>
#include <memory>
#include <string>
#include <vector>

int main(int argc, char** argv) {
    using namespace tprobe;
    CLI::App app{"tprobe: a light-probe irradiance baker storing T-vectors (see README.md)", "tprobe"};
    app.require_subcommand(1);
    app.set_version_flag("--version",
                         std::string("tprobe ") + tool_version() + " (volume format " + std::to_string(kVolumeFormatVersion) + ")");
    cli::Common common;
    app.add_option("--threads", common.threads, "worker threads (default: all cores)")->check(cli::whole_in(0, 4096));
    const std::vector<cli::Command> commands{
        cli::add_bake(app, common),    cli::add_denoise(app, common),     cli::add_export(app, common), cli::add_render(app, common),
        cli::add_compare(app, common), cli::add_compare_env(app, common), cli::add_sweep(app, common),  cli::add_info(app, common),
        cli::add_query(app, common),   cli::add_reference(app, common),   cli::add_merge(app, common),  cli::add_view(app, common)};
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        // CLI11 prints the message; --help and --version exit 0, every bad option 1 (as any bad input).
        return app.exit(e) == 0 ? 0 : 1;
    }
    try {
        const ThreadLimit limit(common.threads);
        for (const cli::Command& c : commands)
            if (*c.app) return c.run();
    } catch (const Interrupted& e) {
        std::fprintf(stderr, "\ntprobe: %s\n", e.what());
        return 130;
    } catch (const Error& e) {
        std::fprintf(stderr, "tprobe: %s\n", e.what());
        return 1;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "tprobe: unexpected error: %s\n", e.what());
        return 2;
    }
    return 0;
}
