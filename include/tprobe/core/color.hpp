// tprobe: the YCoCg-R colour lifting used by the T-vector (the T-vector proposal's irradiance_to_T, docs/tvector.md).
//
// Forward lifting (exactly the proposal's steps):   Co = R - B;  t = B + Co/2;  Cg = G - t;  Y = t + Cg/2
// Inverse (the same steps undone in reverse):   t = Y - Cg/2; G = Cg + t;   B = t - Co/2; R = B + Co
// Expanding gives Y = R/4 + G/2 + B/4, Co = R - B, Cg = G - (R + B)/2. Each step is a lifting step,
// so the inverse is exact in exact arithmetic and within a few ulps in floating point. All three
// are linear in RGB, so they commute with Monte Carlo sums, scaling and interpolation.
#pragma once

#include "vec3.hpp"

namespace tprobe {

template <typename Real> struct BasicYCoCg { Real Y = 0, Co = 0, Cg = 0; };

template <typename Real> constexpr BasicYCoCg<Real> rgb_to_ycocg(const BasicVec3<Real>& rgb) {
    const Real Co = rgb.x - rgb.z;
    const Real t = rgb.z + Co * Real(0.5);
    const Real Cg = rgb.y - t;
    const Real Y = t + Cg * Real(0.5);
    return {Y, Co, Cg};
}

template <typename Real> constexpr BasicVec3<Real> ycocg_to_rgb(const BasicYCoCg<Real>& c) {
    const Real t = c.Y - c.Cg * Real(0.5);
    const Real G = c.Cg + t;
    const Real B = t - c.Co * Real(0.5);
    const Real R = B + c.Co;
    return {R, G, B};
}

// Luma of the lifting, Y = R/4 + G/2 + B/4 (not Rec.709 luminance: the T-vector uses this weight).
template <typename Real> constexpr Real luma(const BasicVec3<Real>& rgb) {
    return Real(0.25) * rgb.x + Real(0.5) * rgb.y + Real(0.25) * rgb.z;
}

} // namespace tprobe
