// Test helper: bake one of the shipped scenes at a given ray budget.
#pragma once

#include "cli_helpers.hpp"

#include <tprobe/bake.hpp>
#include <tprobe/scene.hpp>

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

} // namespace tprobe_test
