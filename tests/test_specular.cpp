// The glossy reconstructions (core/specular.hpp) against exact integrals of the GGX lobe.
#include "tprobe/core/sampling.hpp"
#include "tprobe/core/specular.hpp"

#include <catch2/catch.hpp>

#include <cmath>

using namespace tprobe;

namespace {

// int L(w) f(wo, w) max(n.w, 0) dw with F0 per channel, by 256 x 256 stratified visible normals in
// the frame of n (L takes world directions).
template <typename Radiance>
Vec3d brute_force(const Radiance& L, const Vec3d& n, const Vec3d& wo_world, double roughness, const Vec3d& f0) {
    Vec3d t, b;
    orthonormal_basis(n, t, b);
    const Vec3d wo{dot(wo_world, t), dot(wo_world, b), dot(wo_world, n)};
    const double alpha = ggx::alpha_of(roughness);
    const int s = 256;
    Vec3d sum{};
    for (int i = 0; i < s; ++i)
        for (int j = 0; j < s; ++j) {
            const Vec3d h = ggx::sample_visible_normal(wo, alpha, (i + 0.5) / s, (j + 0.5) / s);
            const Vec3d wi = ggx::reflect(wo, h);
            const double w = ggx::albedo_weight(wo, wi, alpha);
            if (!(w > 0)) continue;
            const Vec3d F = ggx::fresnel_schlick(f0, dot(wo, h));
            sum += F * L(t * wi.x + b * wi.y + n * wi.z) * w;
        }
    return sum / double(s * s);
}

Vec3d unit(double x, double y, double z) {
    return normalize(Vec3d{x, y, z});
}

// A random SH L2 radiance (RGB), positive enough that it is a radiance.
SHL2RGB<float> some_sh(Rng& rng) {
    SHL2RGB<float> s{};
    for (int c = 0; c < 3; ++c) {
        s.c[0][c] = 3.0f + rng.next_float();
        for (int i = 1; i < 9; ++i)
            s.c[i][c] = (rng.next_float() - 0.5f) * 1.2f;
    }
    return s;
}

double rel(const Vec3d& a, const Vec3d& b) {
    return length(a - b) / std::max(1e-30, length(b));
}

} // namespace

TEST_CASE("specular table: moments converge and the albedo is the lobe's", "[specular]") {
    // A node's entry at 64 x 64 samples against 512 x 512: within 1e-3 (the moments are O(1)).
    for (double nv : {0.05, 0.4, 0.97})
        for (double r : {0.1, 0.5, 1.0}) {
            const specular::TableEntry e = specular::table_entry(nv, r), fine = specular::table_entry(nv, r, 512);
            INFO("nv " << nv << " roughness " << r);
            CHECK(e.a.m0 == Approx(fine.a.m0).margin(1e-3));
            CHECK(e.b.m0 == Approx(fine.b.m0).margin(1e-3));
            CHECK(e.a.m1z == Approx(fine.a.m1z).margin(1e-3));
            CHECK(e.a.qxx == Approx(fine.a.qxx).margin(1e-3));
            CHECK(e.a.qxz == Approx(fine.a.qxz).margin(1e-3));
            CHECK(e.diffuse_a + e.diffuse_b == Approx(1.0).margin(1e-6));
            // With F0 = 1 the lobe's albedo is int D G2 / (4 nv) over h: a 2-D quadrature in h.
            const double alpha = ggx::alpha_of(r);
            const Vec3d wo{std::sqrt(1 - nv * nv), 0, nv};
            double albedo = 0;
            const int nt = 2000, np = 400;
            for (int i = 0; i < nt; ++i) {
                // h's polar angle through t = tan^2 / alpha^2 mapped to [0, 1): dense where D is.
                const double u = (i + 0.5) / nt, t2 = alpha * alpha * u / (1 - u), ct = 1 / std::sqrt(1 + t2), st = std::sqrt(1 - ct * ct);
                const double dct = alpha * alpha / ((1 - u) * (1 - u)) * 0.5 * ct * ct * ct / nt; // |d cos| per step
                for (int k = 0; k < np; ++k) {
                    const double phi = 2 * kPi * (k + 0.5) / np;
                    const Vec3d h{st * std::cos(phi), st * std::sin(phi), ct};
                    const Vec3d wi = ggx::reflect(wo, h);
                    if (!(wi.z > 0) || !(dot(wo, h) > 0)) continue;
                    // dwi = 4 (wo.h) dh; f cos dwi = D G2 / (4 nv wi.z) wi.z 4 (wo.h) dh
                    albedo += ggx::distribution(h, alpha) * ggx::masking_shadowing(wo, wi, alpha) * dot(wo, h) / nv * dct * (2 * kPi / np);
                }
            }
            CHECK(double(e.a.m0 + e.b.m0) == Approx(albedo).epsilon(2e-3));
        }
}

