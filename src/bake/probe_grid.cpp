#include "bake/probe_grid.hpp"

#include "bake/mesh_band.hpp"

#include "tprobe/core/sampling.hpp"
#include "tprobe/core/visibility.hpp"
#include "tprobe/error.hpp"

#include <openvdb/math/Proximity.h>
#include <openvdb/openvdb.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>

namespace tprobe {

namespace {

constexpr std::uint32_t kPlacementRays = 64;

struct RayStats {
    std::uint32_t back = 0;
    float nearest_back = INFINITY, nearest_front = INFINITY;
    Vec3f back_dir{}, front_dir{};
};

// How placement reads the winding of each two-sided triangle: +1 its front side is open space (a
// back hit marks an inside, as for one-sided surfaces), -1 its back side is (the winding is read
// flipped), 0 both sides are. The winding of a two-sided surface is not trusted as authored
// (glTF doubleSided, OBJ of arbitrary winding, quad walls facing out); it is inferred:
// - a part (scene object, OBJ shape, glTF primitive) that bounds solids keeps its winding: for
//   more than half of its area (asked of up to 64 triangles spread over it), none of kEncloseRays
//   directions into the triangle's back side leaves the scene, and the part meets itself there,
//   at least 3/4 of the time from behind: a slab, a box, a chair leg, a bottomless block closed by
//   the floor it stands on. A room open on one side (the Cornell box), even as one part, lets
//   some of those rays out and is not a solid; a single quad never meets itself. (So a slab whose
//   faces are separate parts is read as sheets.)
// - a triangle of any other part (a sheet) faces the side where the scene is: of kSideRays
//   directions into each of its two hemispheres, the side whose rays meet geometry at least
//   kSideMargin more often is open, the other is the back of the world (behind a room's wall);
//   where both sides meet geometry (a wall between two rooms) both are open; where neither does
//   (a ground plane under an open sky, a lone quad) nothing speaks against the authored winding,
//   which is kept.
// Flipping the winding of a two-sided sheet with scene on either side therefore changes nothing.
// A part that would read as a solid but encloses an emitter (a point or spot light, or an
// emissive triangle facing into it) is a room: light inside says so, and its walls are read as
// sheets (which face its inside). A room closed on every side, wound to face out and lit only
// from outside its walls (or not at all) still reads as a solid.
constexpr std::uint32_t kSideRays = 8, kSideMargin = 2, kEncloseRays = 32;
constexpr std::int8_t kKeepWinding = 2; // as +1 for placement, counted apart

// The points light leaves from inside the scene: point and spot lights, and up to kEmitterSamples
// emissive triangles (spread over them), each just in front of its centroid.
constexpr std::size_t kEmitterSamples = 64;
std::vector<Vec3f> emitter_points(const Scene& scene, const Tracer& tracer) {
    std::vector<Vec3f> points;
    for (const Light& l : scene.lights)
        if (l.type == LightType::point || l.type == LightType::spot) points.push_back(l.position);
    std::vector<std::uint32_t> emissive;
    for (std::size_t t = 0; t < scene.triangle_count(); ++t) {
        const Vec3f& e = scene.materials[scene.tri_material[t]].emission;
        if (e.x > 0 || e.y > 0 || e.z > 0) emissive.push_back(std::uint32_t(t));
    }
    const std::size_t n = std::min(emissive.size(), kEmitterSamples);
    for (std::size_t k = 0; k < n; ++k) {
        const std::uint32_t t = emissive[k * emissive.size() / n];
        const Vec3f a = scene.positions[scene.indices[3 * t]], b = scene.positions[scene.indices[3 * t + 1]],
                    c = scene.positions[scene.indices[3 * t + 2]];
        points.push_back(tracer.spawn((a + b + c) / 3.0f, tracer.normal(t), t));
    }
    return points;
}

// Whether `part` encloses point p: along each of three fixed directions the ray from p crosses the
// part's surface an odd number of times (every hit counted, through all geometry), in at least two
// of them. A ray that meets more than kMaxCrossings surfaces counts as not enclosed.
bool part_encloses(const Scene& scene, const Tracer& tracer, std::uint32_t part, const Vec3f& p) {
    constexpr int kMaxCrossings = 4096;
    static const Vec3f kDirections[3] = {normalize(Vec3f{0.5377f, 0.8014f, 0.2618f}), normalize(Vec3f{-0.6931f, 0.1493f, 0.7051f}),
                                         normalize(Vec3f{0.2118f, -0.8830f, -0.4190f})};
    int odd = 0;
    for (const Vec3f& d : kDirections) {
        Vec3f o = p;
        int crossings = 0, hits = 0;
        for (Hit h = tracer.intersect(o, d); h.hit && hits < kMaxCrossings; h = tracer.intersect(o, d), ++hits) {
            crossings += scene.tri_part[h.prim] == part;
            o = tracer.spawn(tracer.hit_point(h), d, h.prim);
        }
        odd += hits < kMaxCrossings && crossings % 2 == 1;
    }
    return odd >= 2;
}

// Direction i of n into the hemisphere about `axis`: cosine-distributed on a spiral, fixed so the
// result is reproducible.
Vec3f side_direction(std::uint32_t i, std::uint32_t n, const Vec3f& axis) {
    const float turn = float(i) * 0.618034f; // golden-ratio spiral, as a fraction of a turn in [0, 1)
    return to_world(cosine_hemisphere((float(i) + 0.5f) / float(n), turn - std::floor(turn)), axis);
}

std::vector<std::int8_t> orient_two_sided(const Scene& scene, const Tracer& tracer, PlacementStats& stats) {
    std::vector<std::int8_t> facing(scene.triangle_count(), 1);
    if (scene.tri_part.empty()) return facing;
    auto corners = [&](std::uint32_t t, Vec3d& a, Vec3d& b, Vec3d& c) {
        a = Vec3d(scene.positions[scene.indices[3 * t]]), b = Vec3d(scene.positions[scene.indices[3 * t + 1]]),
        c = Vec3d(scene.positions[scene.indices[3 * t + 2]]);
    };
    std::vector<std::vector<std::uint32_t>> tris(scene.part_count);
    for (std::size_t t = 0; t < scene.triangle_count(); ++t)
        if (scene.materials[scene.tri_material[t]].two_sided) tris[scene.tri_part[t]].push_back(std::uint32_t(t));
    std::vector<std::uint8_t> solid(scene.part_count, 0);
    constexpr std::size_t kAsked = 64;
    tbb::parallel_for(std::size_t(0), std::size_t(scene.part_count), [&](std::size_t part) {
        const auto& list = tris[part];
        double behind = 0, total = 0;
        const std::size_t n = std::min(list.size(), kAsked);
        for (std::size_t k = 0; k < n; ++k) {
            const std::uint32_t t = list[k * list.size() / n];
            Vec3d a, b, c;
            corners(t, a, b, c);
            const double area = 0.5 * length(cross(b - a, c - a));
            total += area;
            const Vec3f into = tracer.normal(t) * -1.0f;
            const Vec3f o = tracer.spawn(Vec3f((a + b + c) / 3.0), into, t);
            std::uint32_t itself_behind = 0, itself_front = 0, escaped = 0;
            for (std::uint32_t i = 0; i < kEncloseRays; ++i) {
                const Vec3f d = side_direction(i, kEncloseRays, into);
                const Hit h = tracer.intersect(o, d);
                escaped += !h.hit;
                if (h.hit && scene.tri_part[h.prim] == part) (dot(d, h.ng) > 0 ? itself_behind : itself_front)++;
            }
            // Nothing leaves, and the part meets itself from behind (other parts, such as the floor
            // a bottomless block stands on, may close it without counting either way).
            if (escaped == 0 && itself_behind > 0 && 4 * itself_behind >= 3 * (itself_behind + itself_front)) behind += area;
        }
        solid[part] = total > 0 && behind > 0.5 * total;
    });
    const std::vector<Vec3f> emitters = emitter_points(scene, tracer);
    for (std::size_t part = 0; part < scene.part_count; ++part)
        if (solid[part])
            for (const Vec3f& e : emitters)
                if (part_encloses(scene, tracer, std::uint32_t(part), e)) {
                    solid[part] = 0;
                    ++stats.two_sided_lit_rooms;
                    break;
                }
    std::vector<std::uint32_t> sheet_tris;
    for (std::size_t p = 0; p < scene.part_count; ++p)
        if (!tris[p].empty() && !solid[p]) sheet_tris.insert(sheet_tris.end(), tris[p].begin(), tris[p].end());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, sheet_tris.size(), 256), [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t k = r.begin(); k != r.end(); ++k) {
            const std::uint32_t t = sheet_tris[k];
            Vec3d a, b, c;
            corners(t, a, b, c);
            const Vec3f centre((a + b + c) / 3.0), n = tracer.normal(t);
            std::uint32_t hits[2] = {0, 0};
            for (int side = 0; side < 2; ++side) {
                const Vec3f axis = side ? n * -1.0f : n;
                const Vec3f o = tracer.spawn(centre, axis, t);
                for (std::uint32_t i = 0; i < kSideRays; ++i)
                    hits[side] += tracer.occluded(o, side_direction(i, kSideRays, axis));
            }
            if (hits[0] >= hits[1] + kSideMargin)
                facing[t] = 1;
            else if (hits[1] >= hits[0] + kSideMargin)
                facing[t] = -1;
            else
                facing[t] = hits[0] >= kSideMargin ? 0 : kKeepWinding;
        }
    });
    for (std::size_t p = 0; p < scene.part_count; ++p) {
        if (tris[p].empty()) continue;
        if (solid[p]) {
            ++stats.two_sided_solid_parts;
            continue;
        }
        for (std::uint32_t t : tris[p]) {
            stats.two_sided_sheet_triangles_open += facing[t] == 0;
            stats.two_sided_sheet_triangles_facing += facing[t] == 1 || facing[t] == -1;
            stats.two_sided_sheet_triangles_as_wound += facing[t] == kKeepWinding;
            if (facing[t] == kKeepWinding) facing[t] = 1;
        }
        ++stats.two_sided_sheet_parts;
    }
    return facing;
}

