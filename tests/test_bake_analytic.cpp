// Analytic scenes with known irradiance, checked through the baked volume (query) and through the
// brute-force reference, each within a tolerance derived from its own sample statistics.
#include "trace/integrator.hpp"
#include "trace/tracer.hpp"
#include <tprobe/bake.hpp>
#include <tprobe/core/sampling.hpp>
#include <tprobe/eval/query.hpp>
#include <tprobe/scene.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <memory>

using namespace tprobe;

namespace {

Scene scene_from(const std::string& json) {
    return parse_scene(json, "test.json", "./");
}

ProbeVolume bake_scene(const Scene& s, std::uint32_t rays, std::uint32_t bounces) {
    BakeOptions o;
    o.rays = rays;
    o.bounces = bounces;
    o.seed = 7;
    o = resolve_options(s, o);
    BakeStats st;
    return bake(s, o, st);
}

const ProbeRecord& probe_at(const ProbeVolume& v, int i, int j, int k) {
    const long q = v.find(0, i, j, k);
    REQUIRE(q >= 0);
    return v.probes[size_t(q)];
}

// Standard error of a decoded irradiance from the probe's own statistics: the mean term Y/4 carries
// the measured luma variance, the directional term v.N about a third of the trace variance of v
// (the proposal's estimate, 1.25x for the |v| in the ambient part). Grey scenes: luma = each channel.
double sigma_E(const ProbeRecord& p) {
    return std::sqrt(std::max(0.0f, p.var_luma)) / 4 + 1.25 * std::sqrt(std::max(0.0f, p.var_t_only) / 3);
}
// 4 standard errors plus a relative floor for the deterministic error of the representation.
double tolerance(const ProbeRecord& p, double expected, double floor_rel) {
    return 4 * sigma_E(p) + expected * floor_rel + 1e-9;
}

const Vec3d kNormals[] = {{0, 1, 0}, {0, -1, 0}, {1, 0, 0}, {0, 0, -1}, {0.6, 0.8, 0}, {-0.48, -0.6, 0.64}};

} // namespace

TEST_CASE("no geometry, uniform sky L: E = pi L for every normal", "[bake][analytic]") {
    const Scene s = scene_from(R"({"environment": {"type": "constant", "radiance": [0.5, 1.0, 2.0]},
        "probes": {"bounds": {"min": [0, 0, 0], "max": [1, 1, 1]}, "spacing": 1}})");
    const ProbeVolume v = bake_scene(s, 256, 2);
    REQUIRE(v.probes.size() == 8);
    for (const Vec3d& n : kNormals)
        for (Basis b : {Basis::tvec_ahd, Basis::tvec_linear, Basis::tvec_geomerics, Basis::sh1_linear, Basis::sh2, Basis::zh3}) {
            const Vec3f e = query_irradiance(v, {0.3, 0.6, 0.2}, n, b, in_air_lookup());
            CHECK(e.x == Approx(kPi * 0.5).epsilon(0.01));
            CHECK(e.y == Approx(kPi * 1.0).epsilon(0.01));
            CHECK(e.z == Approx(kPi * 2.0).epsilon(0.01));
        }
    const ReferenceResult r = reference_irradiance(s, {0, 0, 0}, {0.6, 0.8, 0}, 4096, 2, 1);
    CHECK(r.E.y == Approx(kPi).epsilon(1e-4)); // constant integrand: no variance
}

