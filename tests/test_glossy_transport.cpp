// The path tracer's glossy BSDF (trace/bsdf.hpp, glTF's metallic-roughness) against exact answers:
// the white furnace of the GGX lobe and of the coated Lambertian term, and the lobe integrated
// against an environment map pixel by pixel.
#include "trace/bsdf.hpp"
#include "trace/integrator.hpp"
#include "trace/tracer.hpp"
#include <tprobe/core/specular.hpp>
#include <tprobe/scene.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <memory>

using namespace tprobe;

namespace {

// A floor 2e4 across at y = 0 under `env`, its one material glossy.
Scene glossy_floor(float roughness, float metallic, const Vec3f& albedo, const Vec3f& f0) {
    Scene s = parse_scene(R"({"materials": {"m": {"albedo": 0.5}},
        "objects": [{"type": "quad", "corner": [-10000, 0, 10000], "u": [20000, 0, 0], "v": [0, 0, -20000], "material": "m"}],
        "environment": {"type": "constant", "radiance": 1.0},
        "probes": {"bounds": {"min": [-1, 0.5, -1], "max": [1, 1.5, 1]}, "spacing": 1}})",
                          "test.json", "./");
    for (Material& m : s.materials) {
        m.specular = true;
        m.roughness = roughness;
        m.metallic = metallic;
        m.albedo = albedo;
        m.f0 = f0;
    }
    return s;
}

struct Estimate {
    Vec3d mean, std_error;
};
// The radiance the floor's origin sends towards a viewer at angle theta from the normal.
Estimate floor_radiance(const Scene& s, double theta, int samples) {
    const TraceContext ctx(s, 4);
    const Vec3f wo{float(std::sin(theta)), float(std::cos(theta)), 0};
    const Vec3f o = wo * 2.0f;
    Vec3d sum{}, sum2{};
    for (int i = 0; i < samples; ++i) {
        Rng rng(99, std::uint64_t(i));
        const Vec3d L(ctx.integrator.radiance(o, -wo, rng));
        sum += L, sum2 += L * L;
    }
    Estimate e;
    e.mean = sum / double(samples);
    for (int c = 0; c < 3; ++c)
        e.std_error[c] = std::sqrt(std::max(0.0, sum2[c] / samples - e.mean[c] * e.mean[c]) / samples);
    return e;
}

} // namespace

TEST_CASE("glossy transport: the white furnace of the GGX lobe and of the coated diffuse term", "[specular][transport]") {
    for (double r : {0.1, 0.2, 0.4, 0.6, 0.8, 1.0})
        for (double theta_deg : {0.0, 45.0, 75.0}) {
            const double nv = std::cos(theta_deg * kPi / 180);
            const specular::TableEntry e = specular::table_entry(nv, r, 512);
            INFO("roughness " << r << " view " << theta_deg << " deg");
            {
                // A white metal under a uniform sky of radiance 1: the lobe's own albedo (F = 1).
                const Estimate m = floor_radiance(glossy_floor(float(r), 1, {1, 1, 1}, {0.04f, 0.04f, 0.04f}), theta_deg * kPi / 180, 4000);
                const double albedo = double(e.a.m0 + e.b.m0);
                CHECK(m.mean.y == Approx(albedo).margin(4 * m.std_error.y + 1e-3));
                CHECK(m.std_error.y < 0.02 * albedo); // 4 000 paths: importance sampling of the visible normals
            }
            {
                // A dielectric: the Lambertian term under its coat plus the lobe with F0 = 0.04.
                const double rho = 0.5, f0 = 0.04;
                const Estimate d =
                    floor_radiance(glossy_floor(float(r), 0, {0.5f, 0.5f, 0.5f}, {0.04f, 0.04f, 0.04f}), theta_deg * kPi / 180, 4000);
                const double want = rho * (1 - f0 * e.diffuse_a - e.diffuse_b) + f0 * e.a.m0 + e.b.m0;
                CHECK(d.mean.y == Approx(want).margin(4 * d.std_error.y + 1e-3));
            }
        }
}