TEST_CASE("specular: SH L2 radiance is shaded exactly by the linear reconstruction", "[specular]") {
    Rng rng(7, 1);
    for (int trial = 0; trial < 6; ++trial) {
        const SHL2RGB<float> s = some_sh(rng);
        const Vec3d n = unit(rng.next_float() - 0.5, rng.next_float() - 0.5, rng.next_float() - 0.5);
        Vec3d t, b;
        orthonormal_basis(n, t, b);
        const double c = 0.1 + 0.85 * rng.next_float(), phi = 2 * kPi * rng.next_float();
        const Vec3d wo = n * c + (t * std::cos(phi) + b * std::sin(phi)) * std::sqrt(1 - c * c);
        // At the table's nodes the only error is the table's own; between them, its interpolation.
        for (double r : {0.5 + 0.5 / specular::kTableSize, 0.31, 0.9}) {
            const Vec3d f0{1.0, 0.6, 0.1};
            const Vec3d ref = brute_force(
                [&](const Vec3d& w) {
                    double y[9];
                    sh::eval_basis9(w, y);
                    Vec3d L{};
                    for (int i = 0; i < 9; ++i)
                        L += Vec3d(s.c[i]) * y[i];
                    return L;
                },
                n, wo, r, f0);
            const specular::Lobe lobe{float(r), Vec3f(f0)};
            const Vec3d got(specular::shade_sh_linear(s, Vec3f(n), Vec3f(wo), lobe));
            INFO("trial " << trial << " roughness " << r << " nv " << c);
            CHECK(rel(got, ref) < 6e-3);
            // The same coefficients in YCoCg.
            float ycc[3][9];
            for (int i = 0; i < 9; ++i) {
                const BasicYCoCg<float> y = rgb_to_ycocg(s.c[i]);
                ycc[0][i] = y.Y, ycc[1][i] = y.Co, ycc[2][i] = y.Cg;
            }
            CHECK(rel(Vec3d(specular::shade_ycc_linear(ycc, Vec3f(n), Vec3f(wo), lobe)), got) < 1e-5);
        }
    }
}

TEST_CASE("specular: the document's rule is exact for a single light and for uniform light", "[specular]") {
    const Vec3f n{0, 0, 1}, wo = Vec3f(unit(0.5, 0.2, 0.8));
    const specular::Lobe lobe{0.6f, {0.9f, 0.5f, 0.2f}};
    const Vec3f d = Vec3f(unit(-0.4, -0.1, 0.9));
    // A light of irradiance E from d: v = E d, Y = E; colour (2, 1, 0.5) / luma.
    const Vec3f rgb{2, 1, 0.5f};
    const BasicYCoCg<float> c = rgb_to_ycocg(rgb);
    const TVectorf t{d * c.Y, c.Y, c.Co, c.Cg};
    const float alpha = ggx::alpha_of(lobe.roughness);
    const Vec3f F = ggx::fresnel_schlick(lobe.f0, dot(wo, ggx::half_vector(wo, d)));
    const Vec3f exact = rgb * F * (ggx::brdf(wo, d, alpha) * d.z);
    CHECK(rel(Vec3d(specular::shade_tvector(t, n, wo, lobe)), Vec3d(exact)) < 1e-5);
    // SH L1 of the same light: dominant direction is d, each channel's light its own.
    SHL1RGB<float> s{};
    s.c[0] = rgb * float(sh::kY0);
    s.c[1] = rgb * float(sh::kY1 * d.y), s.c[2] = rgb * float(sh::kY1 * d.z), s.c[3] = rgb * float(sh::kY1 * d.x);
    CHECK(rel(Vec3d(specular::shade_sh1_dominant(s, n, wo, lobe)), Vec3d(exact)) < 1e-5);
    // Uniform radiance L: every representation gives L times the lobe's albedo with F0.
    const Vec3f L{0.3f, 0.2f, 0.1f};
    const Vec3d ref = brute_force([&](const Vec3d&) { return Vec3d(L); }, Vec3d(n), Vec3d(wo), lobe.roughness, Vec3d(lobe.f0));
    const BasicYCoCg<float> u = rgb_to_ycocg(L * float(4 * kPi));
    const TVectorf tu{{0, 0, 0}, u.Y, u.Co, u.Cg};
    const float z = 0;
    CHECK(rel(Vec3d(specular::shade_tvector(tu, n, wo, lobe)), ref) < 4e-3);
    CHECK(rel(Vec3d(specular::shade_tvector_linear(tu, nullptr, n, wo, lobe)), ref) < 4e-3);
    CHECK(rel(Vec3d(specular::shade_tvector_linear(tu, &z, n, wo, lobe)), ref) < 4e-3);
}

