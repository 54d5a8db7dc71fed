// tprobe: relighting a baked volume from its light-group layers (BakeOptions::layers). A probe's
// T-vector, SH and exact parts are linear in the light, so a light group whose intensity is
// scaled by w contributes w times its layer: the blend sum_g w_g layer_g is the probe under the
// new intensities, from one bake. Only the decode that follows is non-linear.
#pragma once

#include "probe_volume.hpp"
#include "scene.hpp"

#include <string>
#include <vector>

namespace tprobe {

// The volume with each probe's payload replaced by the blend of its layers with `weights` (one
// per ProbeVolume::layer_names entry, each finite): t, sh, delta and delta_emitters are
// sum_g w_g layer_g, the ZH3 zonal term is rebuilt from the blended SH (as the bake builds it),
// and the luma variance is sum_g w_g^2 Var_g (the layers' covariance left out: they share their
// paths). The result has no layers; every other field is the volume's. Throws tprobe::Error when
// the volume has no layers or the weights do not match them.
// With keep_layers the result keeps its layers, each scaled by its weight (their sum is still the
// payload): an export that stores layers for the runtime stores them relit.
ProbeVolume relight_layers(const ProbeVolume& vol, const std::vector<double>& weights, bool keep_layers = false);

// "NAME=W,NAME=W,...": weights by layer name (each named once), the layers not named 1. Throws
// tprobe::Error naming the entry that is not a layer of `names` or not a finite number.
std::vector<double> parse_layer_weights(const std::string& text, const std::vector<std::string>& names);

// An environment's radiance cell by cell (probe_volume.hpp's SkyCells), rotation and scale
// included: a map's pixels at their exact solid angles and centre directions, a procedural sky
// tabulated at 1024 x 512. Throws tprobe::Error on a non-finite radiance.
SkyCells sky_cells(const Environment& env);

// The volume relit under another sky: the environment's layer (ProbeVolume::sky_group) swapped
// from the sky it was baked under (sky_cells) to `sky` (sky_cells of the new environment), and
// each payload the sum of its layers again. The sky a probe sees directly is swapped cell by cell
// (its SkyVisibility: exact but for cells a wall's edge crosses); the light that reached it by
// bouncing scales by the ratio of the two skies' irradiance onto an upward surface, per channel,
// keeping the old sky's directions. Throws tprobe::Error without sky visibility, or for `sky`
// not of kSkyCells cells.
ProbeVolume relight_sky(const ProbeVolume& vol, const SkyCells& sky);

} // namespace tprobe