TEST_CASE("probe above a diffuse plane under a uniform sky", "[bake][analytic]") {
    // E(theta) = pi L (1 + cos)/2 + pi rho L (1 - cos)/2: linear in cos, so SH L1 (and the T-vector's
    // linear decode) reproduce it exactly; the plane is 2e4 across at height 1 (edge error ~1e-4).
    const double L = 1.0, rho = 0.5;
    const Scene s = scene_from(R"({"materials": {"m": {"albedo": 0.5}},
        "objects": [{"type": "quad", "corner": [-10000, 0, 10000], "u": [20000, 0, 0], "v": [0, 0, -20000], "material": "m"}],
        "environment": {"type": "constant", "radiance": 1.0},
        "probes": {"bounds": {"min": [-1, 0.5, -1], "max": [1, 1.5, 1]}, "spacing": 1, "band": 1.5}})");
    const ProbeVolume v = bake_scene(s, 1024, 3);
    const ProbeRecord& p = probe_at(v, 0, 1, 0);
    REQUIRE(p.valid);
    for (const Vec3d& n : kNormals) {
        const double c = n.y;
        const double exact = kPi * L * (1 + c) / 2 + kPi * rho * L * (1 - c) / 2;
        for (Basis b : {Basis::sh1_linear, Basis::tvec_linear, Basis::sh2}) {
            const Vec3f e = query_irradiance(v, {0, 1, 0}, n, b, in_air_lookup());
            CHECK(e.y == Approx(exact).margin(tolerance(p, exact, 0.01)));
        }
        const ReferenceResult r = reference_irradiance(s, {0, 1, 0}, n, 20000, 3, 3);
        CHECK(r.E.y == Approx(exact).margin(5 * r.std_error.y + 1e-3 * exact));
    }
}

TEST_CASE("furnace: inside a closed emissive diffuse sphere E = pi Le / (1 - rho)", "[bake][analytic]") {
    for (double rho : {0.5, 0.9}) {
        const double Le = 0.25;
        const std::string json = std::string(R"({"materials": {"m": {"albedo": )") + std::to_string(rho) +
                                 R"(, "emission": 0.25}},
            "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 4, "inside": true, "subdivisions": 24, "material": "m"}],
            "probes": {"spacing": 1, "band": 1.0}})";
        const Scene s = scene_from(json);
        const ProbeVolume v = bake_scene(s, 512, 400);
        const double exact = kPi * Le / (1 - rho);
        int checked = 0;
        Vec3d mean_e[6] = {};
        double mean_sigma = 0;
        for (const ProbeRecord& p : v.probes) {
            // Probes inside the sphere are all valid; outside ones that see mostly its back are not.
            if (length(v.nominal_position(p)) < 3.5) REQUIRE(p.valid);
            if (!p.valid || length(v.position(p)) > 3.9) continue;
            ++checked;
            // Energy (the mean over normals, Y/4) is tight: it carries only the luma noise.
            CHECK(p.t.Y / 4 == Approx(exact).margin(4 * std::sqrt(p.var_luma) / 4 + 0.01 * exact));
            for (int k = 0; k < 6; ++k) {
                const Vec3f e = irradiance_rgb(Decode::ahd, p.t, Vec3f(normalize(kNormals[k])));
                CHECK(e.y == Approx(exact).margin(tolerance(p, exact, 0.01)));
                mean_e[k] += Vec3d(e);
            }
            mean_sigma += sigma_E(p);
        }
        REQUIRE(checked > 10);
        // Averaged over the probes the directional noise shrinks like 1/sqrt(count).
        for (int k = 0; k < 6; ++k)
            CHECK(mean_e[k].y / checked == Approx(exact).margin(4 * mean_sigma / checked / std::sqrt(double(checked)) + 0.01 * exact));
        const ReferenceResult r = reference_irradiance(s, {1, -0.5, 2}, {0.6, 0.8, 0}, 20000, 400, 5);
        CHECK(r.E.y == Approx(exact).margin(5 * r.std_error.y + 1e-3 * exact));
    }
}

