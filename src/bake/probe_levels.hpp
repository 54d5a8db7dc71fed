// tprobe: the coarser levels of a placement (probe_grid.cpp's place_probes). A lookup blends
// level L with weight level_share(a_L) times what the finer levels leave, where a_L is the
// trilinear weight of the placed corners of the point's level-L cell (visibility.hpp,
// level_presence). So level L needs no help in a cell where a_L >= kLevelFullPresence at every
// point a lookup in the bounds can reach. Cells are named by their lowest corner; a level-L cell
// holds r^3 cells of level L - 1.
#pragma once

#include "tprobe/core/vec3.hpp"
#include "tprobe/probe_volume.hpp"

#include <openvdb/openvdb.h>

#include <cstdint>
#include <vector>

namespace tprobe {

using CellMask = openvdb::MaskGrid;

// Placed probes of a level as a grid: active where placed, the value says valid.
openvdb::BoolGrid::Ptr presence_grid(const std::vector<ProbeRecord>& probes, size_t begin, size_t end);

// The cells of a level (spacing hk) that need no coarser level: wherever lookups in the bounds
// meet them, the level answers alone (its presence is at least kLevelFullPresence: all 8 corners
// placed, or enough of them for the part inside the bounds); or every placed corner is invalid
// (the cell lies inside geometry, where no lookup belongs); or all of its sub-cells are such cells
// of the finer levels (`finer`, null for level 0).
CellMask::Ptr satisfied_cells(const openvdb::BoolGrid& present, const CellMask* finer, int r, const openvdb::CoordBBox& finer_bounds,
                              double hk, const Vec3d& lo, const Vec3d& hi);

// The cells of spacing hk that overlap the probe bounds [lo, hi]; a cell that only touches them at
// its lower face is not one.
openvdb::CoordBBox bound_box(const Vec3d& lo, const Vec3d& hi, double hk);

// The corners of those cells: how many probes the top level places at most.
double fill_corners(const Vec3d& lo, const Vec3d& hi, double hk);

// Level `level`'s candidates: the corners of its cells (spacing hk) that overlap the bounds and
// hold a sub-cell in the bounds that the finer levels do not satisfy. Below the top level only the
// cells around the finer level's probes are considered; the top level considers every cell of the
// bounds, so every point of the bounds gets an answer.
std::vector<ProbeRecord> coarse_candidates(int level, bool top, double hk, int r, const openvdb::BoolGrid& finer_present,
                                           const CellMask& finer_satisfied, const Vec3d& lo, const Vec3d& hi);

} // namespace tprobe
