// tprobe: the glossy BSDF at a path vertex: glTF's metallic-roughness model (scene.hpp's
// Material), a Lambertian term under a GGX coat, for the path tracers (Integrator::radiance and
// the wavefront integrator). Lambertian materials keep their own, shorter arithmetic there.
//
//     f(wo, wi) = (1 - metallic) (1 - F_d(wo.h)) albedo / pi + F(wo.h) D(h) G2(wo, wi) / (4 n.wo n.wi)
//
// with F Schlick's Fresnel of F0 = mix(f0, albedo, metallic) and F_d that of the dielectric's f0
// (core/ggx.hpp's functions). The bounce draws the lobe's visible normals (Heitz 2018) or the
// cosine, chosen per vertex in proportion to each term's weight at normal incidence of wo, and
// its density is the mixture's (one-sample MIS of the two techniques), so MIS against the lights
// weighs the whole BSDF.
#pragma once

#include "tprobe/core/color.hpp"
#include "tprobe/core/ggx.hpp"
#include "tprobe/core/sampling.hpp"
#include "tprobe/scene.hpp"

#include <algorithm>
#include <cmath>

namespace tprobe {

class GlossyBsdf {
  public:
    // wo: unit, towards where the path came from; n: unit, on wo's side.
    GlossyBsdf(const Material& m, const Vec3f& albedo, const Vec3f& n, const Vec3f& wo) : n_(n) {
        orthonormal_basis(n, t_, b_);
        wo_ = local(wo);
        wo_.z = std::max(wo_.z, 1e-6f);
        alpha_ = ggx::alpha_of(std::clamp(m.roughness, 0.0f, 1.0f));
        const float metal = std::clamp(m.metallic, 0.0f, 1.0f);
        diffuse_ = albedo * ((1 - metal) * float(1.0 / kPi));
        f0d_ = m.f0;
        f0_ = m.f0 * (1 - metal) + albedo * metal;
        // The lobe's share of the bounce: its Fresnel against the Lambertian term at wo.
        const float spec = luma(ggx::fresnel_schlick(f0_, wo_.z));
        const float dif = luma(diffuse_ * float(kPi)) * (1 - luma(ggx::fresnel_schlick(f0d_, wo_.z)));
        p_spec_ = spec + dif > 0 ? std::clamp(spec / (spec + dif), 0.05f, 1.0f) : 1.0f;
        if (!(dif > 0)) p_spec_ = 1.0f;
    }
    // Nothing to reflect: the path ends.
    bool black() const {
        return !(std::max(diffuse_.x, std::max(diffuse_.y, diffuse_.z)) > 0) && !(std::max(f0_.x, std::max(f0_.y, f0_.z)) > 0);
    }
    // f(wo, wi) max(n.wi, 0) for unit world wi, and the density sample() draws wi with.
    Vec3f eval(const Vec3f& wi_world, float& pdf) const {
        const Vec3f wi = local(wi_world);
        pdf = 0;
        if (!(wi.z > 0)) return {};
        const Vec3f h = ggx::half_vector(wo_, wi);
        const float voh = dot(wo_, h);
        const Vec3f F = ggx::fresnel_schlick(f0_, voh), Fd = ggx::fresnel_schlick(f0d_, voh);
        const float spec = ggx::brdf(wo_, wi, alpha_);
        pdf = p_spec_ * ggx::reflected_pdf(wo_, wi, alpha_) + (1 - p_spec_) * wi.z * float(1.0 / kPi);
        return (diffuse_ * (Vec3f{1, 1, 1} - Fd) + F * spec) * wi.z;
    }
    // The bounce from three uniform numbers: unit world wi, the weight f cos / pdf and pdf. False
    // when the draw leaves the hemisphere (the path ends, as radiance() ends it on a zero pdf).
    bool sample(float u1, float u2, float u3, Vec3f& wi, Vec3f& weight, float& pdf) const {
        Vec3f l;
        if (u3 < p_spec_) {
            const Vec3f h = ggx::sample_visible_normal(wo_, alpha_, u1, u2);
            l = ggx::reflect(wo_, h);
        } else {
            l = cosine_hemisphere(u1, u2);
        }
        if (!(l.z > 0)) return false;
        wi = normalize(t_ * l.x + b_ * l.y + n_ * l.z);
        const Vec3f fc = eval(wi, pdf);
        if (!(pdf > 0) || !std::isfinite(pdf)) return false;
        weight = fc / pdf;
        return true;
    }

  private:
    Vec3f local(const Vec3f& w) const { return {dot(w, t_), dot(w, b_), dot(w, n_)}; }
    Vec3f n_, t_, b_, wo_;
    Vec3f diffuse_, f0d_, f0_;
    float alpha_ = 1, p_spec_ = 1;
};

} // namespace tprobe
