// Early rejection at placement (probe_grid.hpp, PlacementControl): candidates behind a back face
// beyond the reach of a virtual offset stop casting placement rays once enough of them hit back
// faces; every other outcome is the full ray test's.
#include "bake_helpers.hpp"

#include "bake/probe_grid.hpp"
#include "trace/tracer.hpp"

#include <tprobe/scene.hpp>

#include <catch2/catch.hpp>

#include <cmath>

using namespace tprobe;

namespace {

// A quad a b c d whose front faces `front`.
void add_quad(Scene& s, Vec3f a, Vec3f b, Vec3f c, Vec3f d, const Vec3f& front, std::uint32_t material = 0) {
    if (dot(cross(b - a, c - a), front) < 0) std::swap(b, d);
    const auto base = std::uint32_t(s.positions.size());
    for (const Vec3f& v : {a, b, c, d})
        s.positions.push_back(v);
    s.uvs.resize(2 * s.positions.size(), 0.0f);
    for (std::uint32_t i : {0u, 1u, 2u, 0u, 2u, 3u})
        s.indices.push_back(base + i);
    s.tri_material.push_back(material), s.tri_material.push_back(material);
}

// An axis-aligned box of one-sided faces, wound to face out (a solid) or in (a closed room).
void add_box(Scene& s, const Vec3f& lo, const Vec3f& hi, bool out) {
    for (int axis = 0; axis < 3; ++axis)
        for (int side = 0; side < 2; ++side) {
            const int u = (axis + 1) % 3, v = (axis + 2) % 3;
            Vec3f c[4];
            for (int k = 0; k < 4; ++k) {
                c[k][axis] = side ? hi[axis] : lo[axis];
                c[k][u] = (k == 1 || k == 2) ? hi[u] : lo[u];
                c[k][v] = (k >= 2) ? hi[v] : lo[v];
            }
            Vec3f n{};
            n[axis] = (side ? 1.0f : -1.0f) * (out ? 1.0f : -1.0f);
            add_quad(s, c[0], c[1], c[2], c[3], n);
        }
}

Scene empty_scene(double band, const Vec3d& lo, const Vec3d& hi) {
    Scene s;
    s.path = "rejection-test";
    s.materials.emplace_back(); // one-sided
    s.probes.spacing = 1;
    s.probes.band = band;
    s.probes.levels = 1;
    s.probes.auto_bounds = false;
    s.probes.bounds_min = lo, s.probes.bounds_max = hi;
    return s;
}

struct Run {
    std::vector<ProbeRecord> probes;
    PlacementStats stats;
    PlacementCounts counts;
};

Run place(const Scene& s, bool early, double spacing = 0) {
    const Tracer tracer(s);
    Run r;
    PlacementControl control;
    control.early_reject = early;
    r.probes = place_probes(s, tracer, spacing > 0 ? spacing : choose_spacing(s), 7, 100'000'000, r.stats, control, &r.counts);
    return r;
}

// The early run agrees with the reference on every candidate; a candidate whose backface differs
// was rejected early, is invalid in both and unmoved, and its backface is the lower bound.
// Returns how many differ.
std::size_t require_same(const Run& early, const Run& ref) {
    REQUIRE(early.probes.size() == ref.probes.size());
    std::size_t differ = 0;
    for (std::size_t n = 0; n < ref.probes.size(); ++n) {
        const ProbeRecord &a = early.probes[n], &b = ref.probes[n];
        REQUIRE(a.i == b.i);
        REQUIRE(a.j == b.j);
        REQUIRE(a.k == b.k);
        REQUIRE(a.level == b.level);
        REQUIRE(a.valid == b.valid);
        REQUIRE(a.relocated == b.relocated);
        REQUIRE(a.offset.x == b.offset.x);
        REQUIRE(a.offset.y == b.offset.y);
        REQUIRE(a.offset.z == b.offset.z);
        if (a.backface != b.backface) {
            ++differ;
            REQUIRE_FALSE(b.valid);
            REQUIRE_FALSE(b.relocated);
            REQUIRE(a.backface == 17.0f / 64.0f); // the fewest back hits above the default 0.25
            REQUIRE(a.backface <= b.backface);
        }
    }
    CHECK(early.stats.valid == ref.stats.valid);
    CHECK(early.stats.relocated == ref.stats.relocated);
    CHECK(ref.counts.early_tried == 0);
    CHECK(early.counts.early_rejected <= early.counts.early_tried);
    return differ;
}

} // namespace