TEST_CASE("point light of intensity I, no geometry: E = I max(cos, 0) / d^2", "[bake][analytic]") {
    const Scene s = scene_from(R"({"lights": [{"type": "point", "position": [0, 3, 4], "intensity": [50, 25, 10]}],
        "probes": {"bounds": {"min": [0, 0, 0], "max": [0, 0, 0]}, "spacing": 1, "levels": 1}})");
    const ProbeVolume v = bake_scene(s, 64, 1);
    REQUIRE(v.probes.size() == 1);
    // Nothing but the point light: the delta-light part is the whole payload, bit for bit.
    const ProbeRecord& only = v.probes[0];
    CHECK(std::memcmp(&only.delta, &only.t, sizeof only.t) == 0);
    CHECK(only.delta.Y == Approx(luma(Vec3d{50, 25, 10}) / 25).epsilon(1e-6));
    // One delta light: its SH rebuilt from the T-vector is the bake's SH, to float rounding.
    const SHL2RGB<float> rebuilt = delta_light_sh(only.delta);
    for (int c = 0; c < 9; ++c)
        CHECK(length(rebuilt.c[c] - only.sh.c[c]) < 1e-5f * (1 + length(only.sh.c[0])));
    const Vec3d to = normalize(Vec3d{0, 3, 4});
    for (const Vec3d& n : kNormals) {
        const double c = std::max(0.0, dot(normalize(n), to));
        const Vec3f e = query_irradiance(v, {0, 0, 0}, n, Basis::tvec_ahd, in_air_lookup());
        CHECK(e.x == Approx(50 * c / 25).margin(1e-5));
        CHECK(e.z == Approx(10 * c / 25).margin(1e-5));
        const ReferenceResult r = reference_irradiance(s, {0, 0, 0}, n, 256, 1, 1);
        CHECK(r.E.x == Approx(50 * c / 25).margin(1e-5));
    }
}

TEST_CASE("the delta-light part: the point light's exact irradiance or zero in its shadow, the sampled light apart", "[bake][analytic]") {
    // A floor lit by a point light and an emissive panel, a box casting the point light's shadow.
    const Scene s = scene_from(R"({"materials": {"m": {"albedo": 0.5}, "lamp": {"albedo": 0, "emission": 4}},
        "objects": [{"type": "quad", "corner": [-3, 0, 3], "u": [6, 0, 0], "v": [0, 0, -6], "material": "m"},
                    {"type": "box", "min": [-0.5, 1.5, -0.5], "max": [0.5, 1.7, 0.5], "material": "m"},
                    {"type": "quad", "corner": [2, 2.5, -1], "u": [0, 0, 2], "v": [1, 0, 0], "material": "lamp"}],
        "lights": [{"type": "point", "position": [0, 2.5, 0], "intensity": [8, 6, 4]}],
        "probes": {"bounds": {"min": [-2, 0.25, -2], "max": [2, 1.25, 2]}, "spacing": 0.5, "levels": 1}})");
    const ProbeVolume v = bake_scene(s, 64, 2);
    const double I = luma(Vec3d{8, 6, 4});
    int lit = 0, shadowed = 0;
    for (const ProbeRecord& p : v.probes) {
        if (!p.valid) continue;
        const Vec3d x(v.lookup_position(p)), to = Vec3d{0, 2.5, 0} - x;
        // The segment to the light crosses the box's slab y in [1.5, 1.7] at |x|, |z| <= 0.5.
        const double t = (1.6 - x.y) / to.y;
        const Vec3d at = x + to * t;
        const bool blocked = std::fabs(at.x) < 0.5 && std::fabs(at.z) < 0.5;
        const bool grazing = std::fabs(std::fabs(at.x) - 0.5) < 0.05 || std::fabs(std::fabs(at.z) - 0.5) < 0.05;
        if (grazing) continue;
        INFO("probe at " << x.x << " " << x.y << " " << x.z);
        if (blocked) {
            CHECK(p.delta.Y == 0.0f);
            CHECK(p.delta.v == Vec3f{});
            ++shadowed;
        } else {
            CHECK(p.delta.Y == Approx(I / dot(to, to)).epsilon(1e-5));
            CHECK(dot(Vec3d(p.delta.v), normalize(to)) == Approx(p.delta.Y).epsilon(1e-5)); // v points at the light
            const Vec3d rgb(ycocg_to_rgb(BasicYCoCg<float>{p.delta.Y, p.delta.Co, p.delta.Cg}));
            CHECK(rgb.x == Approx(8 / dot(to, to)).epsilon(1e-5));
            CHECK(rgb.z == Approx(4 / dot(to, to)).epsilon(1e-5));
            ++lit;
        }
        // The panel and the bounces are sampled, so they are in t but not in the delta part.
        CHECK(p.t.Y > p.delta.Y + 0.01f);
    }
    CHECK(lit > 10);
    CHECK(shadowed > 3);
}

