#include "command.hpp"
#include "print.hpp"

#include <tprobe/export.hpp>
#include <tprobe/volume_io.hpp>

#include <cstdio>
#include <memory>

namespace tprobe::cli {

Command add_export(CLI::App& app, Common&) {
    struct Settings {
        std::string in, out, precision = "float", basis = "tvec";
        bool quiet = false;
    };
    auto c = std::make_shared<Settings>();
    CLI::App* cmd = app.add_subcommand("export", "export a volume to the runtime's NanoVDB format (.nvdb)");
    cmd->add_option("volume", c->in, "input volume (.vdb)")->required();
    cmd->add_option("-o,--output", c->out, "output (.nvdb)")->required();
    cmd->add_option("--precision", c->precision, "float (default) or half")->check(CLI::IsMember({"float", "half"}));
    cmd->add_option("--basis", c->basis, "tvec (default: the 6 T-vector scalars), sh1 or all (T-vector plus SH L1)")
        ->check(CLI::IsMember({"tvec", "sh1", "all"}));
    cmd->add_flag("--quiet", c->quiet, "print nothing but errors");
    return {cmd, [c] {
                ExportOptions eo;
                eo.half = c->precision == "half";
                eo.sh1 = c->basis != "tvec";
                ExportStats xs;
                export_nanovdb(read_volume(c->in), c->out, eo, xs);
                if (!c->quiet)
                    std::printf("exported   %llu probes, %llu bytes (%.1f bytes per probe; payload %.1f), %s, exposure %g\nwrote      %s\n",
                                (unsigned long long)xs.probes, (unsigned long long)xs.bytes, double(xs.bytes) / double(xs.probes),
                                double(xs.payload_bytes) / double(xs.probes), eo.half ? "half" : "float", xs.exposure, c->out.c_str());
                return 0;
            }};
}

} // namespace tprobe::cli
