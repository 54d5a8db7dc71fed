#include "bake/sky.hpp"

#include "tprobe/core/color.hpp"
#include "tprobe/core/sh.hpp"
#include "tprobe/core/tl2.hpp"
#include "tprobe/error.hpp"
#include "tprobe/layers.hpp"
#include "trace/environment.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

namespace tprobe {

namespace {

constexpr double kPiD = 3.14159265358979323846;

// The sky a probe sees directly: the sum of its open cells'.
SHL2RGB<double> seen_sky(const SkyVisibility& v, const SkyCells& cells) {
    SHL2RGB<double> out{};
    for (int i = 0; i < kSkyCells; ++i)
        if (v.open(i))
            for (int c = 0; c < 9; ++c)
                out.c[c] += Vec3d(cells[std::size_t(i)].c[c]);
    return out;
}

SHL2RGB<double> whole_sky(const SkyCells& cells) {
    SHL2RGB<double> out{};
    for (const SHL2RGB<float>& cell : cells)
        for (int c = 0; c < 9; ++c)
            out.c[c] += Vec3d(cell.c[c]);
    return out;
}

} // namespace

Vec3f sky_cell_direction(int cell) {
    const int band = cell / kSkySectors, sector = cell % kSkySectors;
    const double y = 1.0 - (band + 0.5) * (2.0 / kSkyBands), r = std::sqrt(std::max(0.0, 1.0 - y * y));
    const double phi = (sector + 0.5) * (2.0 * kPiD / kSkySectors);
    return Vec3f(Vec3d{r * std::cos(phi), y, r * std::sin(phi)});
}

int sky_cell_of(const Vec3f& d) {
    const int band = std::min(kSkyBands - 1, std::max(0, int((1.0 - double(d.y)) * (kSkyBands / 2.0))));
    double phi = std::atan2(double(d.z), double(d.x));
    if (phi < 0) phi += 2.0 * kPiD;
    const int sector = std::min(kSkySectors - 1, std::max(0, int(phi * (kSkySectors / (2.0 * kPiD)))));
    return band * kSkySectors + sector;
}

void compute_sky_visibility(ProbeVolume& vol, const Scene& scene, const Tracer& tracer) {
    vol.sky_group.clear();
    vol.sky_cells.clear();
    vol.sky_pool.clear();
    if (vol.layer_names.empty() || scene.env.kind == Environment::Kind::none) return;
    const std::string& group = scene.light_groups.empty() ? vol.layer_names[0] : scene.light_groups[scene.env.group_index];
    if (std::find(vol.layer_names.begin(), vol.layer_names.end(), group) == vol.layer_names.end()) return;
    vol.sky_group = group;
    vol.sky_cells = sky_cells(scene.env);
    std::size_t slots = 0;
    for (const ProbeRecord& p : vol.probes)
        if (p.layer_slot != ProbeRecord::kNoLayers) slots = std::max(slots, std::size_t(p.layer_slot) + 1);
    vol.sky_pool.assign(slots, SkyVisibility{});
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, vol.probes.size(), 16), [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t n = r.begin(); n != r.end(); ++n) {
            const ProbeRecord& p = vol.probes[n];
            if (!p.valid || p.layer_slot == ProbeRecord::kNoLayers) continue;
            const Vec3f at(vol.position(p));
            SkyVisibility& s = vol.sky_pool[p.layer_slot];
            for (int i = 0; i < kSkyCells; ++i)
                if (!tracer.occluded(at, sky_cell_direction(i))) s.bits[i >> 5] |= 1u << (i & 31);
        }
    });
}

SkyCells sky_cells(const Environment& env) {
    std::vector<SHL2RGB<double>> acc(kSkyCells);
    if (env.kind != Environment::Kind::none) {
        const EnvironmentLight light(env);
        const bool map = env.kind == Environment::Kind::map && env.map;
        const int w = map ? env.map->width : 1024, h = map ? env.map->height : 512;
        if (w < 1 || h < 1) throw Error("environment: the map is empty");
        // Per pixel: its radiance times its exact solid angle, at its centre's direction (maps are
        // piecewise constant per pixel).
        for (int y = 0; y < h; ++y) {
            const double dO = 2 * kPiD / w * (std::cos(kPiD * y / h) - std::cos(kPiD * (y + 1) / h));
            for (int x = 0; x < w; ++x) {
                const Vec3f d = EnvironmentLight::uv_to_dir((float(x) + 0.5f) / float(w), (float(y) + 0.5f) / float(h), env.rotation);
                const Vec3d L = map ? Vec3d(env.map->at(x, y)) * double(env.scale) : Vec3d(light.eval(d));
                if (!(std::isfinite(L.x) && std::isfinite(L.y) && std::isfinite(L.z)))
                    throw Error("environment: pixel (" + std::to_string(x) + ", " + std::to_string(y) + ") is not a finite radiance");
                const Vec3d u = normalize(Vec3d(d));
                sh_project_add(acc[std::size_t(sky_cell_of(Vec3f(u)))], L, u, dO);
            }
        }
    }
    SkyCells cells(kSkyCells);
    for (int i = 0; i < kSkyCells; ++i)
        cells[std::size_t(i)] = acc[std::size_t(i)].cast<float>();
    return cells;
}