TEST_CASE("rejection: candidates under a one-sided ground are rejected early, those just under it are still offset", "[rejection]") {
    Scene s = empty_scene(2, {-8, -3, -8}, {8, 3, 8});
    add_quad(s, {-20, 0.3f, -20}, {20, 0.3f, -20}, {20, 0.3f, 20}, {-20, 0.3f, 20}, {0, 1, 0});
    const Run early = place(s, true), ref = place(s, false);
    const std::size_t differ = require_same(early, ref);
    std::uint64_t below = 0;
    for (const ProbeRecord& p : early.probes) {
        if (p.j == -1) { // 1.3 under the ground: beyond a virtual offset (0.45)
            ++below;
            CHECK_FALSE(p.valid);
        }
        if (p.j == 0) { // 0.3 under it: moved through it, out by the clearance
            CHECK(p.valid);
            CHECK(p.relocated);
            CHECK(p.offset.y > 0.3f);
            CHECK(p.offset.y <= 0.45f);
        }
    }
    REQUIRE(below > 0);
    CHECK(early.counts.early_tried == below);
    CHECK(early.counts.early_rejected == below);
    CHECK(differ <= below);
    // At most 64 rays each for the rest, and fewer than 64 for every rejected one.
    CHECK(early.counts.placement_rays < ref.counts.placement_rays);
    CHECK(ref.counts.placement_rays - early.counts.placement_rays >= below * (64 - 32));
}

TEST_CASE("rejection: the inside of a one-sided solid is rejected early beyond offset reach, offset within it", "[rejection]") {
    Scene s = empty_scene(3, {-6, -6, -6}, {7, 7, 7});
    add_box(s, {-2.7f, -2.7f, -2.7f}, {3.3f, 3.3f, 3.3f}, true);
    const Run early = place(s, true), ref = place(s, false);
    require_same(early, ref);
    std::uint64_t deep = 0;
    for (const ProbeRecord& p : early.probes) {
        const bool inside = p.i >= -2 && p.i <= 3 && p.j >= -2 && p.j <= 3 && p.k >= -2 && p.k <= 3;
        if (!inside) continue;
        if (p.i == 3 || p.j == 3 || p.k == 3) { // 0.3 inside a face: offset out through it
            CHECK(p.valid);
            CHECK(p.relocated);
        } else { // at least 0.7 inside every face
            ++deep;
            CHECK_FALSE(p.valid);
        }
    }
    CHECK(deep == 125);
    CHECK(early.counts.early_rejected == deep);
}

TEST_CASE("rejection: outside a closed room wound to face in, only what the rays would reject is rejected", "[rejection]") {
    Scene s = empty_scene(3, {-7, -7, -7}, {8, 8, 8});
    add_box(s, {-2.7f, -2.7f, -2.7f}, {3.3f, 3.3f, 3.3f}, false);
    const Run early = place(s, true), ref = place(s, false);
    const std::size_t differ = require_same(early, ref);
    CHECK(early.counts.early_rejected > 0);
    CHECK(differ <= early.counts.early_rejected);
    // Far enough out, fewer than a quarter of the rays meet the room: valid at the nominal position.
    std::uint64_t valid_outside = 0;
    for (const ProbeRecord& p : ref.probes)
        valid_outside += p.valid && (p.i < -3 || p.i > 4 || p.j < -3 || p.j > 4 || p.k < -3 || p.k > 4);
    CHECK(valid_outside > 0);
}

TEST_CASE("rejection: candidates behind the edges of a small one-sided quad stay valid", "[rejection]") {
    Scene s = empty_scene(2, {-4, -3, -4}, {4, 3, 4});
    add_quad(s, {-1, 0.3f, -1}, {1, 0.3f, -1}, {1, 0.3f, 1}, {-1, 0.3f, 1}, {0, 1, 0});
    const Run early = place(s, true), ref = place(s, false);
    require_same(early, ref);
    std::uint64_t behind_valid = 0;
    for (const ProbeRecord& p : early.probes)
        behind_valid += p.j == -1 && p.valid;
    CHECK(behind_valid > 0); // seen from 1.3 below, the quad covers too little of the sphere
    CHECK(early.counts.early_tried > 0);
    CHECK(early.counts.early_rejected == 0);
}

TEST_CASE("rejection: shipped scenes place the same probes with and without it", "[rejection][scenes]") {
    for (const char* rel :
         {"scenes/cornell-box/cornell-box.json", "scenes/two-rooms/two-rooms.json", "scenes/sky-courtyard/sky-courtyard.json"}) {
        INFO(rel);
        Scene s = load_scene(tprobe_test::source_path(rel));
        require_same(place(s, true), place(s, false));
    }
    Scene s = load_scene(tprobe_test::source_path("scenes/sparse-world/sparse-world.json"));
    const Run early = place(s, true, 4), ref = place(s, false, 4); // at 4, the band reaches under the ground
    const std::size_t differ = require_same(early, ref);
    CHECK(early.counts.early_rejected > 0);
    CHECK(differ <= early.counts.early_rejected);
    CHECK(early.counts.placement_rays < ref.counts.placement_rays);
}
