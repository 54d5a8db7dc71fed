// tprobe: Stein's unbiased risk estimate for a linear smoother, and what the denoiser needs to use it.
#pragma once

#include "vec3.hpp"

#include <cmath>

namespace tprobe {

// Stein's unbiased risk estimate (Stein 1981; for choosing a filter per pixel, Li, Wu and Chuang,
// "SURE-based Optimization for Adaptive Sampling and Reconstruction", SIGGRAPH Asia 2012). For a
// noisy value y = x + n, E n = 0, Var n = s2, and an estimate f(y),
//   E |f - x|^2 = E |f - y|^2 - s2 + 2 s2 E[df/dy],
// since E |f - x|^2 = E |f - y|^2 + 2 E[n.(f - x)] - E n^2 and, for Gaussian n, E[n g(y)] =
// s2 E[g'(y)] (Stein's lemma). For a linear smoother f = sum_q k_q y_q, df_p/dy_p = k_pp, the
// probe's own weight in the final kernel. Over the components (Y, v), with Var Y = var_y, the
// trace of v's covariance var_v (spread evenly over its components) and the divergences div_y =
// dfY/dyY and div_v (the mean of dfv_c/dyv_c over the components c):
//   risk = (f_Y - y_Y)^2 + |f_v - y_v|^2 + var_y (2 div_y - 1) + var_v (2 div_v - 1).
// A single probe's risk is one noisy sample of its squared error (it can be negative); only its
// mean over many probes is the mean squared error.
inline double stein_risk(double dY, const Vec3f& dv, double var_y, double var_v, double div_y, double div_v) {
    const double err = dY * dY + double(dv.x) * dv.x + double(dv.y) * dv.y + double(dv.z) * dv.z;
    return err + std::fmax(0.0, var_y) * (2.0 * div_y - 1.0) + std::fmax(0.0, var_v) * (2.0 * div_v - 1.0);
}

} // namespace tprobe
