// The relighting options `query` and `export` share: --weights (light-group layers) and --sky (the
// environment's layer under another sky, from the volume's sky visibility).
#pragma once

#include <tprobe/probe_volume.hpp>

#include <CLI/CLI.hpp>

#include <string>

namespace tprobe::cli {

struct RelightSettings {
    std::string weights, sky;
    double sky_scale = 1, sky_rotation = 0; // degrees about +y
};
void add_relight_options(CLI::App* cmd, RelightSettings& s);
bool relights(const RelightSettings& s);
// The volume under the new sky (when --sky is given), then with the weights (when given); with
// keep_layers its layers stay, relit (layers.hpp).
ProbeVolume relight(const ProbeVolume& vol, const RelightSettings& s, bool keep_layers);

} // namespace tprobe::cli
