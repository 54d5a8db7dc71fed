// The lookup rule (visibility.hpp): the surface tools (normal bias, backface weight, tangent-plane
// cut) apply in proportion to the presence of a surface under the point, so a lookup in open air
// is plain trilinear with the visibility test, and one on a surface is the surface rule.
#include "bake_helpers.hpp"

#include <tprobe/core/sampling.hpp>
#include <tprobe/core/visibility.hpp>
#include <tprobe/eval/query.hpp>
#include <tprobe/export.hpp>
#include <tprobe/runtime/runtime.hpp>

#include "trace/integrator.hpp"
#include "trace/tracer.hpp"

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <cmath>
#include <random>

using namespace tprobe;

TEST_CASE("lookup rule: a corner's surface evidence is 1 near its plane, 0 far from it, linear between", "[lookup][visibility]") {
    // A probe at the origin whose every downward direction sees a floor 1 spacing below it.
    PlaneCode codes[kFreeDirections] = {};
    for (int z = -1; z <= 1; ++z)
        for (int y = -1; y <= 1; ++y)
            for (int x = -1; x <= 1; ++x)
                if (y < 0) codes[free_direction(x, y, z)] = plane_code(Vec3f{float(x), -1.0f, float(z)}, Vec3f{0, -1, 0});
    const VisibilityData data = encode_visibility(codes);
    ProbeView v;
    v.free = data.data();
    const float h = 2.0f; // world units per spacing
    auto evidence_at_height = [&](float y) { return corner_surface_evidence(v, Vec3f{0, -y * h, 0}, 1.0f / h); };
    const float plane = plane_offset(codes[free_direction(0, -1, 0)].offset);   // the stored plane's distance (rounded)
    CHECK(evidence_at_height(plane) == 1.0f);                                   // on the floor
    CHECK(evidence_at_height(plane - 0.05f) == 1.0f);                           // within kSurfaceNear
    CHECK(evidence_at_height(plane - 0.5f) == 0.0f);                            // beyond kSurfaceFar
    CHECK(evidence_at_height(plane - 0.2f) == Approx(0.5f).margin(0.02f));      // halfway along the ramp
    CHECK(corner_surface_evidence(v, Vec3f{0, 0.5f * h, 0}, 1.0f / h) == 0.0f); // above the probe: no plane that way
    // No valid corner: the surface rule, as before.
    ProbeView none[8];
    const bool absent[8] = {};
    CHECK(surface_presence(Vec3f{0, 0, 0}, h, 0.5f, 0.5f, 0.5f, none, absent) == 1.0f);
}

namespace {
// A point light 2 m above a probe in empty space (spacing 0.1, the nearest surface 4.5 spacings
// below): the light arrives from one direction, which the T-vector's `ahd` decode holds exactly.
Scene point_light_scene() {
    const nlohmann::json j = {
        {"materials", {{"m", {{"albedo", 0.5}}}}},
        {"objects", {{{"type", "quad"}, {"corner", {-50, -0.45, -50}}, {"u", {0, 0, 100}}, {"v", {100, 0, 0}}, {"material", "m"}}}},
        {"lights", {{{"type", "point"}, {"position", {0, 2, 0}}, {"intensity", 10.0}}}},
        {"probes", {{"spacing", 0.1}, {"bounds", {{"min", {-0.3, -0.3, -0.3}}, {"max", {0.3, 0.3, 0.3}}}}, {"levels", 1}, {"band", 16.0}}},
        {"bake", {{"rays", 64}, {"bounces", 0}}}};
    return parse_scene(j.dump(), "point-light.json", "./");
}
} // namespace

