// The narrow band of grid points around a triangle mesh, by OpenVDB's mesh-to-volume. It has a
// file of its own because it is almost all OpenVDB template code: the sanitized build compiles it
// uninstrumented, as libopenvdb itself is (CMakeLists.txt), and the placement code around it
// (probe_grid.cpp) instrumented.
#pragma once

#include <openvdb/openvdb.h>

#include <vector>

namespace tprobe {

// The unsigned distance (world units) at every point of the grid of spacing h within band_voxels
// of a triangle of `points` (world space) and `triangles`, as OpenVDB's
// meshToUnsignedDistanceField computes it (an empty grid, background band_voxels, without
// triangles). With `closest_polygon`, that grid receives each band point's nearest triangle (an
// index into `triangles`). openvdb::initialize() must have run.
openvdb::FloatGrid::Ptr unsigned_distance_band(const std::vector<openvdb::Vec3s>& points, const std::vector<openvdb::Vec3I>& triangles,
                                               double h, float band_voxels, openvdb::Int32Grid* closest_polygon);

} // namespace tprobe
