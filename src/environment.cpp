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

EnvironmentLight::EnvironmentLight(const Environment& env) : kind_(env.kind), env_(env) {
    if (kind_ == Environment::Kind::constant && !(luma(env.radiance) > 0 || env.radiance.x > 0 || env.radiance.z > 0))
        kind_ = Environment::Kind::none;
    if (kind_ != Environment::Kind::map && kind_ != Environment::Kind::sky) return;
    if (kind_ == Environment::Kind::map) {
        w_ = env.map->width;
        h_ = env.map->height;
    } else {
        w_ = 256;
        h_ = 128;
    }
    density_.assign(size_t(w_) * size_t(h_), 0.0f);
    conditional_.assign(size_t(h_) * size_t(w_ + 1), 0.0f);
    marginal_.assign(size_t(h_ + 1), 0.0f);
    std::vector<double> row_sum(size_t(h_), 0.0);
    for (int y = 0; y < h_; ++y) {
        const double sin_t = std::sin(kPi * (y + 0.5) / h_);
        double acc = 0;
        float* cdf = &conditional_[size_t(y) * size_t(w_ + 1)];
        cdf[0] = 0;
        for (int x = 0; x < w_; ++x) {
            const Vec3f L = kind_ == Environment::Kind::map ? env.map->at(x, y) : sky(uv_to_dir((x + 0.5f) / w_, (y + 0.5f) / h_, 0));
            const double wgt = std::max(0.0f, std::max(L.x, std::max(L.y, L.z))) * sin_t;
            acc += wgt;
            cdf[x + 1] = float(acc);
        }
        row_sum[size_t(y)] = acc;
        for (int x = 1; x <= w_; ++x) cdf[x] = acc > 0 ? float(cdf[x] / acc) : float(x) / float(w_);
    }
    double total = 0;
    for (int y = 0; y < h_; ++y) {
        total += row_sum[size_t(y)];
        marginal_[size_t(y + 1)] = float(total);
    }
    if (!(total > 0)) {
        kind_ = Environment::Kind::none;
        return;
    }
    for (int y = 1; y <= h_; ++y) marginal_[size_t(y)] = float(marginal_[size_t(y)] / total);
    marginal_[size_t(h_)] = 1.0f;
    // Density on [0,1]^2 of the piecewise-constant table: p(x,y) * w * h.
    for (int y = 0; y < h_; ++y)
        for (int x = 0; x < w_; ++x) {
            const float* cdf = &conditional_[size_t(y) * size_t(w_ + 1)];
            const double prow = marginal_[size_t(y + 1)] - marginal_[size_t(y)];
            const double pcol = cdf[x + 1] - cdf[x];
            density_[size_t(y) * size_t(w_) + size_t(x)] = float(prow * pcol * w_ * h_);
        }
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

Vec3f EnvironmentLight::sample(float u1, float u2, float& pdf) const {
    if (kind_ == Environment::Kind::none) {
        pdf = 0;
        return {0, 1, 0};
    }
    if (kind_ == Environment::Kind::constant) {
        pdf = float(1.0 / (4 * kPi));
        return uniform_sphere(u1, u2);
    }
    const auto row = std::upper_bound(marginal_.begin(), marginal_.end(), u1) - marginal_.begin() - 1;
    const int y = std::clamp(int(row), 0, h_ - 1);
    const float r0 = marginal_[size_t(y)], r1 = marginal_[size_t(y + 1)];
    const float fy = r1 > r0 ? (u1 - r0) / (r1 - r0) : 0.5f;
    const float* cdf = &conditional_[size_t(y) * size_t(w_ + 1)];
    const auto col = std::upper_bound(cdf, cdf + w_ + 1, u2) - cdf - 1;
    const int x = std::clamp(int(col), 0, w_ - 1);
    const float c0 = cdf[x], c1 = cdf[x + 1];
    const float fx = c1 > c0 ? (u2 - c0) / (c1 - c0) : 0.5f;
    const float u = (float(x) + std::clamp(fx, 0.0f, 1.0f)) / float(w_), v = (float(y) + std::clamp(fy, 0.0f, 1.0f)) / float(h_);
    const Vec3f d = uv_to_dir(u, v, env_.rotation);
    const float s = std::sin(v * float(kPi));
    pdf = s > 0 ? density_[size_t(y) * size_t(w_) + size_t(x)] / float(2 * kPi * kPi * s) : 0.0f;
    return d;
}

float EnvironmentLight::pdf(const Vec3f& d) const {
    if (kind_ == Environment::Kind::none) return 0;
    if (kind_ == Environment::Kind::constant) return float(1.0 / (4 * kPi));
    float u, v;
    dir_to_uv(d, env_.rotation, u, v);
    const int x = std::min(int(u * float(w_)), w_ - 1), y = std::min(int(v * float(h_)), h_ - 1);
    const float s = std::sin(v * float(kPi));
    return s > 0 ? density_[size_t(y) * size_t(w_) + size_t(x)] / float(2 * kPi * kPi * s) : 0.0f;
}

} // namespace tprobe
