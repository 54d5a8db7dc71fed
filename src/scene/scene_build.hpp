// tprobe (internal): appending geometry to a Scene: built-in shapes and mesh files.
#pragma once

#include "tprobe/limits.hpp"
#include "tprobe/scene.hpp"

#include <array>
#include <map>
#include <string>

namespace tprobe {

using Mat4 = std::array<double, 16>; // row-major, column vectors: p' = M p
constexpr Mat4 kIdentity{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
Vec3d transform_point(const Mat4& m, const Vec3d& p);
Mat4 multiply(const Mat4& a, const Mat4& b);
double determinant3(const Mat4& m);

struct GeometryBuilder {
    Scene& scene;
    std::string file; // for messages
    std::size_t degenerate_dropped = 0;
    std::uint32_t part = ~0u; // the part triangles go to; a new one at the first triangle

    void next_part() { part = scene.part_count++; }

    // Adds a triangle in world space; drops (and counts) zero-area ones; throws on non-finite.
    void triangle(const Vec3d& a, const Vec3d& b, const Vec3d& c, std::uint32_t material, const float* uva = nullptr,
                  const float* uvb = nullptr, const float* uvc = nullptr);
    void polygon(const std::vector<Vec3d>& pts, std::uint32_t material, const Mat4& xf);
    void box(const Vec3d& lo, const Vec3d& hi, bool inside, std::uint32_t material, const Mat4& xf);
    void sphere(const Vec3d& c, double r, int subdivisions, bool inside, std::uint32_t material, const Mat4& xf);
};

// Mesh files. `material_override` >= 0 replaces the file's materials. Textures are loaded into
// scene.textures; every file read is appended to `files_read` for the scene hash.
void append_obj(GeometryBuilder& g, const std::string& path, const Mat4& xf, int material_override, std::vector<std::string>& files_read);
void append_gltf(GeometryBuilder& g, const std::string& path, const Mat4& xf, int material_override, std::vector<std::string>& files_read);

} // namespace tprobe