TEST_CASE("glossy transport: a GGX floor under a lat-long map matches the map's pixel integral", "[specular][transport][environment]") {
    const int w = 64, h = 32;
    auto map = std::make_shared<Image>();
    map->width = w, map->height = h;
    map->pixels.resize(std::size_t(w) * std::size_t(h));
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            map->at(x, y) = Vec3f{0.2f + 0.01f * float(x % 7), 0.3f, 0.1f + 0.02f * float(y)};
    map->at(20, 9) = map->at(21, 9) = Vec3f{400, 300, 150};
    const Vec3f f0{0.9f, 0.6f, 0.3f};
    for (double r : {0.3, 0.7})
        for (double theta_deg : {20.0, 60.0}) {
            Scene s = glossy_floor(float(r), 1, f0, {0.04f, 0.04f, 0.04f});
            s.env.kind = Environment::Kind::map;
            s.env.map = map;
            s.env.rotation = 0.4f;
            const double theta = theta_deg * kPi / 180;
            const Vec3d wo{std::sin(theta), std::cos(theta), 0};
            // sum over pixels of L F brdf cos dOmega, each pixel split 24 x 24 (the lobe at 0.3 is
            // a few pixels wide); local frame: z = the floor's normal +y.
            const double alpha = ggx::alpha_of(r);
            const Vec3d wo_l{wo.x, wo.z, wo.y};
            Vec3d want{};
            const int k = 24;
            for (int y = 0; y < h; ++y) {
                const double z0 = std::cos(kPi * y / h), z1 = std::cos(kPi * (y + 1) / h), dO = (z0 - z1) / k * (2 * kPi / w / k);
                for (int x = 0; x < w; ++x) {
                    const Vec3d L(map->at(x, y));
                    for (int a = 0; a < k; ++a)
                        for (int b = 0; b < k; ++b) {
                            const double v = std::acos(z0 + (z1 - z0) * (a + 0.5) / k) / kPi;
                            const Vec3d d(EnvironmentLight::uv_to_dir(float((x + (b + 0.5) / k) / w), float(v), s.env.rotation));
                            const Vec3d wi{d.x, d.z, d.y};
                            if (!(wi.z > 0)) continue;
                            const Vec3d F = ggx::fresnel_schlick(Vec3d(f0), dot(wo_l, ggx::half_vector(wo_l, wi)));
                            want += F * L * (ggx::brdf(wo_l, wi, alpha) * wi.z * dO);
                        }
                }
            }
            const Estimate got = floor_radiance(s, theta, 40000);
            INFO("roughness " << r << " view " << theta_deg << " deg: want " << want.y << " got " << got.mean.y << " +- "
                              << got.std_error.y);
            for (int c = 0; c < 3; ++c)
                CHECK(got.mean[c] == Approx(want[c]).margin(4 * got.std_error[c] + 2e-3 * want[c]));
        }
}

TEST_CASE("glossy BSDF: reciprocal, and its bounce's density is the one eval reports", "[specular][transport]") {
    Material m;
    m.specular = true;
    Rng rng(5, 5);
    for (int trial = 0; trial < 200; ++trial) {
        m.roughness = 0.05f + 0.95f * rng.next_float();
        m.metallic = rng.next_float();
        const Vec3f albedo{rng.next_float(), rng.next_float(), rng.next_float()};
        const Vec3f n = normalize(Vec3f{rng.next_float() - 0.5f, rng.next_float() - 0.5f, rng.next_float() - 0.5f});
        auto above = [&](Rng& g) {
            Vec3f w = normalize(Vec3f{g.next_float() - 0.5f, g.next_float() - 0.5f, g.next_float() - 0.5f});
            return dot(w, n) < 0 ? -w : w;
        };
        const Vec3f a = above(rng), b = above(rng);
        float pa, pb;
        // f(a, b) cos(b) / cos(b) = f(b, a) cos(a) / cos(a)
        const Vec3f fab = GlossyBsdf(m, albedo, n, a).eval(b, pa) / dot(n, b), fba = GlossyBsdf(m, albedo, n, b).eval(a, pb) / dot(n, a);
        for (int c = 0; c < 3; ++c)
            CHECK(fab[c] == Approx(fba[c]).epsilon(1e-4).margin(1e-6));
        // A drawn direction's weight is f cos / pdf with the pdf eval gives it.
        const GlossyBsdf bsdf(m, albedo, n, a);
        Vec3f wi, weight;
        float pdf;
        if (bsdf.sample(rng.next_float(), rng.next_float(), rng.next_float(), wi, weight, pdf)) {
            float pe;
            const Vec3f fc = bsdf.eval(wi, pe);
            CHECK(pe == Approx(pdf).epsilon(1e-5));
            for (int c = 0; c < 3; ++c)
                CHECK(weight[c] == Approx(fc[c] / pe).epsilon(1e-5));
        }
    }
}
