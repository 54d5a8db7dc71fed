// Points on surfaces and two-sided walls: the cases a user meets first.
// - `reference` exactly on a floor, a wall and a box top equals `reference` just above it (the ray
//   origin is lifted off the surface, scale-aware), also 1e5 units from the origin and at 1e-3 scale.
// - Walls facing out with two-sided materials place and light probes as walls facing in do.
#include "cli_helpers.hpp"

#include <tprobe/bake.hpp>
#include <tprobe/eval/query.hpp>
#include <tprobe/export.hpp>
#include <tprobe/runtime/runtime.hpp>
#include <tprobe/scene.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>

using namespace tprobe;
using namespace tprobe_test;

namespace {

// The shipped Cornell box with every object scaled by s and moved by (t, t, t).
Scene cornell_transformed(double s, double t) {
    nlohmann::json j = nlohmann::json::parse(read_bytes(source_path("scenes/cornell-box/cornell-box.json")));
    for (auto& o : j["objects"])
        o["transform"] = {{"scale", s}, {"translate", {t, t, t}}};
    j.erase("probes");
    j.erase("cameras");
    return parse_scene(j.dump(), "cornell-transformed.json", source_path("scenes/cornell-box") + "/");
}

} // namespace

TEST_CASE("reference: a point exactly on a surface gets the irradiance arriving there", "[reference][extremes]") {
    struct Spot {
        const char* what;
        Vec3d p, n;
    };
    const Spot spots[] = {
        {"floor", {278, 0, 280}, {0, 1, 0}}, {"back wall", {278, 274, 559.2}, {0, 0, -1}}, {"short block top", {186, 165, 169}, {0, 1, 0}}};
    for (const auto& st : {std::pair<double, double>{1, 0}, {1, 1e5}, {1e-3, 0}}) {
        const Scene sc = cornell_transformed(st.first, st.second);
        for (const Spot& s : spots) {
            INFO(s.what << " at scale " << st.first << ", offset " << st.second);
            const Vec3d on = s.p * st.first + Vec3d{st.second, st.second, st.second};
            const Vec3d above = on + s.n * (1e-4 * 556 * st.first); // 1e-4 of the box's size
            const ReferenceResult a = reference_irradiance(sc, on, s.n, 16384, 3, 7);
            const ReferenceResult b = reference_irradiance(sc, above, s.n, 16384, 3, 8);
            REQUIRE(b.E.y > 0.1);
            CHECK(std::fabs(a.E.y - b.E.y) <= 4 * std::hypot(a.std_error.y, b.std_error.y));
            CHECK(std::fabs(a.E.x - b.E.x) <= 4 * std::hypot(a.std_error.x, b.std_error.x));
        }
    }
}

