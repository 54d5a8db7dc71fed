#include "tprobe/environment.hpp"

#include "tprobe/color.hpp"
#include "tprobe/sampling.hpp"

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

float EnvironmentLight::pixel_weight(int x, int y) const {
    const float sin_t = std::sin(float(kPi) * (float(y) + 0.5f) / float(h_));
    if (kind_ == Environment::Kind::map) {
        const Vec3f& L = env_.map->at(x, y);
        return std::max(0.0f, std::max(L.x, std::max(L.y, L.z))) * sin_t;
    }
    return sky_table_[size_t(y) * size_t(w_) + size_t(x)] * sin_t;
}

EnvironmentLight::EnvironmentLight(const Environment& env) : kind_(env.kind), env_(env) {
    if (kind_ == Environment::Kind::constant && !(std::max(env.radiance.x, std::max(env.radiance.y, env.radiance.z)) > 0))
        kind_ = Environment::Kind::none;
    if (kind_ != Environment::Kind::map && kind_ != Environment::Kind::sky) return;
    if (kind_ == Environment::Kind::map) {
        w_ = env.map->width;
        h_ = env.map->height;
    } else {
        w_ = 256;
        h_ = 128;
        sky_table_.resize(size_t(w_) * size_t(h_));
        for (int y = 0; y < h_; ++y)
            for (int x = 0; x < w_; ++x) {
                const Vec3f L = sky(uv_to_dir((x + 0.5f) / w_, (y + 0.5f) / h_, 0));
                sky_table_[size_t(y) * size_t(w_) + size_t(x)] = std::max(L.x, std::max(L.y, L.z));
            }
    }
    const size_t n = size_t(w_) * size_t(h_);
    std::vector<double> p(n);
    double total = 0;
    for (int y = 0; y < h_; ++y)
        for (int x = 0; x < w_; ++x) total += p[size_t(y) * size_t(w_) + size_t(x)] = pixel_weight(x, y);
    if (!(total > 0)) {
        kind_ = Environment::Kind::none;
        return;
    }
    inv_total_ = 1.0 / total;
    // Vose's alias method: scale to mean 1, pair each small bucket with a large one.
    alias_.assign(n, AliasEntry{1.0f, 0});
    std::vector<std::uint32_t> small, large;
    for (size_t i = 0; i < n; ++i) {
        p[i] *= double(n) * inv_total_;
        (p[i] < 1.0 ? small : large).push_back(std::uint32_t(i));
        alias_[i].alias = std::uint32_t(i);
    }
    while (!small.empty() && !large.empty()) {
        const std::uint32_t s = small.back(), l = large.back();
        small.pop_back();
        alias_[s] = AliasEntry{float(p[s]), l};
        p[l] -= 1.0 - p[s];
        if (p[l] < 1.0) {
            large.pop_back();
            small.push_back(l);
        }
    }
    for (std::uint32_t i : large) alias_[i] = AliasEntry{1.0f, i};
    for (std::uint32_t i : small) alias_[i] = AliasEntry{1.0f, i}; // rounding leftovers
}

Vec3f EnvironmentLight::eval(const Vec3f& d) const {
    switch (kind_) {
    case Environment::Kind::none: return {};
    case Environment::Kind::constant: return env_.radiance * env_.scale;
    case Environment::Kind::sky: return sky(d) * env_.scale; // symmetric about y: rotation is moot
    case Environment::Kind::map: {
        float u, v;
        dir_to_uv(d, env_.rotation, u, v);
        const int x = std::min(int(u * float(w_)), w_ - 1), y = std::min(int(v * float(h_)), h_ - 1);
        return env_.map->at(x, y) * env_.scale;
    }
    }
    return {};
}

Vec3f EnvironmentLight::sample(float u1, float u2, float u3, float& pdf) const {
    if (kind_ == Environment::Kind::none) {
        pdf = 0;
        return {0, 1, 0};
    }
    if (kind_ == Environment::Kind::constant) {
        pdf = float(1.0 / (4 * kPi));
        return uniform_sphere(u1, u2);
    }
    const size_t n = alias_.size();
    const float scaled = u1 * float(n);
    size_t i = std::min(size_t(scaled), n - 1);
    const float frac = scaled - float(i);
    if (frac >= alias_[i].prob) i = alias_[i].alias;
    const int x = int(i % size_t(w_)), y = int(i / size_t(w_));
    const float u = (float(x) + u2) / float(w_), v = (float(y) + u3) / float(h_);
    const Vec3f d = uv_to_dir(u, v, env_.rotation);
    const float s = std::sin(v * float(kPi));
    // Density on the unit square is weight * n / total; dw = 2 pi^2 sin(theta) du dv.
    pdf = s > 0 ? float(double(pixel_weight(x, y)) * inv_total_ * double(n) / (2 * kPi * kPi * double(s))) : 0.0f;
    return d;
}

float EnvironmentLight::pdf(const Vec3f& d) const {
    if (kind_ == Environment::Kind::none) return 0;
    if (kind_ == Environment::Kind::constant) return float(1.0 / (4 * kPi));
    float u, v;
    dir_to_uv(d, env_.rotation, u, v);
    const int x = std::min(int(u * float(w_)), w_ - 1), y = std::min(int(v * float(h_)), h_ - 1);
    const float s = std::sin(v * float(kPi));
    return s > 0 ? float(double(pixel_weight(x, y)) * inv_total_ * double(alias_.size()) / (2 * kPi * kPi * double(s))) : 0.0f;
}

} // namespace tprobe
