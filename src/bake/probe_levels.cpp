#include "bake/probe_levels.hpp"

#include "tprobe/core/visibility.hpp"

#include <algorithm>
#include <cmath>
#include <memory>

namespace tprobe {

namespace {

std::int32_t floor_div(std::int32_t a, std::int32_t r) {
    return a >= 0 ? a / r : -((-a + r - 1) / r);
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

// Cells of spacing hk that overlap the probe bounds [lo, hi], per axis [first, last]. A cell that
// only touches the bounds at its lower face is not one: a lookup on that face has presence 1 from
// the cell below's corners (and a flat extent keeps its one cell).
void bound_cells(const Vec3d& lo, const Vec3d& hi, double hk, openvdb::Coord& first, openvdb::Coord& last) {
    auto lower = [&](double a) { return std::int32_t(std::floor(a / hk)); };
    auto upper = [&](double a, double b) { return std::max(lower(a), std::int32_t(std::ceil(b / hk)) - 1); };
    first = openvdb::Coord(lower(lo.x), lower(lo.y), lower(lo.z));
    last = openvdb::Coord(upper(lo.x, hi.x), upper(lo.y, hi.y), upper(lo.z, hi.z));
}

} // namespace

// Placed probes of a level as a grid: active where placed, the value says valid.
openvdb::BoolGrid::Ptr presence_grid(const std::vector<ProbeRecord>& probes, size_t begin, size_t end) {
    auto g = openvdb::BoolGrid::create(false);
    auto acc = g->getAccessor();
    for (size_t n = begin; n < end; ++n)
        acc.setValueOn(openvdb::Coord(probes[n].i, probes[n].j, probes[n].k), probes[n].valid);
    return g;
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

} // namespace tprobe