// Whether a hit is evidence that the probe is inside geometry: a hit on the back of a surface as
// placement reads its winding (orient_two_sided; one-sided surfaces as authored). In a mixed
// scene each hit follows the rule of the surface it lands on.
bool hit_from_inside(const Scene& scene, const std::vector<std::int8_t>& facing, const Hit& h) {
    if (!scene.materials[scene.tri_material[h.prim]].two_sided) return !h.front;
    const int f = facing[h.prim];
    return f != 0 && (f > 0) != h.front;
}

RayStats cast_placement_rays(const Scene& scene, const std::vector<std::int8_t>& facing, const Tracer& tracer, const Vec3f& p,
                             const Rotation& R) {
    RayStats s;
    for (std::uint32_t r = 0; r < kPlacementRays; ++r) {
        const Vec3f d = R.apply(spherical_fibonacci<float>(r, kPlacementRays));
        const Hit h = tracer.intersect(p, d);
        if (!h.hit) continue;
        if (hit_from_inside(scene, facing, h)) {
            ++s.back;
            if (h.t < s.nearest_back) s.nearest_back = h.t, s.back_dir = d;
        } else if (h.t < s.nearest_front) {
            s.nearest_front = h.t, s.front_dir = d;
        }
    }
    return s;
}

// A candidate lying on a two-sided surface (a grid plane through a quad wall or a floor at y = 0),
// found with three short axis segments through p (a ray starting on a plane may or may not report
// it, so the placement rays cannot tell): the surface's normal, and whether its open side is known
// (then `normal` points to it).
struct SheetUnder {
    bool found = false, oriented = false;
    Vec3f normal{};
};
SheetUnder sheet_under(const Scene& scene, const std::vector<std::int8_t>& facing, const Tracer& tracer, const Vec3f& p, float reach) {
    SheetUnder s;
    for (int axis = 0; axis < 3 && !s.found; ++axis) {
        Vec3f d{};
        d[axis] = 1.0f;
        const Hit h = tracer.intersect(p - d * reach, d, 0.0f, 2 * reach); // a plane through p is met at ~reach
        if (!h.hit || !scene.materials[scene.tri_material[h.prim]].two_sided) continue;
        s.found = true;
        s.oriented = facing[h.prim] != 0;
        s.normal = facing[h.prim] < 0 ? h.ng * -1.0f : h.ng;
    }
    return s;
}