namespace {

// A 1 x 1 x 1 open box (no front wall, like the Cornell box) of two-sided or one-sided quads, lit
// by a point light inside; `out` winds every wall to face out of the box.
Scene open_box(bool out, bool two_sided) {
    struct Wall {
        Vec3d corner, u, v; // u x v faces into the box
    };
    const Wall walls[] = {{{0, 0, 0}, {0, 0, 1}, {1, 0, 0}},  // floor
                          {{0, 1, 0}, {1, 0, 0}, {0, 0, 1}},  // ceiling
                          {{0, 0, 1}, {0, 1, 0}, {1, 0, 0}},  // back
                          {{0, 0, 0}, {0, 1, 0}, {0, 0, 1}},  // left
                          {{1, 0, 0}, {0, 0, 1}, {0, 1, 0}}}; // right
    nlohmann::json objs = nlohmann::json::array();
    auto arr = [](const Vec3d& v) { return nlohmann::json{v.x, v.y, v.z}; };
    for (const Wall& w : walls)
        objs.push_back(
            {{"type", "quad"}, {"corner", arr(w.corner)}, {"u", arr(out ? w.v : w.u)}, {"v", arr(out ? w.u : w.v)}, {"material", "wall"}});
    const nlohmann::json j = {{"materials", {{"wall", {{"albedo", 0.6}, {"two_sided", two_sided}}}}},
                              {"objects", objs},
                              {"lights", {{{"type", "point"}, {"position", {0.5, 0.8, 0.6}}, {"intensity", 1.0}}}},
                              {"probes", {{"spacing", 0.2}, {"band", 1.0}}},
                              {"bake", {{"rays", 256}, {"bounces", 2}, {"seed", 3}}}};
    return parse_scene(j.dump(), out ? "box-out.json" : "box-in.json", "./");
}

// The same open box as one OBJ shape (one part), written to `path`.
Scene open_box_one_part(bool out, const std::string& path) {
    std::ostringstream obj;
    const double walls[5][9] = {{0, 0, 0, 0, 0, 1, 1, 0, 0},
                                {0, 1, 0, 1, 0, 0, 0, 0, 1},
                                {0, 0, 1, 0, 1, 0, 1, 0, 0},
                                {0, 0, 0, 0, 1, 0, 0, 0, 1},
                                {1, 0, 0, 0, 0, 1, 0, 1, 0}}; // corner, u, v; u x v faces in
    int v = 1;
    for (const auto& w : walls) {
        const Vec3d c{w[0], w[1], w[2]}, u{w[3], w[4], w[5]}, vv{w[6], w[7], w[8]};
        for (const Vec3d& q : {c, c + u, c + u + vv, c + vv})
            obj << "v " << q.x << " " << q.y << " " << q.z << "\n";
        if (out)
            obj << "f " << v << " " << v + 3 << " " << v + 2 << " " << v + 1 << "\n";
        else
            obj << "f " << v << " " << v + 1 << " " << v + 2 << " " << v + 3 << "\n";
        v += 4;
    }
    write_text(path, obj.str());
    const nlohmann::json j = {{"materials", {{"wall", {{"albedo", 0.6}, {"two_sided", true}}}}},
                              {"objects", {{{"type", "obj"}, {"file", path}, {"material", "wall"}}}},
                              {"lights", {{{"type", "point"}, {"position", {0.5, 0.8, 0.6}}, {"intensity", 1.0}}}},
                              {"probes", {{"spacing", 0.2}, {"band", 1.0}}},
                              {"bake", {{"rays", 16}, {"bounces", 1}, {"seed", 3}}}};
    return parse_scene(j.dump(), path + ".json", "/");
}

ProbeVolume bake_scene(const Scene& s, BakeStats& st) {
    const BakeOptions o = resolve_options(s, BakeOptions{});
    return bake(s, o, st);
}

bool strictly_inside_box(const ProbeVolume& v, const ProbeRecord& p) {
    const Vec3d q = v.position(p);
    return q.x > 0 && q.x < 1 && q.y > 0 && q.y < 1 && q.z > 0 && q.z < 1;
}

} // namespace

