// tprobe: each probe's sky visibility (probe_volume.hpp's SkyVisibility), traced at the end of a
// layered bake of a scene with an environment.
#pragma once

#include "tprobe/probe_volume.hpp"
#include "tprobe/scene.hpp"
#include "trace/tracer.hpp"

namespace tprobe {

// The centre of sky cell `cell` (probe_volume.hpp's SkyVisibility), and the cell a direction is in.
Vec3f sky_cell_direction(int cell);
int sky_cell_of(const Vec3f& unit);

// Sets vol.sky_group, sky_cells (the scene's environment) and sky_pool (one entry per layer slot:
// one ray a cell, through its centre, from the probe's final position)
// when the volume has layers and the scene a non-black environment; clears them otherwise.
void compute_sky_visibility(ProbeVolume& vol, const Scene& scene, const Tracer& tracer);

} // namespace tprobe
