#include "bake/mesh_band.hpp"

#include <openvdb/tools/MeshToVolume.h>

namespace tprobe {

openvdb::FloatGrid::Ptr unsigned_distance_band(const std::vector<openvdb::Vec3s>& points, const std::vector<openvdb::Vec3I>& triangles,
                                               double h, float band_voxels, openvdb::Int32Grid* closest_polygon) {
    if (triangles.empty()) return openvdb::FloatGrid::create(band_voxels);
    const auto xform = openvdb::math::Transform::createLinearTransform(h);
    std::vector<openvdb::Vec3s> index_points(points.size());
    for (size_t n = 0; n < points.size(); ++n) { // as OpenVDB's TransformPoints does it
        const openvdb::Vec3d q = xform->worldToIndex(openvdb::Vec3d(double(points[n].x()), double(points[n].y()), double(points[n].z())));
        index_points[n] = openvdb::Vec3s(float(q.x()), float(q.y()), float(q.z()));
    }
    const openvdb::tools::QuadAndTriangleDataAdapter<openvdb::Vec3s, openvdb::Vec3I> mesh(index_points.data(), index_points.size(),
                                                                                          triangles.data(), triangles.size());
    return openvdb::tools::meshToVolume<openvdb::FloatGrid>(mesh, *xform, band_voxels, band_voxels, openvdb::tools::UNSIGNED_DISTANCE_FIELD,
                                                            closest_polygon);
}

} // namespace tprobe