TEST_CASE("placement: two-sided walls facing out give the probes and lighting of walls facing in", "[placement][two-sided]") {
    BakeStats s_in, s_out, s_one;
    const ProbeVolume in = bake_scene(open_box(false, true), s_in);
    const ProbeVolume out = bake_scene(open_box(true, true), s_out);
    CHECK(s_out.placement.valid == s_in.placement.valid);
    CHECK(s_out.placement.candidates == s_in.placement.candidates);
    std::size_t inside = 0;
    for (const ProbeRecord& p : out.probes)
        if (strictly_inside_box(out, p)) {
            ++inside;
            CHECK(p.valid);
        }
    CHECK(inside > 50);
    // The same probe-lit irradiance on the inner faces: lookups on the surfaces, normals into the
    // box, through the runtime header as a renderer makes them.
    ExportStats xs;
    const std::string bytes_in = export_nanovdb_bytes(in, ExportOptions{}, xs), bytes_out = export_nanovdb_bytes(out, ExportOptions{}, xs);
    const rt::AlignedBytes data_in(bytes_in.data(), bytes_in.size()), data_out(bytes_out.data(), bytes_out.size());
    rt::Volume rt_in, rt_out;
    REQUIRE(rt_in.load(data_in.data(), data_in.size()) == rt::Status::ok);
    REQUIRE(rt_out.load(data_out.data(), data_out.size()) == rt::Status::ok);
    auto probe_lit = [](const rt::Volume& v, const Vec3d& p, const Vec3d& n) {
        const float pf[3] = {float(p.x), float(p.y), float(p.z)}, nf[3] = {float(n.x), float(n.y), float(n.z)};
        float rgb[3] = {0, 0, 0};
        REQUIRE(v.sample(pf, nf, rgb));
        return double(rgb[1]);
    };
    const std::pair<Vec3d, Vec3d> lookups[] = {{{0.3, 0, 0.5}, {0, 1, 0}}, {{0.7, 0, 0.3}, {0, 1, 0}},  {{0.5, 0.5, 1}, {0, 0, -1}},
                                               {{0, 0.5, 0.5}, {1, 0, 0}}, {{1, 0.3, 0.7}, {-1, 0, 0}}, {{0.5, 1, 0.5}, {0, -1, 0}}};
    for (const auto& l : lookups) {
        INFO("at " << l.first.x << "," << l.first.y << "," << l.first.z);
        const double a = probe_lit(rt_in, l.first, l.second), b = probe_lit(rt_out, l.first, l.second);
        CHECK(a > 0.05);
        CHECK(b == Approx(a).epsilon(0.02));
    }
    // Probes behind the walls, outside the box, are read as one-sided walls facing in read them.
    BakeStats s_one_in;
    bake_scene(open_box(false, false), s_one_in);
    CHECK(double(s_out.placement.valid) == Approx(double(s_one_in.placement.valid)).epsilon(0.05)); // probes on the wall planes differ
    // One-sided walls facing out make the box's inside read as solid: the rule follows the material.
    const ProbeVolume one = bake_scene(open_box(true, false), s_one);
    std::size_t inside_valid_one_sided = 0;
    for (const ProbeRecord& p : one.probes)
        inside_valid_one_sided += strictly_inside_box(one, p) && p.valid;
    CHECK(inside_valid_one_sided < inside / 2);
}

TEST_CASE("placement: a two-sided object that bounds a solid still keeps probes out of it", "[placement][two-sided]") {
    // A two-sided slab (a box object) standing on a two-sided floor sheet; probes every 0.1.
    const nlohmann::json j = {{"materials", {{"m", {{"albedo", 0.5}, {"two_sided", true}}}}},
                              {"objects",
                               {{{"type", "quad"}, {"corner", {-1, 0, -1}}, {"u", {0, 0, 2}}, {"v", {2, 0, 0}}, {"material", "m"}},
                                {{"type", "box"}, {"min", {-0.25, 0, -0.25}}, {"max", {0.25, 0.55, 0.25}}, {"material", "m"}}}},
                              {"environment", {{"type", "constant"}, {"radiance", 1.0}}},
                              {"probes", {{"spacing", 0.1}, {"band", 1.0}}},
                              {"bake", {{"rays", 16}, {"bounces", 1}}}};
    const Scene sc = parse_scene(j.dump(), "slab.json", "./");
    BakeStats st;
    const ProbeVolume v = bake_scene(sc, st);
    CHECK(st.placement.two_sided_solid_parts == 1); // the box
    CHECK(st.placement.two_sided_sheet_parts == 1); // the floor
    std::size_t inside = 0;
    for (const ProbeRecord& p : v.probes) {
        const Vec3d q = v.position(p);
        const bool in_box = std::fabs(q.x) < 0.24 && std::fabs(q.z) < 0.24 && q.y > 0.01 && q.y < 0.54;
        if (in_box && p.valid) ++inside;
        // Probes on the floor sheet (y = 0) go up, where the scene is, not into the void below.
        const bool on_floor = std::fabs(q.x) < 0.99 && std::fabs(q.z) < 0.99 && (std::fabs(q.x) > 0.3 || std::fabs(q.z) > 0.3);
        if (p.j == 0 && p.valid && on_floor) CHECK(q.y > 0);
    }
    CHECK(inside == 0); // every candidate inside the slab ended invalid or was moved out of it
}