// Both sides of a sheet are open, so a probe on one goes to the side where more of its placement
// rays meet geometry: into the room, not into the void behind its wall, whichever way the sheet
// is wound. The rays start beyond `touch`, so the sheet under the probe does not stop them.
Vec3f open_side(const Tracer& tracer, const Vec3f& p, const Rotation& R, const Vec3f& ng, float touch) {
    int along = 0, against = 0;
    for (std::uint32_t r = 0; r < kPlacementRays; ++r) {
        const Vec3f d = R.apply(spherical_fibonacci<float>(r, kPlacementRays));
        if (tracer.intersect(p, d, touch).hit) (dot(d, ng) > 0 ? along : against)++;
    }
    return along >= against ? ng : ng * -1.0f;
}

// Sutherland-Hodgman clip of a convex polygon against an axis-aligned box.
std::vector<Vec3d> clip_to_box(std::vector<Vec3d> poly, const Vec3d& lo, const Vec3d& hi) {
    for (int axis = 0; axis < 3 && !poly.empty(); ++axis)
        for (int side = 0; side < 2 && !poly.empty(); ++side) {
            const double bound = side ? hi[axis] : lo[axis];
            auto inside = [&](const Vec3d& p) { return side ? p[axis] <= bound : p[axis] >= bound; };
            std::vector<Vec3d> out;
            for (size_t i = 0; i < poly.size(); ++i) {
                const Vec3d& a = poly[i];
                const Vec3d& b = poly[(i + 1) % poly.size()];
                const bool ia = inside(a), ib = inside(b);
                if (ia) out.push_back(a);
                if (ia != ib) {
                    const double t = (bound - a[axis]) / (b[axis] - a[axis]);
                    Vec3d c = a + (b - a) * t;
                    c[axis] = bound;
                    out.push_back(c);
                }
            }
            poly = std::move(out);
        }
    return poly;
}

double polygon_area(const std::vector<Vec3d>& poly) {
    Vec3d n{};
    for (size_t i = 1; i + 1 < poly.size(); ++i)
        n += cross(poly[i] - poly[0], poly[i + 1] - poly[0]);
    return 0.5 * length(n);
}

constexpr std::uint32_t kNoTriangle = std::numeric_limits<std::uint32_t>::max();

// Level 0's candidates: the grid points within band * h of a surface (a dense grid over the bounds
// when there is no geometry), sorted. With `closest`, also each candidate's closest scene triangle
// as the narrow band's polygon index gives it (kNoTriangle without geometry): exact within 0.866
// spacings of a surface, where OpenVDB voxelizes every triangle, and a nearby triangle beyond.
std::vector<ProbeRecord> band_candidates(const Scene& scene, double h, const Vec3d& lo, const Vec3d& hi, std::uint64_t max_probes,
                                         PlacementStats& stats, std::vector<std::uint32_t>* closest = nullptr) {
    const ProbeSettings& ps = scene.probes;
    // The dense grid to compare with covers the region the candidates come from: the bounds, and
    // with automatic bounds (the geometry's) also the band around the outermost surfaces.
    const double grow = ps.auto_bounds && scene.triangle_count() > 0 ? ps.band * h : 0.0;
    stats.dense_voxels = 1;
    for (int a = 0; a < 3; ++a)
        stats.dense_voxels *= std::max(0.0, std::floor((hi[a] + grow) / h) - std::ceil((lo[a] - grow) / h) + 1);

    std::vector<ProbeRecord> probes;
    openvdb::Int32Grid::Ptr index;     // the closest polygon of each band voxel (an index into `origin`)
    std::vector<std::uint32_t> origin; // the scene triangle each band polygon was clipped from
    if (scene.triangle_count() == 0) {
        // Nothing to be near: a dense grid over the explicit bounds (analytic test scenes).
        if (stats.dense_voxels > double(max_probes))
            throw Error(scene.path + ": probes: " + std::to_string(std::uint64_t(stats.dense_voxels)) +
                        " probes over the bounds exceed the limit of " + std::to_string(max_probes) +
                        "; increase probes.spacing to at least " +
                        std::to_string(h * std::cbrt(stats.dense_voxels / double(max_probes)) * 1.01));
        stats.estimated_candidates = stats.dense_voxels;
        probes.reserve(size_t(stats.dense_voxels));
        for (auto k = std::int32_t(std::ceil(lo.z / h)); k <= std::int32_t(std::floor(hi.z / h)); ++k)
            for (auto j = std::int32_t(std::ceil(lo.y / h)); j <= std::int32_t(std::floor(hi.y / h)); ++j)
                for (auto i = std::int32_t(std::ceil(lo.x / h)); i <= std::int32_t(std::floor(hi.x / h)); ++i) {
                    ProbeRecord p;
                    p.i = i, p.j = j, p.k = k;
                    probes.push_back(p);
                }
    } else {
        // Only the geometry within reach of the probe bounds matters: clip every triangle to the
        // bounds grown by the band, so a 2 km ground under small bounds costs what the bounds hold.
        const double reach = (ps.band + 1) * h;
        const Vec3d clip_lo = lo - Vec3d{reach, reach, reach}, clip_hi = hi + Vec3d{reach, reach, reach};
        std::vector<openvdb::Vec3s> pts;
        std::vector<openvdb::Vec3I> tris;
        double area = 0;
        for (size_t t = 0; t < scene.triangle_count(); ++t) {
            std::vector<Vec3d> poly{Vec3d(scene.positions[scene.indices[3 * t]]), Vec3d(scene.positions[scene.indices[3 * t + 1]]),
                                    Vec3d(scene.positions[scene.indices[3 * t + 2]])};
            if (!ps.auto_bounds) poly = clip_to_box(std::move(poly), clip_lo, clip_hi);
            if (poly.size() < 3) continue;
            area += polygon_area(poly);
            const auto base = std::uint32_t(pts.size());
            for (const Vec3d& q : poly)
                pts.emplace_back(float(q.x), float(q.y), float(q.z));
            for (std::uint32_t k = 1; k + 1 < poly.size(); ++k)
                tris.emplace_back(base, base + k, base + k + 1), origin.push_back(std::uint32_t(t));
        }
        // Estimate before allocating: each unit of area carries a slab (2 band + 1) spacings thick.
        const double slab = 2 * ps.band + 1;
        stats.estimated_candidates = area * slab / (h * h);
        if (stats.estimated_candidates > double(max_probes)) {
            char estimate[32]; // printed, not cast: at a tiny spacing it is beyond any integer (or inf)
            std::snprintf(estimate, sizeof estimate, stats.estimated_candidates < 1e15 ? "%.0f" : "%.3g", stats.estimated_candidates);
            throw Error(scene.path + ": probes.spacing: about " + estimate + " candidate probes (surface area " + std::to_string(area) +
                        " at spacing " + std::to_string(h) + ") exceed the limit of " + std::to_string(max_probes) +
                        "; the largest spacing that fits is about " + std::to_string(std::sqrt(area * slab / double(max_probes)) * 1.01));
        }
        openvdb::initialize();
        const float band_vox = float(std::ceil(ps.band) + 1);
        // meshToUnsignedDistanceField's conversion, with the polygon index grid kept.
        index = openvdb::Int32Grid::create(std::numeric_limits<std::int32_t>::max());
        const openvdb::FloatGrid::Ptr udf = unsigned_distance_band(pts, tris, h, band_vox, closest ? index.get() : nullptr);
        const float limit = float(ps.band * h);
        auto candidate = [&](const openvdb::FloatGrid::ValueOnCIter& it) {
            if (*it > limit) return false;
            const openvdb::Coord c = it.getCoord();
            const Vec3d w = Vec3d{double(c.x()), double(c.y()), double(c.z())} * h;
            return ps.auto_bounds || !(w.x < lo.x || w.y < lo.y || w.z < lo.z || w.x > hi.x || w.y > hi.y || w.z > hi.z);
        };
        // Counted first: the band holds about twice as many voxels as candidates, and records are
        // the largest thing placement allocates. Room for the coarser levels and refinement too,
        // generously: adding them must not reallocate, which would hold every record twice for a
        // moment, and capacity never written costs address space, not memory (its pages are
        // never touched).
        std::size_t count = 0;
        for (auto it = udf->cbeginValueOn(); it; ++it)
            count += candidate(it);
        probes.reserve(2 * count + 4096);
        for (auto it = udf->cbeginValueOn(); it; ++it) {
            if (!candidate(it)) continue;
            ProbeRecord p;
            p.i = it.getCoord().x(), p.j = it.getCoord().y(), p.k = it.getCoord().z();
            probes.push_back(p);
        }
    }
    ProbeVolume tmp;
    tmp.spacing = h;
    tmp.probes = std::move(probes);
    tmp.sort();
    if (closest) {
        closest->assign(tmp.probes.size(), kNoTriangle);
        if (index && index->activeVoxelCount() > 0) {
            const auto acc = index->getConstAccessor();
            for (size_t n = 0; n < tmp.probes.size(); ++n) {
                const ProbeRecord& p = tmp.probes[n];
                const std::int32_t poly = acc.getValue(openvdb::Coord(p.i, p.j, p.k));
                if (poly >= 0 && size_t(poly) < origin.size()) (*closest)[n] = origin[size_t(poly)];
            }
        }
    }
    return std::move(tmp.probes);
}

