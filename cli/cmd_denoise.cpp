#include "command.hpp"
#include "print.hpp"

#include <tprobe/denoise.hpp>
#include <tprobe/output_paths.hpp>
#include <tprobe/volume_io.hpp>

#include <cstdio>
#include <memory>

namespace tprobe::cli {

Command add_denoise(CLI::App& app, Common& common) {
    struct Settings {
        std::string in, out;
        DenoiseOptions dn;
        bool quiet = false;
    };
    auto c = std::make_shared<Settings>();
    CLI::App* cmd = app.add_subcommand("denoise", "spatially denoise a volume (SVGF-style a-trous across probes)");
    cmd->footer(R"(A-trous filter across probes (include/tprobe/denoise.hpp); needs no scene, since the visibility
between neighbours is stored in the volume. The exact part of each probe (delta lights, and
emitters seen unshadowed) stays out of the filter and is added back. Edge-stopping compares
neighbours in standard errors of their luma (--sigma-l) and direction (--sigma-v), and the
geometry term (--sigma-g) their surroundings. What each option trades: docs/denoising.md.)");

    cmd->add_option("volume", c->in, "input volume (.vdb)")->required();
    cmd->add_option("-o,--output", c->out, "output volume (.vdb)")->required();
    add_threads_option(cmd, common.threads);
    cmd->add_flag("--quiet", c->quiet, "print nothing but errors");
    add_denoise_options(cmd, c->dn);
    return {cmd, [c] {
                const DenoiseOptions& dn = c->dn;
                check_denoise_options(dn);
                check_output_paths({{c->in, "the volume"}}, {{c->out, "--output"}});
                DenoiseStats ds;
                const ProbeVolume vol = denoise(read_volume(c->in), dn, ds);
                write_volume(vol, c->out);
                if (!c->quiet) {
                    print_denoise(ds);
                    std::printf("wrote      %s\n", c->out.c_str());
                }
                return 0;
            }};
}

} // namespace tprobe::cli
