#include "tprobe/layers.hpp"

#include "tprobe/core/sh.hpp"
#include "tprobe/error.hpp"

#include <cmath>
#include <cstdlib>

namespace tprobe {

ProbeVolume relight_layers(const ProbeVolume& vol, const std::vector<double>& weights, bool keep_layers) {
    const std::size_t K = vol.layer_names.size();
    if (K == 0) throw Error("relight: the volume has no light-group layers (bake it with --layers)");
    if (weights.size() != K) throw Error("relight: " + std::to_string(weights.size()) + " weights for " + std::to_string(K) + " layers");
    for (double w : weights)
        if (!std::isfinite(w)) throw Error("relight: a weight is not a finite number");
    ProbeVolume out = vol;
    out.layer_names.clear();
    out.layer_pool.clear();
    out.layer_pool.shrink_to_fit();
    out.sky_group.clear();
    out.sky_cells.clear();
    out.sky_pool.clear();
    for (ProbeRecord& p : out.probes) {
        const ProbeLayer* layers = vol.layers_of(p);
        p.layer_slot = ProbeRecord::kNoLayers;
        if (!layers) continue;
        TVectord t{}, delta{}, emitters{};
        SHL2RGB<double> sh{};
        double var = 0;
        for (std::size_t g = 0; g < K; ++g) {
            const ProbeLayer& l = layers[g];
            const double w = weights[g];
            accumulate(t, l.t.cast<double>(), w);
            accumulate(delta, l.delta.cast<double>(), w);
            accumulate(emitters, l.delta_emitters.cast<double>(), w);
            for (int c = 0; c < 9; ++c)
                sh.c[c] += Vec3d(l.sh.c[c]) * w;
            var += w * w * double(l.var_luma);
        }
        p.t = t.cast<float>();
        p.sh = sh.cast<float>();
        p.zh3_zonal = Vec3f(zh3_from_l2(sh).zonal);
        p.delta = delta.cast<float>();
        p.delta_emitters = emitters.cast<float>();
        p.var_luma = float(var);
    }
    if (keep_layers) {
        out.layer_names = vol.layer_names;
        out.layer_pool = vol.layer_pool;
        out.sky_group = vol.sky_group;
        out.sky_pool = vol.sky_pool;
        // The sky the environment's layer stands for scales with it.
        for (std::size_t g = 0; g < K; ++g)
            if (vol.layer_names[g] == vol.sky_group)
                for (SHL2RGB<float>& cell : out.sky_cells)
                    for (int c = 0; c < 9; ++c)
                        cell.c[c] = cell.c[c] * float(weights[g]);
        for (std::size_t n = 0; n < out.probes.size(); ++n)
            out.probes[n].layer_slot = vol.probes[n].layer_slot;
        for (std::size_t i = 0; i < out.layer_pool.size(); ++i) {
            ProbeLayer& l = out.layer_pool[i];
            const float w = float(weights[i % K]);
            auto scale = [w](TVectorf& t) { t = TVectorf{t.v * w, t.Y * w, t.Co * w, t.Cg * w}; };
            scale(l.t), scale(l.delta), scale(l.delta_emitters);
            for (int c = 0; c < 9; ++c)
                l.sh.c[c] = l.sh.c[c] * w;
            l.var_luma *= w * w;
        }
    }
    return out;
}

std::vector<double> parse_layer_weights(const std::string& text, const std::vector<std::string>& names) {
    if (names.empty()) throw Error("weights: the volume has no light-group layers (bake it with --layers)");
    std::vector<double> w(names.size(), 1.0);
    std::vector<bool> named(names.size(), false);
    std::size_t at = 0;
    while (at < text.size()) {
        const std::size_t comma = std::min(text.find(',', at), text.size());
        const std::string entry = text.substr(at, comma - at);
        const std::size_t eq = entry.find('=');
        const std::string name = entry.substr(0, eq);
        std::size_t g = 0;
        while (g < names.size() && names[g] != name)
            ++g;
        std::string layers;
        for (const std::string& n : names)
            layers += (layers.empty() ? "" : ", ") + n;
        if (eq == std::string::npos || g == names.size())
            throw Error("weights '" + entry + "': expected NAME=WEIGHT with NAME one of the volume's layers (" + layers + ")");
        if (named[g]) throw Error("weights: layer " + name + " is named twice");
        const std::string value = entry.substr(eq + 1);
        char* end = nullptr;
        const double x = std::strtod(value.c_str(), &end);
        if (value.empty() || end != value.c_str() + value.size() || !std::isfinite(x))
            throw Error("weights '" + entry + "': the weight is not a finite number");
        w[g] = x, named[g] = true;
        at = comma + 1;
    }
    return w;
}

} // namespace tprobe