struct PlacementContext {
    const Scene& scene;
    const Tracer& tracer;
    std::vector<std::int8_t> facing; // orient_two_sided
    bool any_two_sided = false;      // else no candidate can lie on a two-sided sheet: skip the axis rays
    std::uint64_t seed = 0;
    mutable std::atomic<std::uint64_t> early_tried{0}, early_rejected{0}, rays{0};
};

// The fewest back-face hits of kPlacementRays that make a probe invalid (kPlacementRays + 1: none
// do), by the test's own comparison.
std::uint32_t invalid_back_count(double threshold) {
    for (std::uint32_t n = 0; n <= kPlacementRays; ++n)
        if (!(float(n) / float(kPlacementRays) <= threshold)) return n;
    return kPlacementRays + 1;
}

// The early rejection's ray test (probe_grid.hpp, PlacementControl): the placement rays from p
// nearest `toward` first, until `need` of them hit back faces (true) or too few are left to
// (false). `cast` counts the rays.
bool enough_back_hits(const Scene& scene, const std::vector<std::int8_t>& facing, const Tracer& tracer, const Vec3f& p, const Rotation& R,
                      const Vec3f& toward, std::uint32_t need, std::uint32_t& back, std::uint32_t& cast) {
    std::array<std::pair<float, Vec3f>, kPlacementRays> order;
    for (std::uint32_t r = 0; r < kPlacementRays; ++r) {
        const Vec3f d = R.apply(spherical_fibonacci<float>(r, kPlacementRays));
        order[r] = {-dot(d, toward), d};
    }
    std::stable_sort(order.begin(), order.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    back = 0;
    for (std::uint32_t k = 0; k < kPlacementRays; ++k) {
        const Hit hit = tracer.intersect(p, order[k].second);
        ++cast;
        if (hit.hit && hit_from_inside(scene, facing, hit) && ++back >= need) return true;
        if (back + (kPlacementRays - 1 - k) < need) return false;
    }
    return false;
}

// Validity, virtual offsets and clearance for probes [begin, end) of one level (spacing h). With
// `closest` (each probe's closest scene triangle, from probes[begin]), the early rejection.
void test_candidates(const PlacementContext& ctx, std::vector<ProbeRecord>& probes, size_t begin, size_t end, double h,
                     const std::vector<std::uint32_t>* closest = nullptr) {
    // Validity and virtual offsets, in parallel; each probe's rays depend only on its key.
    const Scene& scene = ctx.scene;
    const Tracer& tracer = ctx.tracer;
    const std::vector<std::int8_t>& facing = ctx.facing;
    const bool any_two_sided = ctx.any_two_sided;
    const ProbeSettings& ps = scene.probes;
    const float max_off = float(ps.max_offset * h), clearance = float(ps.min_clearance * h);
    // Within this of a surface a candidate is on it: far below any spacing, above float rounding.
    Vec3d blo, bhi;
    scene.bounds(blo, bhi);
    const float touch = float(std::max(1e-4 * h, (std::max(length(blo), length(bhi)) + h) * 0x1p-20));
    const std::uint32_t need = invalid_back_count(ps.backface_threshold);
    // Where the polygon index's distance stops being exact (0.866 spacings), less a margin; and the
    // slack for float distances and ray hits.
    const double exact_reach = 0.85 * h, slack = 1e-3 * h + 16.0 * double(touch);
    tbb::parallel_for(tbb::blocked_range<size_t>(begin, end, 64), [&](const tbb::blocked_range<size_t>& r) {
        std::uint64_t tried = 0, rejected = 0, rays = 0;
        for (size_t n = r.begin(); n != r.end(); ++n) {
            ProbeRecord& p = probes[n];
            const Vec3f nominal(Vec3d{double(p.i), double(p.j), double(p.k)} * h);
            Rng rng(hash_combine(ctx.seed, probe_key(p)), 0x706c616365ull);
            const Rotation R = random_rotation(rng);
            if (scene.triangle_count() == 0) {
                p.valid = true;
                continue;
            }
            const std::uint32_t tri = closest ? (*closest)[n - begin] : kNoTriangle;
            if (tri != kNoTriangle && need <= kPlacementRays) {
                // On the back side of its closest triangle, as placement reads its winding?
                const Vec3d at{double(p.i) * h, double(p.j) * h, double(p.k) * h};
                auto corner = [&](int c) {
                    const Vec3f& v = scene.positions[scene.indices[3 * size_t(tri) + size_t(c)]];
                    return openvdb::Vec3d(double(v.x), double(v.y), double(v.z));
                };
                openvdb::Vec3d uvw;
                const openvdb::Vec3d q =
                    openvdb::math::closestPointOnTriangleToPoint(corner(0), corner(1), corner(2), openvdb::Vec3d(at.x, at.y, at.z), uvw);
                const Vec3d toward = Vec3d{q.x(), q.y(), q.z()} - at;
                const double dist = length(toward);
                const int f = scene.materials[scene.tri_material[tri]].two_sided ? facing[tri] : 1;
                const Vec3d ng(tracer.normal(tri));
                // Every surface is at least this far (exact below exact_reach), so is every back hit.
                const double least = std::min(dist, exact_reach) - slack;
                const double step_extra = std::max(double(clearance), double(tracer.offset_for(nominal, 0)) * 4);
                if (f != 0 && dot(toward, ng) * double(f) > 0 && least > double(touch) * 4 && least + step_extra > double(max_off)) {
                    ++tried;
                    std::uint32_t back = 0, cast = 0;
                    const bool out = enough_back_hits(scene, facing, tracer, nominal, R, Vec3f(toward / dist), need, back, cast);
                    rays += cast;
                    if (out) {
                        ++rejected;
                        p.valid = false, p.relocated = false;
                        p.backface = float(back) / float(kPlacementRays);
                        p.offset = snap_offset(Vec3f{}, float(h));
                        continue;
                    }
                }
            }
            RayStats s = cast_placement_rays(scene, facing, tracer, nominal, R);
            rays += kPlacementRays;
            Vec3f pos = nominal;
            const SheetUnder sheet = any_two_sided ? sheet_under(scene, facing, tracer, nominal, touch) : SheetUnder{};
            if (sheet.found) {
                const Vec3f side = sheet.oriented ? sheet.normal : open_side(tracer, nominal, R, sheet.normal, touch);
                pos = nominal + side * std::min(std::max(clearance, touch * 4), max_off);
                s = cast_placement_rays(scene, facing, tracer, pos, R);
                rays += kPlacementRays;
                p.relocated = true;
            }
            p.backface = float(s.back) / float(kPlacementRays);
            p.valid = p.backface <= ps.backface_threshold;
            if (!p.valid && s.nearest_back < INFINITY) {
                // Step through the nearest back face, out by the clearance.
                const float step = s.nearest_back + std::max(clearance, tracer.offset_for(nominal, 0) * 4);
                if (step <= max_off) {
                    const Vec3f cand = pos + s.back_dir * step;
                    const RayStats s2 = cast_placement_rays(scene, facing, tracer, cand, R);
                    rays += kPlacementRays;
                    if (float(s2.back) / float(kPlacementRays) <= ps.backface_threshold) {
                        pos = cand, p.valid = true, p.relocated = true, s = s2;
                        p.backface = float(s2.back) / float(kPlacementRays);
                    }
                }
            }
            if (p.valid && s.nearest_front < clearance) {
                const Vec3f cand = pos - s.front_dir * std::min(clearance - s.nearest_front, max_off);
                const RayStats s2 = cast_placement_rays(scene, facing, tracer, cand, R);
                rays += kPlacementRays;
                if (float(s2.back) / float(kPlacementRays) <= ps.backface_threshold && s2.nearest_front > s.nearest_front)
                    pos = cand, p.relocated = true;
            }
            p.offset = snap_offset(pos - nominal, float(h)); // the offset lookups read (int16 units of h/4096)
        }
        ctx.early_tried += tried, ctx.early_rejected += rejected, ctx.rays += rays;
    });
}

// --- Coarser levels ------------------------------------------------------------------------------
// A lookup blends level L with weight level_share(a_L) times what the finer levels leave, where
// a_L is the trilinear weight of the placed corners of the point's level-L cell (visibility.hpp,
// level_presence). So level L needs no help in a cell where a_L >= kLevelFullPresence at every
// point a lookup in the bounds can reach. Cells are named by their lowest corner; a level-L cell
// holds r^3 cells of level L - 1.

using CellMask = openvdb::MaskGrid;

std::int32_t floor_div(std::int32_t a, std::int32_t r) {
    return a >= 0 ? a / r : -((-a + r - 1) / r);
}

// Placed probes of a level as a grid: active where placed, the value says valid.
openvdb::BoolGrid::Ptr presence_grid(const std::vector<ProbeRecord>& probes, size_t begin, size_t end) {
    auto g = openvdb::BoolGrid::create(false);
    auto acc = g->getAccessor();
    for (size_t n = begin; n < end; ++n)
        acc.setValueOn(openvdb::Coord(probes[n].i, probes[n].j, probes[n].k), probes[n].valid);
    return g;
}

// Whether every sub-cell of `cell` (a cell of the next coarser level) that overlaps the bounds
// cells [first, last] of the finer level is in `finer`. Sub-cells outside the bounds need nothing.
bool all_subcells(const CellMask::ConstAccessor& finer, const openvdb::Coord& cell, int r, const openvdb::CoordBBox& bounds) {
    const openvdb::Coord base(cell.x() * r, cell.y() * r, cell.z() * r);
    for (int z = 0; z < r; ++z)
        for (int y = 0; y < r; ++y)
            for (int x = 0; x < r; ++x) {
                const openvdb::Coord c = base.offsetBy(x, y, z);
                if (bounds.isInside(c) && !finer.isValueOn(c)) return false;
            }
    return true;
}

// The smallest presence (visibility.hpp, level_presence) of a cell's placed corners over the part
// of the cell inside the probe bounds [lo, hi] (spacing hk). Presence is multilinear in the cell, so
// its minimum over that box is at one of the box's 8 vertices.
double least_presence_in_bounds(const openvdb::Coord& cell, unsigned placed, double hk, const Vec3d& lo, const Vec3d& hi) {
    double a[3], b[3];
    for (int k = 0; k < 3; ++k) {
        const double c = double(cell[k]) * hk;
        a[k] = std::clamp((lo[k] - c) / hk, 0.0, 1.0), b[k] = std::clamp((hi[k] - c) / hk, 0.0, 1.0);
    }
    double least = 1;
    for (int v = 0; v < 8; ++v) {
        const double t[3] = {v & 1 ? b[0] : a[0], v & 2 ? b[1] : a[1], v & 4 ? b[2] : a[2]};
        double presence = 0;
        for (int c = 0; c < 8; ++c)
            if (placed >> c & 1u) presence += (c & 1 ? t[0] : 1 - t[0]) * (c & 2 ? t[1] : 1 - t[1]) * (c & 4 ? t[2] : 1 - t[2]);
        least = std::min(least, presence);
    }
    return least;
}

// The cells of a level (spacing hk) that need no coarser level: wherever lookups in the bounds
// meet them, the level answers alone (its presence is at least kLevelFullPresence: all 8 corners
// placed, or enough of them for the part inside the bounds); or every placed corner is invalid
// (the cell lies inside geometry, where no lookup belongs); or all of its sub-cells are such cells
// of the finer levels (`finer`, null for level 0).
CellMask::Ptr satisfied_cells(const openvdb::BoolGrid& present, const CellMask* finer, int r, const openvdb::CoordBBox& finer_bounds,
                              double hk, const Vec3d& lo, const Vec3d& hi) {
    auto candidates = CellMask::create();
    {
        auto acc = candidates->getAccessor();
        for (auto it = present.cbeginValueOn(); it; ++it)
            for (int c = 0; c < 8; ++c)
                acc.setValueOn(it.getCoord().offsetBy(-(c & 1), -((c >> 1) & 1), -((c >> 2) & 1)));
        if (finer)
            for (auto it = finer->cbeginValueOn(); it; ++it) {
                const openvdb::Coord f = it.getCoord();
                acc.setValueOn(openvdb::Coord(floor_div(f.x(), r), floor_div(f.y(), r), floor_div(f.z(), r)));
            }
    }
    auto out = CellMask::create();
    auto acc = out->getAccessor();
    const auto pa = present.getConstAccessor();
    const auto fa = finer ? std::make_unique<CellMask::ConstAccessor>(finer->getConstAccessor()) : nullptr;
    for (auto it = candidates->cbeginValueOn(); it; ++it) {
        const openvdb::Coord cell = it.getCoord();
        int placed = 0, valid = 0;
        unsigned mask = 0;
        for (int c = 0; c < 8; ++c) {
            const openvdb::Coord v = cell.offsetBy(c & 1, (c >> 1) & 1, (c >> 2) & 1);
            bool value = false;
            if (pa.probeValue(v, value)) ++placed, valid += value, mask |= 1u << c;
        }
        const bool answers = placed == 8 || (placed > 0 && least_presence_in_bounds(cell, mask, hk, lo, hi) >= double(kLevelFullPresence));
        if (answers || (placed > 0 && valid == 0) || (fa && all_subcells(*fa, cell, r, finer_bounds))) acc.setValueOn(cell);
    }
    return out;
}

// Cells of spacing hk that overlap the probe bounds [lo, hi], per axis [first, last]. A cell that
// only touches the bounds at its lower face is not one: a lookup on that face has presence 1 from
// the cell below's corners (and a flat extent keeps its one cell).
void bound_cells(const Vec3d& lo, const Vec3d& hi, double hk, openvdb::Coord& first, openvdb::Coord& last) {
    auto lower = [&](double a) { return std::int32_t(std::floor(a / hk)); };
    auto upper = [&](double a, double b) { return std::max(lower(a), std::int32_t(std::ceil(b / hk)) - 1); };
    first = openvdb::Coord(lower(lo.x), lower(lo.y), lower(lo.z));
    last = openvdb::Coord(upper(lo.x, hi.x), upper(lo.y, hi.y), upper(lo.z, hi.z));
}

openvdb::CoordBBox bound_box(const Vec3d& lo, const Vec3d& hi, double hk) {
    openvdb::Coord a, b;
    bound_cells(lo, hi, hk, a, b);
    return openvdb::CoordBBox(a, b);
}

double fill_corners(const Vec3d& lo, const Vec3d& hi, double hk) {
    openvdb::Coord a, b;
    bound_cells(lo, hi, hk, a, b);
    return double(b.x() - a.x() + 2) * double(b.y() - a.y() + 2) * double(b.z() - a.z() + 2);
}

// Level `level`'s candidates: the corners of its cells (spacing hk) that overlap the bounds and
// hold a sub-cell in the bounds that the finer levels do not satisfy. Below the top level only the
// cells around the finer level's probes are considered; the top level considers every cell of the
// bounds, so every point of the bounds gets an answer.
std::vector<ProbeRecord> coarse_candidates(int level, bool top, double hk, int r, const openvdb::BoolGrid& finer_present,
                                           const CellMask& finer_satisfied, const Vec3d& lo, const Vec3d& hi) {
    const openvdb::CoordBBox finer_bounds = bound_box(lo, hi, hk / r);
    openvdb::Coord first, last;
    bound_cells(lo, hi, hk, first, last);
    auto cells = CellMask::create();
    if (top) {
        cells->denseFill(openvdb::CoordBBox(first, last), true, true);
    } else {
        // The cells holding a finer cell with a placed corner: all that the finer level's fade
        // can reach. Farther out, the next level takes over.
        auto acc = cells->getAccessor();
        for (auto it = finer_present.cbeginValueOn(); it; ++it)
            for (int c = 0; c < 8; ++c) {
                const openvdb::Coord v = it.getCoord().offsetBy(-(c & 1), -((c >> 1) & 1), -((c >> 2) & 1));
                acc.setValueOn(openvdb::Coord(floor_div(v.x(), r), floor_div(v.y(), r), floor_div(v.z(), r)));
            }
        cells->clip(openvdb::CoordBBox(first, last));
    }
    auto corners = CellMask::create();
    {
        auto acc = corners->getAccessor();
        const auto fa = finer_satisfied.getConstAccessor();
        for (auto it = cells->cbeginValueOn(); it; ++it)
            if (!all_subcells(fa, it.getCoord(), r, finer_bounds))
                for (int c = 0; c < 8; ++c)
                    acc.setValueOn(it.getCoord().offsetBy(c & 1, (c >> 1) & 1, (c >> 2) & 1));
    }
    std::vector<ProbeRecord> probes;
    probes.reserve(size_t(corners->activeVoxelCount()));
    for (auto it = corners->cbeginValueOn(); it; ++it) {
        ProbeRecord p;
        p.i = it.getCoord().x(), p.j = it.getCoord().y(), p.k = it.getCoord().z();
        p.level = std::uint8_t(level);
        probes.push_back(p);
    }
    return probes;
}

} // namespace