TEST_CASE("directional light E0, no geometry: E = E0 max(cos, 0)", "[bake][analytic]") {
    const Scene s = scene_from(R"({"lights": [{"type": "directional", "direction": [0, -1, -1], "irradiance": 3.0}],
        "probes": {"bounds": {"min": [0, 0, 0], "max": [0, 0, 0]}, "spacing": 1, "levels": 1}})");
    const ProbeVolume v = bake_scene(s, 64, 1);
    const Vec3d to = normalize(Vec3d{0, 1, 1});
    for (const Vec3d& n : kNormals) {
        const double c = std::max(0.0, dot(normalize(n), to));
        for (Basis b : {Basis::tvec_ahd, Basis::tvec_literal})
            CHECK(query_irradiance(v, {0, 0, 0}, n, b, in_air_lookup()).y == Approx(3 * c).margin(1e-5));
        // SH L1 linear's known error on a delta light: E0 (1/4 + cos/2), clamped.
        const double cs = dot(normalize(n), to);
        CHECK(query_irradiance(v, {0, 0, 0}, n, Basis::sh1_linear, in_air_lookup()).y ==
              Approx(std::max(0.0, 3 * (0.25 + 0.5 * cs))).margin(1e-4));
        CHECK(reference_irradiance(s, {0, 0, 0}, n, 256, 1, 1).E.y == Approx(3 * c).margin(1e-5));
    }
}

TEST_CASE("a map lookup left pending by radiance() adds up to the same bits", "[bake][environment]") {
    Scene s = scene_from(R"({"materials": {"m": {"albedo": 0.7}},
        "objects": [{"type": "quad", "corner": [-2, 0, 2], "u": [4, 0, 0], "v": [0, 0, -4], "material": "m"},
                    {"type": "box", "min": [-0.5, 0, -0.5], "max": [0.5, 1, 0.5], "material": "m"}],
        "environment": {"type": "constant", "radiance": 1.0}})");
    s.env.kind = Environment::Kind::map;
    s.env.map = std::make_shared<Image>();
    s.env.map->width = 32;
    s.env.map->height = 16;
    Rng pix(5);
    for (int i = 0; i < 32 * 16; ++i)
        s.env.map->pixels.push_back(Vec3f{pix.next_float(), pix.next_float(), 4 * pix.next_float()});
    const Tracer tracer(s);
    const Integrator integ(s, tracer, 4);
    Rng dirs(17);
    int pending = 0, first_segment = 0;
    for (std::uint64_t i = 0; i < 4000; ++i) {
        const Vec3f o{2 * dirs.next_float() - 1, 0.05f + 2 * dirs.next_float(), 2 * dirs.next_float() - 1};
        const float a1 = dirs.next_float(), a2 = dirs.next_float();
        const Vec3f d = uniform_sphere(a1, a2);
        for (bool with_first : {true, false}) {
            Rng r1(i, 3), r2(i, 3);
            FirstHit f1, f2;
            const Vec3f a = integ.radiance(o, d, r1, 0.0f, with_first ? &f1 : nullptr);
            EscapeLookup e;
            Vec3f b = integ.radiance(o, d, r2, 0.0f, with_first ? &f2 : nullptr, nullptr, &e);
            if (e.pending) {
                ++pending;
                first_segment += e.first_segment;
                b = b + integ.finish_escape(e, with_first ? &f2 : nullptr);
            }
            REQUIRE((a.x == b.x && a.y == b.y && a.z == b.z));
            REQUIRE((f1.emitted.x == f2.emitted.x && f1.emitted.z == f2.emitted.z && f1.light_pdf == f2.light_pdf));
        }
    }
    CHECK(pending > 1000);      // the lookups were deferred, both
    CHECK(first_segment > 200); // on the first segment and after bounces
    CHECK(pending - first_segment > 200);
}