TEST_CASE("placement: an open room of two-sided walls in one mesh part reads the same either way round", "[placement][two-sided]") {
    const std::string dir = temp_dir("one-part-box");
    BakeStats s_in, s_out;
    const ProbeVolume in = bake_scene(open_box_one_part(false, dir + "/in.obj"), s_in);
    const ProbeVolume out = bake_scene(open_box_one_part(true, dir + "/out.obj"), s_out);
    CHECK(s_in.placement.two_sided_solid_parts == 0); // its open side lets rays out: not a solid
    CHECK(s_out.placement.two_sided_solid_parts == 0);
    CHECK(s_out.placement.valid == s_in.placement.valid);
    for (const ProbeRecord& p : out.probes)
        if (strictly_inside_box(out, p)) CHECK(p.valid);
    std::filesystem::remove_all(dir);
}

namespace {
// A closed 4 x 3 x 4 room of two-sided walls (one box part), wound to face in or out, lit by a
// point light inside or, with `light_outside`, by one outside it only.
Scene closed_room(bool inside, bool light_outside) {
    const nlohmann::json light = {
        {"type", "point"}, {"position", light_outside ? nlohmann::json{2, 5, 2} : nlohmann::json{2, 2.5, 2}}, {"intensity", 20.0}};
    const nlohmann::json j = {
        {"materials", {{"wall", {{"albedo", 0.7}, {"two_sided", true}}}}},
        {"objects", {{{"type", "box"}, {"min", {0, 0, 0}}, {"max", {4, 3, 4}}, {"inside", inside}, {"material", "wall"}}}},
        {"lights", {light}},
        {"probes", {{"spacing", 0.5}, {"band", 8.0}, {"levels", 1}}},
        {"bake", {{"rays", 128}, {"bounces", 2}, {"seed", 5}}}};
    return parse_scene(j.dump(), inside ? "room-in.json" : "room-out.json", "./");
}
} // namespace

TEST_CASE("placement: a closed two-sided room lit from inside is a room either way round, and a solid when unlit inside",
          "[placement][two-sided]") {
    BakeStats s_in, s_out;
    const ProbeVolume in = bake_scene(closed_room(true, false), s_in);
    const ProbeVolume out = bake_scene(closed_room(false, false), s_out);
    CHECK(s_out.placement.two_sided_lit_rooms == 1);
    CHECK(s_out.placement.two_sided_solid_parts == 0);
    CHECK(s_in.placement.two_sided_solid_parts == 0); // wound to face in: its backs face out, rays there escape
    CHECK(s_out.placement.valid == s_in.placement.valid);
    const std::pair<Vec3d, Vec3d> lookups[] = {{{2, 0.3, 2}, {0, 1, 0}},
                                               {{1, 1.5, 1}, {0, 0, 1}},
                                               {{3.5, 0.5, 2.5}, {-1, 0, 0}},
                                               {{2, 2.9, 2}, {0, -1, 0}},
                                               {{0.2, 1, 3.8}, {1, 0, 0}}};
    for (const auto& l : lookups) {
        INFO("at " << l.first.x << "," << l.first.y << "," << l.first.z);
        const Vec3f a = query_irradiance(in, l.first, l.second, Basis::tl2, LookupOptions{}),
                    b = query_irradiance(out, l.first, l.second, Basis::tl2, LookupOptions{});
        CHECK(a.y > 1.0);
        CHECK(b.y == Approx(a.y).epsilon(0.05));
    }
    // The same box lit from outside only: a solid, no valid probe inside it.
    BakeStats s_solid;
    const ProbeVolume solid = bake_scene(closed_room(false, true), s_solid);
    CHECK(s_solid.placement.two_sided_solid_parts == 1);
    CHECK(s_solid.placement.two_sided_lit_rooms == 0);
    std::size_t valid_inside = 0;
    for (const ProbeRecord& p : solid.probes) {
        const Vec3d q = solid.position(p);
        valid_inside += p.valid && q.x > 0.01 && q.x < 3.99 && q.y > 0.01 && q.y < 2.99 && q.z > 0.01 && q.z < 3.99;
    }
    CHECK(valid_inside == 0);
}
