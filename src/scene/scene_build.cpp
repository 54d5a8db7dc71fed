#include "scene/scene_build.hpp"

#include "tprobe/core/sampling.hpp"
#include "tprobe/error.hpp"

#include <cmath>

namespace tprobe {

Vec3d transform_point(const Mat4& m, const Vec3d& p) {
    return {m[0] * p.x + m[1] * p.y + m[2] * p.z + m[3], m[4] * p.x + m[5] * p.y + m[6] * p.z + m[7],
            m[8] * p.x + m[9] * p.y + m[10] * p.z + m[11]};
}

Mat4 multiply(const Mat4& a, const Mat4& b) {
    Mat4 r{};
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j)
            for (int k = 0; k < 4; ++k)
                r[size_t(4 * i + j)] += a[size_t(4 * i + k)] * b[size_t(4 * k + j)];
    return r;
}

double determinant3(const Mat4& m) {
    return m[0] * (m[5] * m[10] - m[6] * m[9]) - m[1] * (m[4] * m[10] - m[6] * m[8]) + m[2] * (m[4] * m[9] - m[5] * m[8]);
}

void GeometryBuilder::triangle(const Vec3d& a, const Vec3d& b, const Vec3d& c, std::uint32_t material, const float* uva, const float* uvb,
                               const float* uvc) {
    for (const Vec3d* p : {&a, &b, &c}) {
        if (!isfinite(*p)) throw Error(file + ": vertex has a NaN or infinite coordinate");
        for (int i = 0; i < 3; ++i)
            if (std::fabs((*p)[i]) > limits::kMaxCoordinate)
                throw Error(file + ": vertex coordinate " + std::to_string((*p)[i]) + " is beyond +-1e12 scene units");
    }
    const Vec3d n = cross(b - a, c - a);
    // Zero area in float terms: the normal would not be representable.
    const double scale = std::fmax(length(b - a), length(c - a));
    if (!(length(n) > scale * scale * 1e-12)) {
        ++degenerate_dropped;
        return;
    }
    auto& s = scene;
    const auto base = std::uint32_t(s.positions.size());
    const Vec3d* pts[3] = {&a, &b, &c};
    const float* uvs[3] = {uva, uvb, uvc};
    for (int i = 0; i < 3; ++i) {
        s.positions.push_back(Vec3f(*pts[i]));
        s.uvs.push_back(uvs[i] ? uvs[i][0] : 0.0f);
        s.uvs.push_back(uvs[i] ? uvs[i][1] : 0.0f);
    }
    s.indices.insert(s.indices.end(), {base, base + 1, base + 2});
    s.tri_material.push_back(material);
    if (part == ~0u) next_part();
    s.tri_part.push_back(part);
}

void GeometryBuilder::polygon(const std::vector<Vec3d>& pts, std::uint32_t material, const Mat4& xf) {
    const bool flip = determinant3(xf) < 0;
    for (size_t i = 1; i + 1 < pts.size(); ++i) {
        const Vec3d a = transform_point(xf, pts[0]), b = transform_point(xf, pts[i]), c = transform_point(xf, pts[i + 1]);
        if (flip)
            triangle(a, c, b, material);
        else
            triangle(a, b, c, material);
    }
}

void GeometryBuilder::box(const Vec3d& lo, const Vec3d& hi, bool inside, std::uint32_t material, const Mat4& xf) {
    // Faces wound counter-clockwise seen from outside (normals point out), reversed for a room.
    const Vec3d p[8] = {{lo.x, lo.y, lo.z}, {hi.x, lo.y, lo.z}, {hi.x, hi.y, lo.z}, {lo.x, hi.y, lo.z},
                        {lo.x, lo.y, hi.z}, {hi.x, lo.y, hi.z}, {hi.x, hi.y, hi.z}, {lo.x, hi.y, hi.z}};
    const int f[6][4] = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4}, {3, 7, 6, 2}, {0, 4, 7, 3}, {1, 2, 6, 5}};
    for (const auto& q : f) {
        if (inside)
            polygon({p[q[3]], p[q[2]], p[q[1]], p[q[0]]}, material, xf);
        else
            polygon({p[q[0]], p[q[1]], p[q[2]], p[q[3]]}, material, xf);
    }
}

void GeometryBuilder::sphere(const Vec3d& c, double r, int subdivisions, bool inside, std::uint32_t material, const Mat4& xf) {
    // A UV sphere; winding gives outward normals, reversed when `inside` (a closed room).
    const int nt = subdivisions, np = 2 * subdivisions;
    auto P = [&](int i, int j) {
        const double th = kPi * double(i) / nt, ph = 2 * kPi * double(j) / np;
        return c + Vec3d{std::sin(th) * std::cos(ph), std::cos(th), -std::sin(th) * std::sin(ph)} * r;
    };
    for (int i = 0; i < nt; ++i)
        for (int j = 0; j < np; ++j) {
            const Vec3d a = P(i, j), b = P(i + 1, j), cc = P(i + 1, j + 1), d = P(i, j + 1);
            std::vector<Vec3d> quad = {a, b, cc, d};
            if (inside) quad = {a, d, cc, b};
            polygon(quad, material, xf);
        }
}

} // namespace tprobe
