#include "command.hpp"
#include "options.hpp"
#include "print.hpp"
#include "relight.hpp"

#include <tprobe/error.hpp>
#include <tprobe/eval/query.hpp>
#include <tprobe/layers.hpp>
#include <tprobe/volume_io.hpp>

#include <cstdio>
#include <memory>

namespace tprobe::cli {

namespace {
std::string basis_list() {
    std::string s;
    for (Basis b : all_bases())
        s += (s.empty() ? "" : ", ") + std::string(basis_name(b)) + (b == kDefaultBasis ? " (default)" : "");
    return s + ", or all";
}
} // namespace

Command add_query(CLI::App& app, Common&) {
    struct Settings {
        std::string volume, at, normal = "0,1,0", basis = basis_name(kDefaultBasis);
        RelightSettings relit;
        bool json = false, no_visibility = false, no_backface = false;
        LookupOptions lookup; // the runtime header's defaults, so both give the same answer
    };
    auto c = std::make_shared<Settings>();
    CLI::App* cmd = app.add_subcommand("query", "irradiance at a point from a baked volume, by the runtime header's own lookup");
    cmd->footer(R"(RGB irradiance (W m^-2) at a point by the runtime's lookup: the surrounding probes' trilinear x
backface x visibility weights, renormalised over the valid ones (docs/visibility.md), and which
probes answered.)");

    cmd->add_option("volume", c->volume, "volume (.vdb)")->required();
    cmd->add_option("--at", c->at, "point X,Y,Z")->required();
    cmd->add_option("--normal", c->normal, "surface normal X,Y,Z (default 0,1,0)");
    cmd->add_option("--basis", c->basis, "representation and decode: " + basis_list());
    cmd->add_flag("--json", c->json, "print JSON");
    add_relight_options(cmd, c->relit);
    cmd->add_option("--normal-bias", c->lookup.normal_bias,
                    "move the point this many spacings along the normal (default 0.25, as the runtime)")
        ->check(number_in(0, 4));
    cmd->add_flag("--no-backface", c->no_backface, "do not weight down probes behind the surface");
    cmd->add_flag("--no-visibility", c->no_visibility, "ignore which probes see the point (light leaks through walls; for comparison)");
    return {
        cmd, [c] {
            ProbeVolume vol = read_volume(c->volume);
            if (relights(c->relit)) vol = relight(vol, c->relit, false);
            const Vec3d p = parse_point(c->at, "--at"), n = parse_triple(c->normal, "--normal");
            if (!(length(n) > 0)) throw Error("--normal: expected a non-zero vector, got '" + c->normal + "'");
            LookupOptions lookup = c->lookup;
            lookup.visibility = !c->no_visibility;
            lookup.backface_weight = !c->no_backface;
            std::vector<Basis> bases;
            if (c->basis == "all")
                bases = all_bases();
            else
                bases.push_back(parse_basis(c->basis));
            nlohmann::json irradiance = nlohmann::json::object();
            for (Basis b : bases) {
                const Vec3d e(query_irradiance(vol, p, n, b, lookup));
                if (c->json)
                    irradiance[basis_name(b)] = rgb_json(e);
                else
                    std::printf("%-14s %.6g %.6g %.6g\n", basis_name(b), e.x, e.y, e.z);
            }
            const Blend blend = blend_at(vol, p, n, lookup);
            const char* how = blend.hidden ? "hidden" : blend.fallback ? "fallback" : "cell";
            if (c->json) {
                print_json(
                    {{"at", rgb_json(p)}, {"normal", rgb_json(n)}, {"irradiance", irradiance}, {"probes", blend.probes}, {"lookup", how}});
            } else {
                std::printf("lookup         %d probes (%s)\n", blend.probes,
                            blend.hidden     ? "hidden: no probe nearby sees the point, visibility ignored"
                            : blend.fallback ? "fallback: the visible probes within 1.5 spacings blended in"
                                             : "the cell's visible probes");
            }
            return 0;
        }};
}

} // namespace tprobe::cli
