#include "relight.hpp"

#include "options.hpp"

#include <tprobe/error.hpp>
#include <tprobe/image.hpp>
#include <tprobe/layers.hpp>
#include <tprobe/scene.hpp>

#include <memory>

namespace tprobe::cli {

void add_relight_options(CLI::App* cmd, RelightSettings& s) {
    cmd->add_option("--weights", s.weights,
                    "relight from the volume's light-group layers (bake --layers): NAME=W,... scales group NAME's light by W (the "
                    "others 1)");
    cmd->add_option("--sky", s.sky,
                    "relight the environment's layer under this equirectangular map (.hdr or .exr) instead of the sky it was baked "
                    "under, from the volume's sky visibility (bake --sky-visibility of a scene with an environment; docs/relighting.md)");
    cmd->add_option("--sky-scale", s.sky_scale, "--sky: radiance scale of the map (default 1)")->check(number_in(0, 1e12));
    cmd->add_option("--sky-rotation", s.sky_rotation, "--sky: the map's rotation about +y in degrees (default 0)")
        ->check(number_in(-360, 360));
}

bool relights(const RelightSettings& s) {
    return !s.weights.empty() || !s.sky.empty();
}

ProbeVolume relight(const ProbeVolume& vol, const RelightSettings& s, bool keep_layers) {
    ProbeVolume out = vol;
    if (!s.sky.empty()) {
        Environment env;
        env.kind = Environment::Kind::map;
        env.map = std::make_shared<Image>(load_image(s.sky));
        env.scale = float(s.sky_scale);
        env.rotation = float(s.sky_rotation * 3.14159265358979323846 / 180.0);
        out = relight_sky(out, sky_cells(env));
    }
    if (!s.weights.empty()) out = relight_layers(out, parse_layer_weights(s.weights, out.layer_names), keep_layers);
    return out;
}

} // namespace tprobe::cli