ProbeVolume relight_sky(const ProbeVolume& vol, const SkyCells& sky) {
    if (vol.sky_group.empty() || vol.sky_pool.empty() || vol.sky_cells.size() != std::size_t(kSkyCells))
        throw Error("relight: the volume has no sky visibility (bake a scene with an environment with --sky-visibility)");
    if (sky.size() != std::size_t(kSkyCells))
        throw Error("relight: a sky of " + std::to_string(sky.size()) + " cells, not " + std::to_string(kSkyCells));
    const std::size_t K = vol.layer_names.size();
    const std::size_t g = std::size_t(std::find(vol.layer_names.begin(), vol.layer_names.end(), vol.sky_group) - vol.layer_names.begin());
    if (g == K) throw Error("relight: the sky's group '" + vol.sky_group + "' is not one of the volume's layers");
    // Per channel: each probe's bounced light scales as the sky seen from around it changes (the
    // skies the probes within kNear spacings on its level see directly, summed: the surfaces the
    // light bounced from are near it and see much of that), and so does the part of its direct
    // light the cells get wrong. A probe whose surroundings see little sky (or none: a closed
    // room) leans on the whole skies' ratio, so that a few cells cannot scale its light without
    // bound. Measured on the courtyard across the shared maps (docs/relighting.md): kNear 2 holds
    // every pair within 10%; the probe alone (0) fails where the old sky's light is concentrated
    // (a studio's lamps) in directions the probe cannot see but the surfaces around it can.
    constexpr int kNear = 2;
    constexpr double kWholeShare = 0.01;
    const SHL2RGB<double> old_sky = whole_sky(vol.sky_cells), new_sky = whole_sky(sky);
    Vec3d whole;
    for (int ch = 0; ch < 3; ++ch)
        whole[ch] = old_sky.c[0][ch] > 0 ? new_sky.c[0][ch] / old_sky.c[0][ch] : 1.0;
    // Each probe's directly seen skies, once.
    std::vector<SHL2RGB<double>> seen_old(vol.probes.size()), seen_new(vol.probes.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, vol.probes.size(), 64), [&](const tbb::blocked_range<std::size_t>& range) {
        for (std::size_t n = range.begin(); n != range.end(); ++n)
            if (const SkyVisibility* s = vol.sky_of(vol.probes[n]))
                seen_old[n] = seen_sky(*s, vol.sky_cells), seen_new[n] = seen_sky(*s, sky);
    });
    ProbeVolume out = vol;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, vol.probes.size(), 64), [&](const tbb::blocked_range<std::size_t>& range) {
        for (std::size_t n = range.begin(); n != range.end(); ++n) {
            const ProbeRecord& p = vol.probes[n];
            if (!vol.sky_of(p)) continue;
            Vec3d near_old{}, near_new{};
            for (int dz = -kNear; dz <= kNear; ++dz)
                for (int dy = -kNear; dy <= kNear; ++dy)
                    for (int dx = -kNear; dx <= kNear; ++dx) {
                        const long q = dx || dy || dz ? vol.find(p.level, p.i + dx, p.j + dy, p.k + dz) : long(n);
                        if (q < 0 || !vol.sky_of(vol.probes[std::size_t(q)])) continue;
                        near_old += seen_old[std::size_t(q)].c[0], near_new += seen_new[std::size_t(q)].c[0];
                    }
            Vec3d r;
            for (int ch = 0; ch < 3; ++ch) {
                const double o = near_old[ch] + kWholeShare * old_sky.c[0][ch], m = near_new[ch] + kWholeShare * new_sky.c[0][ch];
                r[ch] = o > 0 ? m / o : whole[ch];
            }
            const double luma_r = 0.25 * r.x + 0.5 * r.y + 0.25 * r.z;
            // Y, Co and Cg per channel; the direction v by the ratio of luma (exact for grey light).
            // Not by the rest's own luma ratio: where the sky seen directly is most of the layer the
            // rest is near zero, its colour noise, and that ratio would scale v at random.
            auto scale_t = [&r, luma_r](const TVectord& t) {
                const Vec3d rgb = ycocg_to_rgb(BasicYCoCg<double>{t.Y, t.Co, t.Cg});
                const BasicYCoCg<double> ycc = rgb_to_ycocg(Vec3d{rgb.x * r.x, rgb.y * r.y, rgb.z * r.z});
                return TVectord{t.v * luma_r, ycc.Y, ycc.Co, ycc.Cg};
            };
            ProbeLayer& e = out.layer_pool[std::size_t(p.layer_slot) * K + g];
            // The sky seen directly swaps; the rest, e's light minus what it saw directly, is
            // bounced light and scales.
            SHL2RGB<double> sh{};
            for (int c = 0; c < 9; ++c) {
                const Vec3d rest = Vec3d(e.sh.c[c]) - seen_old[n].c[c];
                sh.c[c] = seen_new[n].c[c] + Vec3d{rest.x * r.x, rest.y * r.y, rest.z * r.z};
            }
            TVectord rest = e.t.cast<double>();
            accumulate(rest, tvector_of_sh(seen_old[n]), -1.0);
            TVectord t = scale_t(rest);
            accumulate(t, tvector_of_sh(seen_new[n]), 1.0);
            e.t = t.cast<float>();
            e.sh = sh.cast<float>();
            e.var_luma = float(double(e.var_luma) * luma_r * luma_r);
            e.delta = scale_t(e.delta.cast<double>()).cast<float>();
            e.delta_emitters = scale_t(e.delta_emitters.cast<double>()).cast<float>();
        }
    });
    out.sky_cells = sky;
    // The payload: the layers' sum again.
    return relight_layers(out, std::vector<double>(K, 1.0), true);
}

} // namespace tprobe