TEST_CASE("no geometry, a lat-long map with a sun: reference and bake match the map's exact integrals", "[bake][analytic][environment]") {
    // Importance sampling of the map (with MIS against the cosine or uniform directions) must
    // leave the estimates unbiased: compare with the integrals of the piecewise-constant map.
    Scene s = scene_from(R"({"environment": {"type": "constant", "radiance": 1.0},
        "probes": {"bounds": {"min": [0, 0, 0], "max": [1, 1, 1]}, "spacing": 1}})");
    const int w = 64, h = 32;
    s.env.kind = Environment::Kind::map;
    s.env.map = std::make_shared<Image>();
    s.env.map->width = w;
    s.env.map->height = h;
    s.env.map->pixels.resize(size_t(w) * size_t(h));
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            s.env.map->at(x, y) = Vec3f{0.2f + 0.01f * float(x % 7), 0.3f, 0.1f + 0.02f * float(y)};
    s.env.map->at(20, 9) = s.env.map->at(21, 9) = Vec3f{400, 300, 150}; // a small, very bright sun
    s.env.rotation = 0.4f;
    const Vec3d n = normalize(Vec3d{0.3, 0.8, -0.4});
    // Exact integrals, each pixel split 16 x 16 uniformly in cos(theta) and phi.
    double E = 0, Y = 0;
    const int k = 16;
    for (int y = 0; y < h; ++y) {
        const double z0 = std::cos(kPi * y / h), z1 = std::cos(kPi * (y + 1) / h), dO = (z0 - z1) / k * (2 * kPi / w / k);
        for (int x = 0; x < w; ++x) {
            const double L = luma(Vec3d(s.env.map->at(x, y)));
            Y += L * (z0 - z1) * 2 * kPi / w;
            for (int a = 0; a < k; ++a)
                for (int b = 0; b < k; ++b) {
                    const double v = std::acos(z0 + (z1 - z0) * (a + 0.5) / k) / kPi;
                    const Vec3d d(EnvironmentLight::uv_to_dir(float((x + (b + 0.5) / k) / w), float(v), s.env.rotation));
                    E += L * std::max(0.0, dot(d, n)) * dO;
                }
        }
    }
    const ReferenceResult r = reference_irradiance(s, {0.5, 0.5, 0.5}, n, 200000, 2, 3);
    CHECK(luma(r.E) == Approx(E).margin(4 * luma(r.std_error) + 2e-3 * E));
    CHECK(luma(r.std_error) < 0.01 * E); // the sun is found by sampling, not by luck
    const ProbeVolume v = bake_scene(s, 1024, 2);
    for (const ProbeRecord& p : v.probes) {
        REQUIRE(p.valid);
        CHECK(double(p.t.Y) == Approx(Y).margin(4 * std::sqrt(double(p.var_luma)) + 1e-3 * Y));
    }
}

TEST_CASE("probe emitters: the table of a shipped scene's panel", "[bake][emitters]") {
    const Scene s = load_scene(std::string(TPROBE_SOURCE_DIR) + "/scenes/two-rooms/two-rooms.json");
    const Tracer tracer(s);
    const Integrator integ(s, tracer, 2);
    ProbeEmitters t;
    integ.probe_emitters(Vec3f{2.0f, 1.5f, 2.0f}, t);
    CHECK(t.active);
    CHECK(t.entries.size() == 2);
}

