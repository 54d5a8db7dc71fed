// tprobe: the GGX (Trowbridge-Reitz) microfacet specular lobe with Smith masking, as pure
// functions in the shading frame: z is the surface normal, every direction a unit vector, and the
// outgoing (view) direction wo and incoming (light) direction wi point away from the surface.
//
// Sources: Walter, Marschner, Li, Torrance 2007, "Microfacet Models for Refraction through Rough
// Surfaces" (D and the BRDF's form); Heitz 2014, "Understanding the Masking-Shadowing Function in
// Microfacet-Based BRDFs" (Lambda, the height-correlated G2, the visible normals' density);
// Heitz 2018, "Sampling the GGX Distribution of Visible Normals" (the sampling routine);
// Schlick 1994 (the Fresnel approximation); Burley 2012 (alpha = roughness^2).
#pragma once

#include "vec3.hpp"

#include <cmath>

namespace tprobe {
namespace ggx {

template <typename Real> constexpr Real kPi = Real(3.14159265358979323846);

// The distribution's width from a perceptual roughness in [0, 1] (Burley): alpha = r^2, kept
// above 1e-4 so that a mirror-like lobe stays a function.
template <typename Real> inline Real alpha_of(Real roughness) {
    const Real a = roughness * roughness;
    return a < Real(1e-4) ? Real(1e-4) : a;
}

// D(h) = alpha^2 / (pi ((n.h)^2 (alpha^2 - 1) + 1)^2) for n.h > 0, else 0. Normalised so that
// the projected microfacet area covers the macro surface: integral of D(h) (n.h) dh = 1.
template <typename Real> inline Real distribution(const BasicVec3<Real>& h, Real alpha) {
    if (!(h.z > 0)) return 0;
    const Real a2 = alpha * alpha, c2 = h.z * h.z;
    const Real d = c2 * (a2 - 1) + 1;
    return a2 / (kPi<Real> * d * d);
}

// Smith's Lambda for GGX (Heitz 2014, eq. 72): (-1 + sqrt(1 + alpha^2 tan^2 theta)) / 2, written
// with tan^2 = (1 - cos^2) / cos^2 so that it needs no trigonometry.
template <typename Real> inline Real lambda(const BasicVec3<Real>& w, Real alpha) {
    const Real c2 = w.z * w.z;
    if (!(c2 > 0)) return Real(1e30);
    const Real t2 = (1 - c2) / c2;
    return (std::sqrt(1 + alpha * alpha * t2) - 1) / 2;
}

// Masking of one direction, G1 = 1 / (1 + Lambda), and the height-correlated masking-shadowing
// of a pair, G2 = 1 / (1 + Lambda(wo) + Lambda(wi)) (Heitz 2014, eq. 99): both 0 below the surface.
template <typename Real> inline Real masking(const BasicVec3<Real>& w, Real alpha) {
    return w.z > 0 ? 1 / (1 + lambda(w, alpha)) : Real(0);
}
template <typename Real> inline Real masking_shadowing(const BasicVec3<Real>& wo, const BasicVec3<Real>& wi, Real alpha) {
    if (!(wo.z > 0) || !(wi.z > 0)) return 0;
    return 1 / (1 + lambda(wo, alpha) + lambda(wi, alpha));
}

// Schlick's Fresnel: F0 + (1 - F0) (1 - cos)^5, per channel.
template <typename Real> inline BasicVec3<Real> fresnel_schlick(const BasicVec3<Real>& f0, Real cos_theta) {
    const Real m = cos_theta < 0 ? Real(1) : cos_theta > 1 ? Real(0) : 1 - cos_theta;
    const Real m5 = (m * m) * (m * m) * m;
    return f0 + (BasicVec3<Real>{1, 1, 1} - f0) * m5;
}

// The half vector of a reflection, normalised; zero where wo = -wi.
template <typename Real> inline BasicVec3<Real> half_vector(const BasicVec3<Real>& wo, const BasicVec3<Real>& wi) {
    const BasicVec3<Real> h = wo + wi;
    const Real l2 = dot(h, h);
    return l2 > 0 ? h / std::sqrt(l2) : BasicVec3<Real>{0, 0, 0};
}

// The BRDF without Fresnel: D(h) G2(wo, wi) / (4 |n.wo| |n.wi|), 0 unless both are above the
// surface. Symmetric in wo and wi (reciprocity). Times fresnel_schlick(f0, wo.h) it is the lobe.
template <typename Real> inline Real brdf(const BasicVec3<Real>& wo, const BasicVec3<Real>& wi, Real alpha) {
    if (!(wo.z > 0) || !(wi.z > 0)) return 0;
    const BasicVec3<Real> h = half_vector(wo, wi);
    return distribution(h, alpha) * masking_shadowing(wo, wi, alpha) / (4 * wo.z * wi.z);
}

// The density of the normals visible from wo (Heitz 2014, eq. 38):
// D_wo(h) = G1(wo) max(0, wo.h) D(h) / (n.wo); it integrates to 1 over h.
template <typename Real> inline Real visible_normal_pdf(const BasicVec3<Real>& wo, const BasicVec3<Real>& h, Real alpha) {
    if (!(wo.z > 0)) return 0;
    const Real c = dot(wo, h);
    return c > 0 ? masking(wo, alpha) * c * distribution(h, alpha) / wo.z : Real(0);
}

// A normal distributed as D_wo from two uniform numbers in [0, 1) (Heitz 2018, listing 1): the
// view direction stretched to the hemisphere configuration, a point on the projected disk, back.
template <typename Real> inline BasicVec3<Real> sample_visible_normal(const BasicVec3<Real>& wo, Real alpha, Real u1, Real u2) {
    const BasicVec3<Real> vh = normalize(BasicVec3<Real>{alpha * wo.x, alpha * wo.y, wo.z});
    const Real len2 = vh.x * vh.x + vh.y * vh.y;
    const BasicVec3<Real> t1 = len2 > 0 ? BasicVec3<Real>{-vh.y, vh.x, 0} / std::sqrt(len2) : BasicVec3<Real>{1, 0, 0};
    const BasicVec3<Real> t2 = cross(vh, t1);
    const Real r = std::sqrt(u1), phi = 2 * kPi<Real> * u2;
    const Real p1 = r * std::cos(phi);
    Real p2 = r * std::sin(phi);
    const Real s = (1 + vh.z) / 2;
    p2 = (1 - s) * std::sqrt(1 - p1 * p1) + s * p2;
    const Real p3 = std::sqrt(std::fmax(Real(0), 1 - p1 * p1 - p2 * p2));
    const BasicVec3<Real> nh = t1 * p1 + t2 * p2 + vh * p3;
    return normalize(BasicVec3<Real>{alpha * nh.x, alpha * nh.y, std::fmax(Real(1e-9), nh.z)});
}

// The reflection of wo about h, and the density of wi sampled so: D_wo(h) / (4 wo.h).
template <typename Real> inline BasicVec3<Real> reflect(const BasicVec3<Real>& wo, const BasicVec3<Real>& h) {
    return h * (2 * dot(wo, h)) - wo;
}
template <typename Real> inline Real reflected_pdf(const BasicVec3<Real>& wo, const BasicVec3<Real>& wi, Real alpha) {
    const BasicVec3<Real> h = half_vector(wo, wi);
    const Real c = dot(wo, h);
    return c > 0 ? visible_normal_pdf(wo, h, alpha) / (4 * c) : Real(0);
}

// One sample of the lobe's directional albedo without Fresnel, brdf(wo, wi) cos(wi) / pdf(wi) for
// wi drawn by sample_visible_normal: the masking of wi, G2 / G1(wo), in closed form (0 when wi falls
// below the surface).
template <typename Real> inline Real albedo_weight(const BasicVec3<Real>& wo, const BasicVec3<Real>& wi, Real alpha) {
    if (!(wi.z > 0) || !(wo.z > 0)) return 0;
    return masking_shadowing(wo, wi, alpha) / masking(wo, alpha);
}

} // namespace ggx
} // namespace tprobe