int choose_levels(const Scene& scene, std::uint64_t level0_candidates, const Vec3d& lo, const Vec3d& hi, double h) {
    const ProbeSettings& ps = scene.probes;
    if (ps.levels > 0) return ps.levels;
    // Enough levels that filling the whole bounds at the coarsest spacing costs at most 2% of
    // level 0 (or 64 probes): the top level is the only one that fills.
    const double budget = std::max(64.0, double(level0_candidates) / 50.0);
    double hk = h;
    for (int levels = 2; levels <= kMaxLevels; ++levels) {
        hk *= ps.level_ratio;
        if (fill_corners(lo, hi, hk) <= budget) return levels;
    }
    return kMaxLevels;
}
double choose_spacing(const Scene& scene) {
    if (scene.probes.spacing > 0) return scene.probes.spacing;
    Vec3d lo, hi;
    scene.probe_bounds(lo, hi);
    const double diag = length(hi - lo);
    if (!(diag > 0))
        throw Error(scene.path + ": probes.spacing: cannot choose a spacing automatically for an empty or flat scene; set probes.spacing");
    return diag / 16;
}

std::vector<ProbeRecord> place_probes(const Scene& scene, const Tracer& tracer, double h, std::uint64_t seed, std::uint64_t max_probes,
                                      PlacementStats& stats) {
    return place_probes(scene, tracer, h, seed, max_probes, stats, PlacementControl{});
}

