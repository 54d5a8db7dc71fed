// Extremes end to end: far from the origin, tiny scenes, a very bright sun, a black scene. Each
// bake must stay finite and match the analytic answer (and `reference`) within its tolerance.
#include <tprobe/bake.hpp>
#include <tprobe/eval/query.hpp>
#include <tprobe/scene.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <sstream>

using namespace tprobe;

namespace {

// A plane of albedo 0.5 under a uniform sky of radiance 1, scaled by s and moved by (t, 0, t);
// the probe bounds hold the probes one spacing above it.
Scene plane_scene(double s, double t) {
    std::ostringstream j;
    j.precision(17);
    j << R"({"materials": {"m": {"albedo": 0.5}}, "objects": [{"type": "quad", "corner": [)" << (t - 1e4 * s) << ", 0, " << (t + 1e4 * s)
      << R"(], "u": [)" << 2e4 * s << R"(, 0, 0], "v": [0, 0, )" << -2e4 * s << R"(], "material": "m"}],
        "environment": {"type": "constant", "radiance": 1.0},
        "probes": {"bounds": {"min": [)"
      << (t - s) << ", " << 0.5 * s << ", " << (t - s) << R"(], "max": [)" << (t + s) << ", " << 1.5 * s << ", " << (t + s)
      << R"(]}, "spacing": )" << s << R"(, "band": 1.5}, "bake": {"rays": 512, "bounces": 3}})";
    return parse_scene(j.str(), "plane.json", "./");
}

// Returns how many normals were checked against the analytic answer.
int check_plane(double s, double t) {
    const Scene sc = plane_scene(s, t);
    const BakeOptions o = resolve_options(sc, BakeOptions{});
    BakeStats st;
    const ProbeVolume v = bake(sc, o, st);
    const Vec3d at{t, s, t};
    const long q = v.find(0, std::int32_t(std::lround(t / s)), 1, std::int32_t(std::lround(t / s)));
    REQUIRE(q >= 0);
    const ProbeRecord& p = v.probes[size_t(q)];
    REQUIRE(p.valid);
    for (const ProbeRecord& r : v.probes)
        REQUIRE((std::isfinite(r.t.Y) && std::isfinite(r.t.v.x) && std::isfinite(r.sh.c[4].y)));
    const double sigma = std::sqrt(p.var_luma) / 4 + 1.25 * std::sqrt(p.var_t_only / 3);
    int checked = 0;
    for (const Vec3d n : {Vec3d{0, 1, 0}, Vec3d{1, 0, 0}, Vec3d{0, -1, 0}}) {
        const double exact = kPi * (1 + n.y) / 2 + kPi * 0.5 * (1 - n.y) / 2;
        CHECK(query_irradiance(v, at, n, Basis::sh1_linear, in_air_lookup()).y == Approx(exact).margin(4 * sigma + 0.01 * exact));
        const ReferenceResult r = reference_irradiance(sc, at, n, 8192, 3, 2);
        CHECK(r.E.y == Approx(exact).margin(5 * r.std_error.y + 0.01 * exact));
        ++checked;
    }
    return checked;
}

} // namespace

TEST_CASE("extremes: a scene 1e5 units from the origin", "[extremes]") {
    CHECK(check_plane(1.0, 1e5) == 3);
}

TEST_CASE("extremes: a scene 1e-3 units across", "[extremes]") {
    CHECK(check_plane(1e-3 / 2, 0.0) == 3);
}

TEST_CASE("extremes: a sun of 1e5 W m^-2 over a plane", "[extremes]") {
    const Scene sc = parse_scene(R"({"materials": {"m": {"albedo": 0.5}},
        "objects": [{"type": "quad", "corner": [-10000, 0, 10000], "u": [20000, 0, 0], "v": [0, 0, -20000], "material": "m"}],
        "lights": [{"type": "directional", "direction": [0, -1, 0], "irradiance": 1e5, "angular_radius_deg": 0.27}],
        "probes": {"bounds": {"min": [0, 0.5, 0], "max": [0, 1.5, 0]}, "spacing": 1, "band": 1.5},
        "bake": {"rays": 256, "bounces": 2}})",
                                 "sun.json", "./");
    BakeStats st;
    const ProbeVolume v = bake(sc, resolve_options(sc, BakeOptions{}), st);
    REQUIRE(st.rejected_samples == 0);
    const long q = v.find(0, 0, 1, 0);
    REQUIRE(q >= 0);
    // Exact: facing the sun E0 (a 0.27 degree disc: cos = 1 - 1e-5); facing the plane, its radiance
    // 0.5 E0 / pi over the lower hemisphere gives 0.5 E0. SH L1 linear has its known error on the
    // (near-)delta sun, E0 (1/4 + c/2), plus the plane's exact 0.5 E0 (1 - c)/2: 0.75 E0 up, 0.25 E0 down.
    CHECK(std::isfinite(query_irradiance(v, {0, 1, 0}, {0, 1, 0}, Basis::tvec_ahd, in_air_lookup()).y));
    CHECK(query_irradiance(v, {0, 1, 0}, {0, 1, 0}, Basis::sh1_linear, in_air_lookup()).y == Approx(0.75e5).epsilon(0.03));
    CHECK(query_irradiance(v, {0, 1, 0}, {0, -1, 0}, Basis::sh1_linear, in_air_lookup()).y == Approx(0.25e5).epsilon(0.03));
    CHECK(reference_irradiance(sc, {0, 1, 0}, {0, 1, 0}, 4096, 2, 1).E.y == Approx(1e5).epsilon(1e-3));
    CHECK(reference_irradiance(sc, {0, 1, 0}, {0, -1, 0}, 8192, 2, 1).E.y == Approx(0.5e5).epsilon(0.02));
}

TEST_CASE("extremes: a black scene bakes to exact zeros", "[extremes]") {
    const Scene sc = parse_scene(R"({"objects": [{"type": "box", "min": [0, 0, 0], "max": [4, 3, 4], "inside": true}],
        "probes": {"spacing": 1}, "bake": {"rays": 32, "bounces": 3}})",
                                 "black.json", "./");
    BakeStats st;
    const ProbeVolume v = bake(sc, resolve_options(sc, BakeOptions{}), st);
    REQUIRE(st.placement.valid > 0);
    for (const ProbeRecord& p : v.probes) {
        if (!p.valid) continue;
        REQUIRE(p.t.Y == 0.0f);
        REQUIRE(p.var_luma == 0.0f);
        const Vec3f e = irradiance_rgb(Decode::ahd, p.t, Vec3f{0, 1, 0});
        REQUIRE((e.x == 0.0f && e.y == 0.0f && e.z == 0.0f));
    }
    CHECK(query_irradiance(v, {2, 1.5, 2}, {0, 1, 0}, Basis::sh2, in_air_lookup()).y == 0.0f);
}