TEST_CASE("an emissive quad seen unshadowed: Y is its exact luma times solid angle at any ray count", "[bake][analytic][emitters]") {
    // A 1 m square lamp 1.5 m above the probe, facing down; nothing else.
    const Scene s = scene_from(R"({"materials": {"lamp": {"albedo": 0, "emission": [4, 3, 2]}},
        "objects": [{"type": "quad", "corner": [-0.5, 1.5, -0.5], "u": [1, 0, 0], "v": [0, 0, 1], "material": "lamp"}],
        "probes": {"bounds": {"min": [0, 0, 0], "max": [0, 0, 0]}, "spacing": 1, "band": 2, "levels": 1}})");
    // A centred a x b rectangle at distance d: omega = 4 asin(a b / sqrt((a^2 + 4 d^2)(b^2 + 4 d^2))),
    // and the integral of cos over it (four corner rectangles' form factors times pi, X = a / 2d,
    // Y = b / 2d) 2 [X / sqrt(1 + X^2) atan(Y / sqrt(1 + X^2)) + Y / sqrt(1 + Y^2) atan(X / sqrt(1 + Y^2))].
    const double omega = 4 * std::asin(1.0 / (1.0 + 4 * 2.25));
    const double X = 1.0 / 3, q = X / std::sqrt(1 + X * X), cos_integral = 4 * q * std::atan(q);
    const double le = luma(Vec3d{4, 3, 2});
    for (std::uint32_t rays : {8u, 64u}) {
        const ProbeVolume v = bake_scene(s, rays, 1);
        REQUIRE(v.probes.size() == 1);
        const ProbeRecord& p = v.probes[0];
        // Unshadowed, the estimate is the exact light: Y, v and colour, with no luma variance, and
        // it is all the exact part the denoiser keeps out of its filter.
        CHECK(p.t.Y == Approx(le * omega).epsilon(1e-6));
        CHECK(p.t.v.y == Approx(le * cos_integral).epsilon(1e-5));
        CHECK(std::fabs(p.t.v.x) < 1e-5 * p.t.Y);
        CHECK(std::fabs(p.t.v.z) < 1e-5 * p.t.Y);
        const Vec3d rgb(ycocg_to_rgb(BasicYCoCg<float>{p.t.Y, p.t.Co, p.t.Cg}));
        CHECK(rgb.x == Approx(4 * omega).epsilon(1e-5));
        CHECK(rgb.z == Approx(2 * omega).epsilon(1e-5));
        CHECK(p.var_luma < 1e-10f);
        CHECK(p.delta.Y == Approx(p.t.Y).epsilon(1e-6));
        CHECK(length(Vec3d(p.delta.v) - Vec3d(p.t.v)) < 1e-5 * p.t.Y);
        CHECK_FALSE(p.emitters_sampled);
        CHECK(std::memcmp(&p.delta_emitters, &p.delta, sizeof p.delta) == 0); // all of it the lamp's
        // SH L0 and L1 are the exact integrals (Y_1m = sqrt(3 / 4 pi) (y, z, x)); L2 Gauss-Legendre's
        // on Arvo's map, against a brute-force sum over 2^22 spherical-Fibonacci directions.
        CHECK(p.sh.c[0].x == Approx(4 * omega * 0.5 / std::sqrt(kPi)).epsilon(1e-5));
        CHECK(p.sh.c[1].x == Approx(4 * cos_integral * std::sqrt(3 / (4 * kPi))).epsilon(1e-5));
        if (rays == 8) {
            const std::uint32_t n = 1u << 22;
            double brute[9] = {};
            for (std::uint32_t i = 0; i < n; ++i) {
                const Vec3d d = spherical_fibonacci<double>(i, n);
                if (!(d.y > 0)) continue;
                const Vec3d hit = d * (1.5 / d.y);
                if (std::fabs(hit.x) > 0.5 || std::fabs(hit.z) > 0.5) continue;
                double y[9];
                sh::eval_basis9(d, y);
                for (int k = 0; k < 9; ++k)
                    brute[k] += 4 * y[k] * 4 * kPi / n;
            }
            for (int k = 4; k < 9; ++k)
                CHECK(p.sh.c[k].x == Approx(brute[k]).margin(2e-3 * std::fabs(brute[6]) + 1e-7));
        }
    }
}