std::vector<ProbeRecord> place_probes(const Scene& scene, const Tracer& tracer, double h, std::uint64_t seed, std::uint64_t max_probes,
                                      PlacementStats& stats, const PlacementControl& control, PlacementCounts* counts) {
    const ProbeSettings& ps = scene.probes;
    if (ps.auto_bounds && scene.triangle_count() == 0)
        throw Error(scene.path + ": probes.bounds: the scene has no geometry, so give explicit probe bounds");
    Vec3d lo, hi;
    scene.probe_bounds(lo, hi);
    std::vector<std::uint32_t> closest; // each level-0 candidate's closest triangle, for the early rejection
    std::vector<ProbeRecord> probes = band_candidates(scene, h, lo, hi, max_probes, stats, control.early_reject ? &closest : nullptr);
    PlacementContext ctx{scene, tracer, orient_two_sided(scene, tracer, stats), false, seed};
    for (const Material& m : scene.materials)
        ctx.any_two_sided = ctx.any_two_sided || m.two_sided;
    test_candidates(ctx, probes, 0, probes.size(), h, control.early_reject ? &closest : nullptr);
    closest = std::vector<std::uint32_t>();
    stats.level_candidates.assign(1, probes.size());

    const int levels = choose_levels(scene, probes.size(), lo, hi, h), r = ps.level_ratio;
    openvdb::initialize();
    auto present = presence_grid(probes, 0, probes.size());
    auto satisfied = satisfied_cells(*present, nullptr, r, openvdb::CoordBBox(), h, lo, hi);
    double hk = h;
    for (int level = 1; level < levels; ++level) {
        hk *= r;
        const bool top = level == levels - 1;
        if (top && double(probes.size()) + fill_corners(lo, hi, hk) > double(max_probes) * 1.5)
            throw Error(scene.path + ": probes.levels: the top level (spacing " + std::to_string(hk) +
                        ") would fill the bounds with up to " + std::to_string(std::uint64_t(fill_corners(lo, hi, hk))) +
                        " probes, over the limit of " + std::to_string(max_probes) +
                        "; use more levels (or \"auto\") or a larger level_ratio");
        std::vector<ProbeRecord> next = coarse_candidates(level, top, hk, r, *present, *satisfied, lo, hi);
        if (probes.size() + next.size() > max_probes)
            throw Error(scene.path + ": probes: " + std::to_string(probes.size() + next.size()) + " probes over levels 0-" +
                        std::to_string(level) + " exceed the limit of " + std::to_string(max_probes) +
                        "; increase probes.spacing or probes.level_ratio");
        const size_t begin = probes.size();
        stats.level_candidates.push_back(next.size());
        probes.insert(probes.end(), next.begin(), next.end());
        test_candidates(ctx, probes, begin, probes.size(), hk);
        present = presence_grid(probes, begin, probes.size());
        satisfied = satisfied_cells(*present, satisfied.get(), r, bound_box(lo, hi, hk / r), hk, lo, hi);
    }
    if (counts) counts->early_tried = ctx.early_tried, counts->early_rejected = ctx.early_rejected, counts->placement_rays = ctx.rays;
    while (stats.level_candidates.size() > 1 && stats.level_candidates.back() == 0)
        stats.level_candidates.pop_back();
    stats.levels = int(stats.level_candidates.size());
    stats.level_valid.assign(size_t(stats.levels), 0);
    stats.candidates = probes.size();
    for (const ProbeRecord& p : probes) {
        stats.valid += p.valid;
        stats.invalid += !p.valid;
        stats.relocated += p.relocated;
        stats.level_valid[p.level] += p.valid;
    }
    return probes;
}

