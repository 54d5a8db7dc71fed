#include "trace/environment.hpp"

#include "tprobe/core/color.hpp"
#include "tprobe/core/sampling.hpp"
#include "tprobe/error.hpp"

#include <algorithm>
#include <cmath>

namespace tprobe {

void EnvironmentLight::dir_to_uv(const Vec3f& d, float rotation, float& u, float& v) {
    float phi = std::atan2(d.x, -d.z) - rotation;
    u = 0.5f + phi * float(0.5 / kPi);
    u -= std::floor(u);
    v = std::acos(std::clamp(d.y, -1.0f, 1.0f)) * float(1.0 / kPi);
}

Vec3f EnvironmentLight::uv_to_dir(float u, float v, float rotation) {
    const float phi = (u - 0.5f) * float(2 * kPi) + rotation, theta = v * float(kPi);
    const float s = std::sin(theta);
    return {s * std::sin(phi), std::cos(theta), -s * std::cos(phi)};
}

Vec3f EnvironmentLight::sky(const Vec3f& d) const {
    const SkyParams& s = env_.sky;
    if (d.y < 0) return s.ground;
    // Horizon-to-zenith blend; (1 - y)^3 keeps the horizon band bright and narrow.
    const float t = (1 - d.y) * (1 - d.y) * (1 - d.y);
    return s.zenith + (s.horizon - s.zenith) * t;
}

EnvironmentLight::EnvironmentLight(const Environment& env) : kind_(env.kind), env_(env) {
    // A rotation of many turns keeps only its remainder: atan2 minus a huge angle has no digits left.
    if (!std::isfinite(env.rotation)) throw Error("environment rotation is not a finite angle");
    if (std::fabs(env.rotation) > float(2 * kPi)) env_.rotation = float(std::remainder(double(env.rotation), 2 * kPi));
    if (kind_ == Environment::Kind::constant && !(std::max(env.radiance.x, std::max(env.radiance.y, env.radiance.z)) > 0))
        kind_ = Environment::Kind::none;
    if (kind_ != Environment::Kind::map && kind_ != Environment::Kind::sky) return;
    if (kind_ == Environment::Kind::map) {
        w_ = env.map->width;
        h_ = env.map->height;
    } else {
        w_ = 256;
        h_ = 128;
    }
    const size_t n = size_t(w_) * size_t(h_);
    texel_.resize(n);
    row_cos_.resize(size_t(h_) + 1);
    for (int y = 0; y <= h_; ++y)
        row_cos_[size_t(y)] = float(std::cos(kPi * y / h_));
    row_cos_[size_t(h_)] = -1.0f; // exactly the pole, so every z in the last row is valid
    col_cos_.resize(size_t(w_));
    col_sin_.resize(size_t(w_));
    dphi_ = float(2 * kPi / w_);
    for (int x = 0; x < w_; ++x) {
        const double phi = (double(x) / w_ - 0.5) * 2 * kPi + double(env_.rotation);
        col_cos_[size_t(x)] = float(std::cos(phi));
        col_sin_[size_t(x)] = float(std::sin(phi));
    }
    // Pixel weight: max channel x solid angle (2 pi / w)(cos t0 - cos t1), in double.
    std::vector<double> p(n);
    double total = 0;
    for (int y = 0; y < h_; ++y) {
        const double omega = 2 * kPi / w_ * (std::cos(kPi * y / h_) - std::cos(kPi * (y + 1) / h_));
        for (int x = 0; x < w_; ++x) {
            const size_t i = size_t(y) * size_t(w_) + size_t(x);
            Vec3f& L = texel_[i];
            if (kind_ == Environment::Kind::map) {
                L = env.map->at(x, y) * env.scale;
            } else {
                L = sky(uv_to_dir((x + 0.5f) / w_, (y + 0.5f) / h_, 0)) * env.scale;
            }
            const float m = std::max(0.0f, std::max(L.x, std::max(L.y, L.z)));
            total += p[i] = double(m) * omega;
        }
    }
    if (!(total > 0) || !std::isfinite(total)) {
        kind_ = Environment::Kind::none;
        return;
    }
    inv_total_ = 1.0 / total;
    // Tiles of kTile x kTile pixels (smaller at the right and bottom edges).
    tiles_x_ = (w_ + kTile - 1) / kTile;
    const int tiles_y = (h_ + kTile - 1) / kTile;
    const size_t nt = size_t(tiles_x_) * size_t(tiles_y);
    std::vector<double> tile_weight(nt, 0.0);
    tile_first_.assign(nt + 1, 0);
    pixel_alias_.resize(n);
    std::vector<double> w;
    for (int ty = 0; ty < tiles_y; ++ty)
        for (int tx = 0; tx < tiles_x_; ++tx) {
            const size_t t = size_t(ty) * size_t(tiles_x_) + size_t(tx);
            w.clear();
            for (int y = ty * kTile; y < std::min(h_, (ty + 1) * kTile); ++y)
                for (int x = tx * kTile; x < std::min(w_, (tx + 1) * kTile); ++x) {
                    const size_t i = size_t(y) * size_t(w_) + size_t(x);
                    w.push_back(p[i]);
                    tile_weight[t] += p[i];
                }
            tile_first_[t + 1] = tile_first_[t] + std::uint32_t(w.size());
            // Entry j of the tile stands for its pixel j in row-major order (see pick()).
            build_alias(w, &pixel_alias_[tile_first_[t]]);
        }
    tile_alias_.resize(nt);
    build_alias(tile_weight, tile_alias_.data());
    tile_info_.resize(nt);
    for (size_t t = 0; t < nt; ++t) {
        const auto tx = std::uint32_t(t % size_t(tiles_x_)), ty = std::uint32_t(t / size_t(tiles_x_));
        tile_info_[t] = {tile_first_[t], tile_first_[t + 1] - tile_first_[t], ty * kTile * std::uint32_t(w_) + tx * kTile,
                         std::min<std::uint32_t>(kTile, std::uint32_t(w_) - tx * kTile)};
    }
}

// Vose's alias method over weights w of items 0..n-1 (indices local to the table): scale to mean 1,
// pair each small bucket with a large one. All-zero weights keep each item (never chosen from above).
void EnvironmentLight::build_alias(std::vector<double>& w, AliasEntry* out) {
    const size_t n = w.size();
    double total = 0;
    for (double x : w)
        total += x;
    std::vector<std::uint32_t> small, large;
    for (size_t i = 0; i < n; ++i) {
        w[i] = total > 0 ? w[i] * double(n) / total : 1.0;
        (w[i] < 1.0 ? small : large).push_back(std::uint32_t(i));
        out[i] = AliasEntry{1.0f, std::uint32_t(i)};
    }
    while (!small.empty() && !large.empty()) {
        const std::uint32_t s = small.back(), l = large.back();
        small.pop_back();
        out[s] = AliasEntry{float(w[s]), l};
        w[l] -= 1.0 - w[s];
        if (w[l] < 1.0) {
            large.pop_back();
            small.push_back(l);
        }
    }
    for (std::uint32_t i : large)
        out[i] = AliasEntry{1.0f, i};
    for (std::uint32_t i : small)
        out[i] = AliasEntry{1.0f, i}; // rounding leftovers
}

size_t EnvironmentLight::pixel_of(const Vec3f& d) const {
    float u, v;
    dir_to_uv(d, env_.rotation, u, v);
    const int x = std::min(int(u * float(w_)), w_ - 1), y = std::min(int(v * float(h_)), h_ - 1);
    return size_t(y) * size_t(w_) + size_t(x);
}

Vec3f EnvironmentLight::eval(const Vec3f& d) const {
    switch (kind_) {
    case Environment::Kind::none:
        return {};
    case Environment::Kind::constant:
        return env_.radiance * env_.scale;
    case Environment::Kind::sky:
        return sky(d) * env_.scale; // symmetric about y: rotation is moot
    case Environment::Kind::map:
        return texel_[pixel_of(d)];
    }
    return {};
}

Vec3f EnvironmentLight::eval(const Vec3f& d, float& pdf) const {
    switch (kind_) {
    case Environment::Kind::none:
        pdf = 0;
        return {};
    case Environment::Kind::constant:
        pdf = float(1.0 / (4 * kPi));
        return env_.radiance * env_.scale;
    case Environment::Kind::sky:
        pdf = density(texel_[pixel_of(d)]);
        return sky(d) * env_.scale;
    case Environment::Kind::map:
        return texel(std::uint32_t(pixel_of(d)), pdf);
    }
    pdf = 0;
    return {};
}

Vec3f EnvironmentLight::sample(float u1, float u2, float u3, float u4, float& pdf, Vec3f& Le) const {
    Pick p;
    pick(u1, u2, u3, u4, p);
    resolve(p);
    return sample(p, pdf, Le);
}

std::uint32_t EnvironmentLight::locate(const Vec3f& d) const {
    const auto i = std::uint32_t(pixel_of(d));
    detail::prefetch(&texel_[i]);
    return i;
}

Vec3f EnvironmentLight::sample(const Pick& p, float& pdf, Vec3f& Le) const {
    if (kind_ == Environment::Kind::none) {
        pdf = 0;
        Le = {};
        return {0, 1, 0};
    }
    if (kind_ == Environment::Kind::constant) {
        pdf = float(1.0 / (4 * kPi));
        Le = env_.radiance * env_.scale;
        return uniform_sphere(p.u1, p.u2);
    }
    const size_t i = p.pixel, x = i % size_t(w_), y = i / size_t(w_);
    // Uniform in solid angle inside the pixel: z uniform between the row's edges, phi uniform
    // across the column, phi = phi_x + delta by the angle-sum formulas. For delta up to pi/4 (maps
    // at least 8 pixels wide) sin and cos of delta come from the quarter-range series.
    const float z0 = row_cos_[y], z = z0 + p.u3 * (row_cos_[y + 1] - z0);
    const float st = std::sqrt(std::max(0.0f, 1.0f - z * z));
    const float delta = p.u2 * dphi_;
    float sd, cd;
    if (dphi_ <= float(kPi / 4)) {
        sincos_quarter(delta, sd, cd);
    } else {
        sd = std::sin(delta);
        cd = std::cos(delta);
    }
    const float c0 = col_cos_[x], s0 = col_sin_[x];
    const float sin_phi = s0 * cd + c0 * sd, cos_phi = c0 * cd - s0 * sd;
    const Vec3f d{st * sin_phi, z, -st * cos_phi};
    const Vec3f& L = texel_[i];
    pdf = density(L);
    Le = kind_ == Environment::Kind::map ? L : sky(d) * env_.scale;
    return d;
}

namespace {
// sample()'s direction in a map's pixel from its row edges' cosines z0, z1, its column's start
// (c0, s0 = cos, sin of phi) and the variates, lane by lane (restrict parameters, so that the
// compiler knows the arrays apart and vectorizes); delta = u2 dphi within the quarter range.
void pixel_direction_lanes(std::size_t count, float dphi, const float* __restrict z0, const float* __restrict z1,
                           const float* __restrict u2, const float* __restrict u3, const float* __restrict c0, const float* __restrict s0,
                           float* __restrict wx, float* __restrict wy, float* __restrict wz) {
    for (std::size_t k = 0; k < count; ++k) {
        const float z = z0[k] + u3[k] * (z1[k] - z0[k]);
        const float st = std::sqrt(std::max(0.0f, 1.0f - z * z));
        float sd, cd;
        sincos_quarter(u2[k] * dphi, sd, cd);
        const float sin_phi = s0[k] * cd + c0[k] * sd, cos_phi = c0[k] * cd - s0[k] * sd;
        wx[k] = st * sin_phi, wy[k] = z, wz[k] = -st * cos_phi;
    }
}
} // namespace

void EnvironmentLight::SampleBatch::resize(std::size_t n) {
    for (std::vector<float>* v : {&wx, &wy, &wz, &pdf, &Lx, &Ly, &Lz, &z0, &z1, &u2, &u3, &c0, &s0})
        v->resize(n);
}

void EnvironmentLight::sample_many(SampleBatch& b) const {
    const std::size_t n = b.picks.size();
    b.resize(n);
    if (kind_ != Environment::Kind::map || !(dphi_ <= float(kPi / 4))) {
        for (std::size_t k = 0; k < n; ++k) {
            Vec3f Le;
            const Vec3f d = sample(*b.picks[k], b.pdf[k], Le);
            b.wx[k] = d.x, b.wy[k] = d.y, b.wz[k] = d.z, b.Lx[k] = Le.x, b.Ly[k] = Le.y, b.Lz[k] = Le.z;
        }
        return;
    }
    for (std::size_t k = 0; k < n; ++k) {
        const Pick& p = *b.picks[k];
        const size_t i = p.pixel, x = i % size_t(w_), y = i / size_t(w_);
        b.z0[k] = row_cos_[y], b.z1[k] = row_cos_[y + 1], b.u2[k] = p.u2, b.u3[k] = p.u3;
        b.c0[k] = col_cos_[x], b.s0[k] = col_sin_[x];
        const Vec3f& L = texel_[i];
        b.pdf[k] = density(L);
        b.Lx[k] = L.x, b.Ly[k] = L.y, b.Lz[k] = L.z;
    }
    pixel_direction_lanes(n, dphi_, b.z0.data(), b.z1.data(), b.u2.data(), b.u3.data(), b.c0.data(), b.s0.data(), b.wx.data(), b.wy.data(),
                          b.wz.data());
}

float EnvironmentLight::pdf(const Vec3f& d) const {
    if (kind_ == Environment::Kind::none) return 0;
    if (kind_ == Environment::Kind::constant) return float(1.0 / (4 * kPi));
    return density(texel_[pixel_of(d)]);
}

} // namespace tprobe