TEST_CASE("specular: the shading frame turns with the surface", "[specular]") {
    Rng rng(3, 9);
    const SHL2RGB<float> s = some_sh(rng);
    const specular::Lobe lobe{0.45f, {1, 1, 1}};
    const Vec3f n{0, 0, 1}, wo = Vec3f(unit(0.3, -0.6, 0.5));
    const Vec3f base = specular::shade_sh_linear(s, n, wo, lobe);
    // Rotating n, wo and the radiance by the same rotation (the radiance through its samples:
    // project the rotated function) leaves the answer.
    const Rotation rot = random_rotation(rng);
    SHL2RGB<double> r{};
    const int m = 20000;
    for (int i = 0; i < m; ++i) {
        const Vec3d w = spherical_fibonacci<double>(std::uint32_t(i), std::uint32_t(m));
        double y[9];
        sh::eval_basis9(w, y);
        Vec3d L{};
        for (int k = 0; k < 9; ++k)
            L += Vec3d(s.c[k]) * y[k];
        sh_project_add(r, L, rot.apply(w), 4 * kPi / m);
    }
    const Vec3f turned = specular::shade_sh_linear(r.cast<float>(), Vec3f(rot.apply(Vec3d(n))), Vec3f(rot.apply(Vec3d(wo))), lobe);
    CHECK(rel(Vec3d(turned), Vec3d(base)) < 1e-3);
}

TEST_CASE("specular: tz-split is the document's rule for one light and ambient, tz for light spread as ZH3 predicts", "[specular]") {
    const Vec3f n{0, 0, 1}, wo = Vec3f(unit(0.4, -0.3, 0.8)), d = Vec3f(unit(-0.5, 0.2, 0.85));
    const specular::Lobe lobe{0.7f, {1.0f, 0.7f, 0.4f}};
    // A light of luma 3 from d over a uniform rest of luma 2 (radiance 2/4pi): v = 3 d, Y = 5, and
    // the zonal moment about d is the light's alone, Z = 3 = |v|.
    const BasicYCoCg<float> c = rgb_to_ycocg(Vec3f{5, 5, 5});
    const TVectorf t{d * 3.0f, c.Y, c.Co, c.Cg};
    CHECK(specular::split_weight(t, 3.0f) == 1.0f);
    const Vec3f rule = specular::shade_tvector(t, n, wo, lobe), split = specular::shade_tz_split(t, 3.0f, n, wo, lobe);
    for (int k = 0; k < 3; ++k)
        CHECK(split[k] == rule[k]);
    // At ZH3's predicted zonal term the split is tz, and half-way it is the mean of the two.
    const float zh = t.Y * hallucinated_zonal(3.0f / t.Y);
    CHECK(specular::split_weight(t, zh) == 0.0f);
    const Vec3f tz = specular::shade_tvector_linear(t, &zh, n, wo, lobe), at_zh = specular::shade_tz_split(t, zh, n, wo, lobe);
    for (int k = 0; k < 3; ++k)
        CHECK(at_zh[k] == tz[k]);
    const float mid = 0.5f * (zh + 3.0f);
    CHECK(specular::split_weight(t, mid) == Approx(0.5f).margin(1e-6));
    // Below the prediction (a sky broader than ZH3's fits) it stays tz; no light, no answer.
    CHECK(specular::split_weight(t, zh - 0.5f) == 0.0f);
    CHECK(specular::split_weight(TVectorf{}, 1.0f) == 0.0f);
}