namespace {

// The distance to the nearest surface from p, up to `reach` (reach when none is nearer), along 64
// spherical-Fibonacci directions and the 6 axes: exact for axis-aligned surfaces, at most 3% long
// for any other flat one (the directions' largest angular gap is under 0.25 rad).
float nearest_surface(const Tracer& tracer, const Vec3f& p, float reach) {
    float nearest = reach;
    for (std::uint32_t k = 0; k < kPlacementRays + 6; ++k) {
        Vec3f d{};
        if (k < kPlacementRays)
            d = spherical_fibonacci<float>(k, kPlacementRays);
        else
            d[(k - kPlacementRays) / 2] = (k - kPlacementRays) % 2 ? -1.0f : 1.0f;
        const Hit hit = tracer.intersect(p, d, 0.0f, nearest);
        if (hit.hit && hit.t < nearest) nearest = hit.t;
    }
    return nearest;
}

} // namespace

std::vector<ProbeRecord> refinement_probes(const Scene& scene, const Tracer& tracer, const ProbeVolume& vol, int level, double threshold,
                                           std::uint64_t seed) {
    // Below this a probe's variance estimate says too little to tell light from noise.
    constexpr std::uint32_t kRefineMinSamples = 16;
    std::vector<ProbeRecord> add;
    if (level < 1 || level >= vol.levels || !(threshold > 0)) return add;
    const int r = vol.level_ratio;
    // Cells named by their lowest corner, visited once each from that corner's probe.
    auto cells = CellMask::create();
    {
        auto acc = cells->getAccessor();
        for (size_t n = vol.level_begin(level); n < vol.level_end(level); ++n) {
            const ProbeRecord& p = vol.probes[n];
            if (!p.valid || p.samples < kRefineMinSamples) continue;
            const ProbeRecord *lo = &p, *hi = &p;
            bool complete = true;
            for (int c = 1; c < 8 && complete; ++c) {
                const long q = vol.find(level, p.i + (c & 1), p.j + ((c >> 1) & 1), p.k + ((c >> 2) & 1));
                complete = q >= 0 && vol.probes[size_t(q)].valid && vol.probes[size_t(q)].samples >= kRefineMinSamples;
                if (!complete) break;
                const ProbeRecord* o = &vol.probes[size_t(q)];
                if (o->t.Y < lo->t.Y) lo = o;
                if (o->t.Y > hi->t.Y) hi = o;
            }
            if (!complete || !(hi->t.Y > 0)) continue;
            // The spread must be the light's, not the noise's: beyond 3 standard errors of the difference.
            const double spread = double(hi->t.Y) - double(lo->t.Y);
            const double noise = 3 * std::sqrt(std::max(0.0, double(hi->var_luma) + double(lo->var_luma)));
            if (spread > threshold * double(hi->t.Y) && spread > noise) acc.setValueOn(openvdb::Coord(p.i, p.j, p.k));
        }
    }
    auto points = CellMask::create();
    {
        auto acc = points->getAccessor();
        for (auto it = cells->cbeginValueOn(); it; ++it) {
            const openvdb::Coord base(it.getCoord().x() * r, it.getCoord().y() * r, it.getCoord().z() * r);
            for (int z = 0; z <= r; ++z)
                for (int y = 0; y <= r; ++y)
                    for (int x = 0; x <= r; ++x) {
                        const openvdb::Coord c = base.offsetBy(x, y, z);
                        if (vol.find(level - 1, c.x(), c.y(), c.z()) < 0) acc.setValueOn(c);
                    }
        }
    }
    double h = vol.spacing; // level - 1's spacing as place_probes computes it
    for (int l = 1; l < level; ++l)
        h *= r;
    std::vector<ProbeRecord> candidates;
    candidates.reserve(size_t(points->activeVoxelCount()));
    for (auto it = points->cbeginValueOn(); it; ++it) { // in OpenVDB's order, the same for any thread count
        ProbeRecord p;
        p.i = it.getCoord().x(), p.j = it.getCoord().y(), p.k = it.getCoord().z();
        p.level = std::uint8_t(level - 1);
        p.refined = true;
        candidates.push_back(p);
    }
    // Only in open space: a lookup on a surface reads the cell holding the point moved a quarter
    // spacing off it, whose corners lie within 1.25 spacings of the surface's plane, so points
    // nearer than kRefineClearance spacings to a surface stay out and every surface lookup reads
    // the cells it read before.
    constexpr float kRefineClearance = 1.3f;
    std::vector<std::uint8_t> open(candidates.size(), 0);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, candidates.size(), 64), [&](const tbb::blocked_range<size_t>& rr) {
        for (size_t n = rr.begin(); n != rr.end(); ++n) {
            const ProbeRecord& p = candidates[n];
            const Vec3f at(Vec3d{double(p.i), double(p.j), double(p.k)} * h);
            open[n] = nearest_surface(tracer, at, float(kRefineClearance * h)) >= float(kRefineClearance * h);
        }
    });
    for (size_t n = 0; n < candidates.size(); ++n)
        if (open[n]) add.push_back(candidates[n]);
    if (add.empty()) return add;
    PlacementStats ignored;
    PlacementContext ctx{scene, tracer, orient_two_sided(scene, tracer, ignored), false, seed};
    for (const Material& m : scene.materials)
        ctx.any_two_sided = ctx.any_two_sided || m.two_sided;
    test_candidates(ctx, add, 0, add.size(), h);
    return add;
}

