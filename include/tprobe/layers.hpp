// tprobe: relighting a baked volume from its light-group layers (BakeOptions::layers). A probe's
// T-vector, SH and exact parts are linear in the light, so a light group whose intensity is
// scaled by w contributes w times its layer: the blend sum_g w_g layer_g is the probe under the
// new intensities, from one bake. Only the decode that follows is non-linear.
#pragma once

#include "probe_volume.hpp"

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

} // namespace tprobe