TEST_CASE("an emissive quad in penumbra keeps its light in the sampled part and says so, fully shadowed has none", "[bake][emitters]") {
    // The lamp above, and a black blocker 1 m above the probe: over x < 0 it hides half the lamp
    // (penumbra), over all of it the whole lamp (shadow).
    const auto scene_with_blocker = [](double x_max) {
        return scene_from(R"({"materials": {"lamp": {"albedo": 0, "emission": [4, 3, 2]}, "black": {"albedo": 0}},
            "objects": [{"type": "quad", "corner": [-0.5, 1.5, -0.5], "u": [1, 0, 0], "v": [0, 0, 1], "material": "lamp"},
                        {"type": "quad", "corner": [-2, 1, -2], "u": [)" +
                          std::to_string(x_max + 2) + R"(, 0, 0], "v": [0, 0, 4], "material": "black"}],
            "probes": {"bounds": {"min": [0, 0, 0], "max": [0, 0, 0]}, "spacing": 1, "band": 2, "levels": 1}})");
    };
    const double le = luma(Vec3d{4, 3, 2}), omega = 4 * std::asin(1.0 / (1.0 + 4 * 2.25));
    const ProbeVolume half = bake_scene(scene_with_blocker(0.0), 64, 1);
    REQUIRE(half.probes.size() == 1);
    const ProbeRecord& p = half.probes[0];
    CHECK(p.emitters_sampled);
    CHECK(p.delta.Y == 0.0f); // no delta lights, and the lamp's light is not exact here
    CHECK(p.delta_emitters.Y == 0.0f);
    CHECK(p.t.Y > 0.3 * le * omega);
    CHECK(p.t.Y < 0.7 * le * omega); // about half the lamp
    const ProbeVolume shadow = bake_scene(scene_with_blocker(2.0), 64, 1);
    REQUIRE(shadow.probes.size() == 1);
    CHECK_FALSE(shadow.probes[0].emitters_sampled);
    CHECK(shadow.probes[0].t.Y == 0.0f);
    CHECK(shadow.probes[0].delta.Y == 0.0f);
}

TEST_CASE("probe emitters: sampled in their solid angle or over their area, the same light", "[bake][emitters]") {
    // A floor, a box shadowing part of it, and a 1 m lamp: one quad (2 triangles: solid-angle
    // sampling at the probes) or the same square as 9 x 9 quads (162 triangles, beyond
    // ProbeEmitters::kLimit: area sampling with MIS, as at path vertices). Both are unbiased, so
    // each probe's Y agrees within the two bakes' standard errors.
    auto scene_json = [](int split) {
        std::string lamp;
        for (int i = 0; i < split; ++i)
            for (int j = 0; j < split; ++j) {
                const double w = 1.0 / split;
                lamp += std::string(lamp.empty() ? "" : ",") + R"({"type": "quad", "corner": [)" + std::to_string(-0.5 + i * w) +
                        ", 2.5, " + std::to_string(-0.5 + j * w) + R"(], "u": [)" + std::to_string(w) + R"(, 0, 0], "v": [0, 0, )" +
                        std::to_string(w) + R"(], "material": "lamp"})";
            }
        return std::string(R"({"materials": {"m": {"albedo": 0.5}, "lamp": {"albedo": 0, "emission": [4, 3, 2]}},
            "objects": [{"type": "quad", "corner": [-3, 0, 3], "u": [6, 0, 0], "v": [0, 0, -6], "material": "m"},
                        {"type": "box", "min": [-0.9, 1.5, -0.2], "max": [0.1, 1.7, 0.8], "material": "m"},)") +
               lamp + R"(],
            "probes": {"bounds": {"min": [-2, 0.25, -2], "max": [2, 1.25, 2]}, "spacing": 0.5, "levels": 1}})";
    };
    const Scene solid = scene_from(scene_json(1)), area = scene_from(scene_json(9));
    {
        const Tracer tracer(solid);
        ProbeEmitters t;
        Integrator(solid, tracer, 1).probe_emitters(Vec3f{0, 1, 0}, t);
        REQUIRE(t.active);
        const Tracer tracer9(area);
        Integrator(area, tracer9, 1).probe_emitters(Vec3f{0, 1, 0}, t);
        REQUIRE(!t.active);
    }
    const ProbeVolume a = bake_scene(solid, 1024, 1), b = bake_scene(area, 1024, 1);
    REQUIRE(a.probes.size() == b.probes.size());
    // The exact part: the lamp's unoccluded light where every sample saw it, nothing where some
    // did not (penumbra: an estimate, left to the filter) or none did.
    {
        const Tracer tracer(solid);
        const Integrator integ(solid, tracer, 1);
        int exact = 0, not_exact = 0;
        for (const ProbeRecord& p : a.probes) {
            if (!p.valid) continue;
            ProbeEmitters t;
            integ.probe_emitters(Vec3f(a.position(p)), t);
            if (p.delta.Y > 0) {
                CHECK(p.delta.Y == Approx(t.total).epsilon(1e-5));
                CHECK(length(Vec3d(p.delta.v) - t.unoccluded_t.v) < 1e-5 * t.total);
                ++exact;
            } else {
                CHECK(p.delta.Y == 0.0f);
                CHECK(p.delta.v == Vec3f{});
                ++not_exact;
            }
        }
        CHECK(exact > 10);
        CHECK(not_exact > 3);
    }
    int compared = 0;
    double chi2 = 0, chi2_v = 0;
    for (size_t i = 0; i < a.probes.size(); ++i) {
        const ProbeRecord &p = a.probes[i], &q = b.probes[i];
        if (!p.valid || !q.valid) continue;
        const double se = std::sqrt(double(p.var_luma) + double(q.var_luma));
        INFO("probe " << i << " Y " << p.t.Y << " against " << q.t.Y << " se " << se);
        CHECK(std::fabs(p.t.Y - q.t.Y) < 5 * se + 1e-6 * q.t.Y);
        chi2 += (p.t.Y - q.t.Y) * (p.t.Y - q.t.Y) / (se * se + 1e-30);
        // v: the area bake's measured trace variance bounds the difference's (the solid-angle
        // bake's v is exact where unshadowed and no noisier elsewhere); per component, a third.
        const Vec3d dv = Vec3d(p.t.v) - Vec3d(q.t.v);
        chi2_v += dot(dv, dv) / (2 * double(q.var_v) + 1e-30);
        ++compared;
    }
    REQUIRE(compared > 50);
    CHECK(chi2 / compared < 2.0);
    CHECK(chi2_v / compared < 2.0);
}

