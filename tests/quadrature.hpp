// Test helper: product Gauss-Legendre x uniform-phi quadrature on the sphere and hemisphere.
// With n Legendre nodes in z and m phi steps it integrates spherical polynomials of degree
// < min(2n, m) exactly, which makes the SH tests exact identities rather than Monte Carlo.
#pragma once

#include <tprobe/core/sampling.hpp>
#include <tprobe/core/vec3.hpp>

#include <cmath>
#include <vector>

namespace tprobe_test {

struct QuadPoint {
    tprobe::Vec3d d;
    double w;
};

inline void gauss_legendre(int n, std::vector<double>& x, std::vector<double>& w) {
    x.resize(n);
    w.resize(n);
    for (int i = 0; i < n; ++i) {
        double z = std::cos(tprobe::kPi * (i + 0.75) / (n + 0.5)), pp = 0;
        for (int it = 0; it < 100; ++it) {
            double p1 = 1, p2 = 0;
            for (int j = 1; j <= n; ++j) {
                const double p3 = p2;
                p2 = p1;
                p1 = ((2.0 * j - 1.0) * z * p2 - (j - 1.0) * p3) / j;
            }
            pp = n * (z * p1 - p2) / (z * z - 1.0);
            const double dz = p1 / pp;
            z -= dz;
            if (std::fabs(dz) < 1e-16) break;
        }
        x[i] = z;
        w[i] = 2.0 / ((1.0 - z * z) * pp * pp);
    }
}

// Sphere: weights sum to 4 pi.
inline std::vector<QuadPoint> sphere_quadrature(int n, int m) {
    std::vector<double> x, w;
    gauss_legendre(n, x, w);
    std::vector<QuadPoint> q;
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < m; ++j) {
            const double phi = 2 * tprobe::kPi * (j + 0.5) / m, r = std::sqrt(1 - x[i] * x[i]);
            q.push_back({{r * std::cos(phi), r * std::sin(phi), x[i]}, w[i] * 2 * tprobe::kPi / m});
        }
    return q;
}

// Hemisphere about unit n, with cos(theta) folded into the weight: sum w f(d) = int_H f cos.
inline std::vector<QuadPoint> cosine_hemisphere_quadrature(const tprobe::Vec3d& n, int nz, int m) {
    std::vector<double> x, w;
    gauss_legendre(nz, x, w);
    std::vector<QuadPoint> q;
    for (int i = 0; i < nz; ++i) {
        const double c = 0.5 * (x[i] + 1.0), wc = 0.5 * w[i]; // map [-1,1] -> [0,1]
        for (int j = 0; j < m; ++j) {
            const double phi = 2 * tprobe::kPi * (j + 0.5) / m, r = std::sqrt(1 - c * c);
            const tprobe::Vec3d local{r * std::cos(phi), r * std::sin(phi), c};
            q.push_back({tprobe::to_world(local, n), wc * c * 2 * tprobe::kPi / m});
        }
    }
    return q;
}

} // namespace tprobe_test