TEST_CASE("lookup rule: in open air a point light's irradiance is exact at every normal, at and between probes", "[lookup]") {
    const Scene scene = point_light_scene();
    const ProbeVolume vol = tprobe_test::bake_resolved(scene, BakeOptions{});
    // The T-vector's ahd decode (exact for one light by construction) and the default export
    // (tl2 in half: its dominant light is shaded exactly, tl2.hpp).
    struct Case {
        const char* name;
        Basis basis;
        ExportOptions export_options;
    };
    ExportOptions ahd;
    ahd.tl2 = false, ahd.half = false, ahd.decode = "ahd";
    for (const Case& c : {Case{"ahd", Basis::tvec_ahd, ahd}, Case{"default tl2", Basis::tl2, ExportOptions{}}}) {
        INFO(c.name);
        ExportStats es;
        const std::string bytes = export_nanovdb_bytes(vol, c.export_options, es);
        const rt::AlignedBytes data(bytes.data(), bytes.size());
        rt::Volume rv;
        REQUIRE(rv.load(data.data(), data.size()) == rt::Status::ok);
        std::mt19937 g(3);
        std::uniform_real_distribution<double> u(0, 1), at(-0.2, 0.2);
        int checked = 0;
        for (int k = 0; k < 200; ++k) {
            const Vec3d p = k < 100 ? Vec3d{0, 0, 0} : Vec3d{at(g), at(g), at(g)}; // at a probe, then anywhere between
            const double a = u(g), b = u(g);
            const Vec3d n = uniform_sphere(a, b);
            const Vec3d to_light = Vec3d{0, 2, 0} - p;
            const double d2 = dot(to_light, to_light);
            const double exact = 10.0 / d2 * std::max(0.0, dot(n, to_light) / std::sqrt(d2));
            const Vec3f q = query_irradiance(vol, p, n, c.basis, LookupOptions{});
            INFO("p " << p.x << "," << p.y << "," << p.z << " n " << n.x << "," << n.y << "," << n.z << ": " << q.y << " against "
                      << exact);
            // Within 3%, and 0.2% of the light's full irradiance where the exact value is near 0.
            CHECK(std::fabs(q.y - exact) <= 0.03 * exact + 0.002 * 10.0 / d2);
            const float pf[3] = {float(p.x), float(p.y), float(p.z)}, nf[3] = {float(n.x), float(n.y), float(n.z)};
            float rgb[3];
            REQUIRE(rv.sample(pf, nf, rgb));
            CHECK(std::fabs(rgb[1] - exact) <= 0.03 * exact + 0.002 * 10.0 / d2); // the runtime, from the exported file
            ++checked;
        }
        CHECK(checked == 200);
        // The grazing normal of the issue that asked for this rule, at the probe.
        const Vec3d grazing = normalize(Vec3d{0.84, 0.083, -0.53});
        const double exact = 10.0 / 4.0 * grazing.y;
        CHECK(query_irradiance(vol, {0, 0, 0}, grazing, c.basis, LookupOptions{}).y == Approx(exact).epsilon(0.03));
    }
}

TEST_CASE("lookup rule: in the Cornell box's air the default lookup is as good as plain trilinear, on its surfaces the surface rule",
          "[lookup]") {
    const Scene scene = load_scene(tprobe_test::source_path("scenes/cornell-box/cornell-box.json"));
    const ProbeVolume vol = tprobe_test::bake_shipped("scenes/cornell-box/cornell-box.json", 64);
    const Tracer tracer(scene);
    const TraceContext ctx(scene, scene.bake.bounces);
    Vec3d lo, hi;
    scene.probe_bounds(lo, hi);
    std::mt19937 g(9);
    std::uniform_real_distribution<double> u(0, 1);
    double se_default = 0, se_plain = 0, r2 = 0;
    int points = 0;
    while (points < 400) {
        const Vec3d p{lo.x + (hi.x - lo.x) * u(g), lo.y + (hi.y - lo.y) * u(g), lo.z + (hi.z - lo.z) * u(g)};
        if (inside_geometry(tracer, Vec3f(p))) continue;
        const double u1 = u(g), u2 = u(g);
        const Vec3d n = uniform_sphere(u1, u2);
        const Vec3d ref = reference_irradiance(ctx, p, n, 512, 7 + std::uint64_t(points)).E;
        const double r = 0.25 * ref.x + 0.5 * ref.y + 0.25 * ref.z;
        auto luma_of = [&](const LookupOptions& o) {
            const Vec3f e = query_irradiance(vol, p, n, Basis::tl2, o);
            return 0.25 * e.x + 0.5 * e.y + 0.25 * e.z;
        };
        const double a = luma_of(LookupOptions{}), b = luma_of(in_air_lookup());
        se_default += (a - r) * (a - r), se_plain += (b - r) * (b - r), r2 += r * r;
        ++points;
    }
    const double rmse_default = std::sqrt(se_default / r2), rmse_plain = std::sqrt(se_plain / r2);
    INFO("air: default " << rmse_default << ", plain trilinear " << rmse_plain);
    CHECK(rmse_default <= 1.1 * rmse_plain);
    // On the floor the surface rule applies whole: the lookup is neither plain trilinear nor a
    // biased one without the backface weight.
    const Vec3d floor_point{278, 0, 280}, up{0, 1, 0};
    const float on_floor = query_irradiance(vol, floor_point, up, Basis::tl2, LookupOptions{}).y;
    CHECK(on_floor != query_irradiance(vol, floor_point, up, Basis::tl2, in_air_lookup()).y);
    LookupOptions biased_plain = in_air_lookup();
    biased_plain.normal_bias = 0.25f;
    CHECK(on_floor != query_irradiance(vol, floor_point, up, Basis::tl2, biased_plain).y);
}