TEST_CASE("an emissive quad filling much of the sky: SH L2 within 0.3% of brute force on split triangles", "[bake][analytic][emitters]") {
    // The 1 m lamp 0.3 m above the probe: each triangle subtends about 1.6 sr, beyond
    // ProbeEmitters::kSplitSolidAngle, so its L2 quadrature runs on 2 x 2 sub-squares.
    const Scene s = scene_from(R"({"materials": {"lamp": {"albedo": 0, "emission": [4, 3, 2]}},
        "objects": [{"type": "quad", "corner": [-0.5, 0.3, -0.5], "u": [1, 0, 0], "v": [0, 0, 1], "material": "lamp"}],
        "probes": {"bounds": {"min": [0, 0, 0], "max": [0, 0, 0]}, "spacing": 1, "band": 2, "levels": 1}})");
    const ProbeVolume v = bake_scene(s, 8, 1);
    REQUIRE(v.probes.size() == 1);
    const ProbeRecord& p = v.probes[0];
    const Vec3d x(v.position(p));
    const double omega = 4 * std::asin(1.0 / std::sqrt((1 + 4 * (0.3 - x.y) * (0.3 - x.y)) * (1 + 4 * (0.3 - x.y) * (0.3 - x.y))));
    REQUIRE(omega > 2 * ProbeEmitters::kSplitSolidAngle);
    CHECK(p.t.Y == Approx(luma(Vec3d{4, 3, 2}) * omega).epsilon(1e-6));
    const std::uint32_t n = 1u << 22;
    double brute[9] = {};
    for (std::uint32_t i = 0; i < n; ++i) {
        const Vec3d d = spherical_fibonacci<double>(i, n);
        if (!(d.y > 0)) continue;
        const Vec3d hit = x + d * ((0.3 - x.y) / d.y);
        if (std::fabs(hit.x) > 0.5 || std::fabs(hit.z) > 0.5) continue;
        double y[9];
        sh::eval_basis9(d, y);
        for (int k = 0; k < 9; ++k)
            brute[k] += 4 * y[k] * 4 * kPi / n;
    }
    double largest = 0;
    for (int k = 4; k < 9; ++k)
        largest = std::max(largest, std::fabs(brute[k]));
    for (int k = 4; k < 9; ++k)
        CHECK(p.sh.c[k].x == Approx(brute[k]).margin(3e-3 * largest));
}
