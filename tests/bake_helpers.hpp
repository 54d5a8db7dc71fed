// Test helper: bake one of the shipped scenes at a given ray budget.
#pragma once

#include "cli_helpers.hpp"

#include <tprobe/bake.hpp>
#include <tprobe/scene.hpp>

#include <string>

namespace tprobe_test {

inline tprobe::ProbeVolume bake_shipped(const std::string& scene_rel, std::uint32_t rays, std::uint64_t seed = ~0ull) {
    const tprobe::Scene s = tprobe::load_scene(source_path(scene_rel));
    tprobe::BakeOptions o;
    o.rays = rays;
    o.seed = seed;
    o = tprobe::resolve_options(s, o);
    tprobe::BakeStats st;
    return tprobe::bake(s, o, st);
}

} // namespace tprobe_test