void compute_visibility(ProbeVolume& vol, const Tracer& tracer, std::size_t n) {
    static const NeighbourOffsets nb;
    ProbeRecord& p = vol.probes[n];
    p.visibility = 0;
    p.free = no_occluder();
    if (!p.valid) return;
    const Vec3f a(vol.position(p));
    const float h = level_spacing(float(vol.spacing), vol.level_ratio, p.level);
    // The first surface along each neighbour direction, as a plane, for lookups (visibility.hpp).
    PlaneCode planes[kFreeDirections];
    for (int b = 0; b < kFreeDirections; ++b) {
        const Vec3f o{float(nb.d[b][0]), float(nb.d[b][1]), float(nb.d[b][2])};
        const float reach = length(o) * h;
        const Vec3f dir = o / length(o);
        const Hit hit = tracer.intersect(a, dir, 0.0f, kFreeRange * reach);
        if (!hit.hit) continue;                                     // stays kFreeNoHit
        const Vec3f away = dot(hit.ng, dir) < 0 ? -hit.ng : hit.ng; // the side beyond the surface
        planes[b] = plane_code(dir * (hit.t / h), away);
    }
    p.free = encode_visibility(planes, lookup_reach(length(p.offset) / h));
    // The segments to the neighbours' final positions, for the denoiser and compare.
    for (int b = 0; b < 26; ++b) {
        const long q = vol.find(p.level, p.i + nb.d[b][0], p.j + nb.d[b][1], p.k + nb.d[b][2]);
        if (q < 0 || !vol.probes[size_t(q)].valid) continue;
        const Vec3f to = Vec3f(vol.position(vol.probes[size_t(q)])) - a;
        const float len = length(to);
        if (!(len > 0) || !tracer.occluded(a, to / len, 0.0f, len)) p.visibility |= 1u << b;
    }
}

void compute_visibility(ProbeVolume& vol, const Tracer& tracer) {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, vol.probes.size(), 64), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t n = r.begin(); n != r.end(); ++n)
            compute_visibility(vol, tracer, n);
    });
}

} // namespace tprobe
