#include "command.hpp"
#include "print.hpp"

#include <tprobe/error.hpp>
#include <tprobe/export.hpp>
#include <tprobe/volume_io.hpp>

#include <algorithm>
#include <cstdio>
#include <memory>

namespace tprobe::cli {
namespace {

int run_info(const std::string& path) {
    const ProbeVolume vol = read_volume(path);
    std::size_t valid = 0, relocated = 0;
    double ymax = 0;
    std::uint64_t samples = 0;
    for (const auto& p : vol.probes) {
        valid += p.valid;
        relocated += p.relocated;
        samples += p.samples;
        ymax = std::max(ymax, double(p.t.Y));
    }
    std::printf("%s\n", path.c_str());
    std::printf("  probes: %zu (%zu valid, %zu invalid, %zu relocated), spacing %g\n", vol.probes.size(), valid, vol.probes.size() - valid,
                relocated, vol.spacing);
    std::printf("  samples: %llu in all; largest Y %g W m^-2\n", (unsigned long long)samples, ymax);
    std::printf(
        "  payload per probe: T-vector 6 floats (7 with its zonal scalar, derived from ZH3's), SH L1 12, ZH3 15, SH L2 27, variances 2\n");
    if (!vol.layer_names.empty())
        std::printf("  light-group layers %s; each up to 184 bytes a probe in the .vdb (T-vector, SH L2, variance, exact parts where "
                    "non-zero)\n",
                    layer_summary(vol).c_str());
    if (!vol.sky_group.empty())
        std::printf("  sky visibility: the %s layer's sky, %d cells (%d bytes a probe), for relighting under another map (--sky)\n",
                    vol.sky_group.c_str(), kSkyCells, int(sizeof(SkyVisibility)));
    if (vol.levels > 1) {
        // Bytes per level as the runtime holds them: the level's index grid and its records, in a
        // half-precision export (tprobe export --precision half).
        ExportOptions eo;
        eo.half = true;
        ExportStats es;
        bool exported = true;
        try {
            export_nanovdb_bytes(vol, eo, es);
        } catch (const Error&) {
            exported = false; // no valid probe: nothing to export
        }
        std::printf("  levels: %d, spacing ratio %d\n", vol.levels, vol.level_ratio);
        for (int l = 0; l < vol.levels; ++l) {
            std::size_t lv = 0;
            for (std::size_t n = vol.level_begin(l); n < vol.level_end(l); ++n)
                lv += vol.probes[n].valid;
            std::printf("  level %d: spacing %g, %zu probes (%zu valid)", l, vol.spacing_at(l), vol.level_size(l), lv);
            if (exported) std::printf(", %llu bytes at runtime (half)", (unsigned long long)es.level_bytes[size_t(l)]);
            std::printf("\n");
        }
    }
    for (const auto& kv : vol.meta)
        std::printf("  %s: %s\n", kv.first.c_str(), kv.second.c_str());
    return 0;
}

} // namespace

Command add_info(CLI::App& app, Common&) {
    auto path = std::make_shared<std::string>();
    CLI::App* cmd = app.add_subcommand("info", "print what a volume holds");
    cmd->footer(R"(Probe counts, spacing, payload and every metadata entry (format and tool versions, units, decode,
bake settings, scene hash); with several levels, each level's spacing, probes and runtime bytes.)");

    cmd->add_option("volume", *path, "volume (.vdb)")->required();
    return {cmd, [path] { return run_info(*path); }};
}

} // namespace tprobe::cli
