// Test helper: bake one of the shipped scenes at a given ray budget.
#pragma once

#include "cli_helpers.hpp"

#include <tprobe/bake.hpp>
#include <tprobe/scene.hpp>

#include <memory>
#include <string>

namespace tprobe_test {

// Bakes s with the scene's settings under the fields of o that are set; the stats if asked.
inline tprobe::ProbeVolume bake_resolved(const tprobe::Scene& s, const tprobe::BakeOptions& o, tprobe::BakeStats* stats = nullptr) {
    tprobe::BakeStats st;
    tprobe::ProbeVolume v = tprobe::bake(s, tprobe::resolve_options(s, o), st);
    if (stats) *stats = st;
    return v;
}

inline tprobe::ProbeVolume bake_shipped(const std::string& scene_rel, std::uint32_t rays, std::uint64_t seed = ~0ull) {
    const tprobe::Scene s = tprobe::load_scene(source_path(scene_rel));
    tprobe::BakeOptions o;
    o.rays = rays;
    o.seed = seed;
    return bake_resolved(s, o);
}

// A box room with every light type the integrator handles: an emissive quad (one-sided), a sun
// disc, a point light, a spot light with a soft edge, and an environment map through the open side.
inline tprobe::Scene every_light_scene() {
    using namespace tprobe;
    Scene s = parse_scene(R"({"materials": {"wall": {"albedo": [0.7, 0.6, 0.5]}, "red": {"albedo": [0.8, 0.1, 0.1], "two_sided": true},
            "lamp": {"albedo": 0.2, "emission": [6, 5, 4]}},
        "objects": [{"type": "quad", "corner": [-2, 0, 2], "u": [4, 0, 0], "v": [0, 0, -4], "material": "wall"},
                    {"type": "quad", "corner": [-2, 0, -2], "u": [4, 0, 0], "v": [0, 3, 0], "material": "wall"},
                    {"type": "quad", "corner": [-2, 0, 2], "u": [0, 0, -4], "v": [0, 3, 0], "material": "red"},
                    {"type": "quad", "corner": [-0.5, 2.9, -0.5], "u": [1, 0, 0], "v": [0, 0, 1], "material": "lamp"},
                    {"type": "box", "min": [0.2, 0, 0.2], "max": [0.9, 0.8, 0.9], "material": "wall"}],
        "lights": [{"type": "directional", "direction": [-0.4, -1, -0.3], "irradiance": [3, 3, 2.5], "angular_radius_deg": 0.27},
                   {"type": "point", "position": [-1, 1.5, 1], "intensity": [4, 4, 4]},
                   {"type": "spot", "position": [1, 2.5, -1], "direction": [0, -1, 0.2], "intensity": [9, 8, 7], "outer_angle_deg": 40, "inner_angle_deg": 25}],
        "environment": {"type": "constant", "radiance": 1.0},
        "probes": {"spacing": 0.5}})",
                          "every-light.json", "./");
    s.env.kind = Environment::Kind::map;
    s.env.map = std::make_shared<Image>();
    s.env.map->width = 64;
    s.env.map->height = 32;
    Rng pix(11);
    for (int i = 0; i < 64 * 32; ++i) {
        const float bright = i % 97 == 0 ? 40.0f : 1.0f; // a few hot pixels, so sampling matters
        s.env.map->pixels.push_back(Vec3f{bright * pix.next_float(), bright * pix.next_float(), bright * pix.next_float()});
    }
    return s;
}

// every_light_scene in four groups: the sun (its default group), the point light and the emissive
// quad sharing "lamp", the spot in "spot", the environment map (its default).
inline tprobe::Scene grouped_light_scene();
// grouped_light_scene() baked once per test run with its layers, at 16 rays.
inline const tprobe::ProbeVolume& grouped_layered_volume() {
    static const tprobe::ProbeVolume v = [] {
        tprobe::BakeOptions o;
        o.rays = 16;
        o.layers = true;
        return bake_resolved(grouped_light_scene(), o);
    }();
    return v;
}
inline tprobe::Scene grouped_light_scene() {
    tprobe::Scene s = every_light_scene();
    s.lights[1].group = "lamp";
    s.lights[2].group = "spot";
    for (tprobe::Material& m : s.materials)
        if (m.name == "lamp") m.group = "lamp";
    tprobe::assign_light_groups(s);
    return s;
}

} // namespace tprobe_test
