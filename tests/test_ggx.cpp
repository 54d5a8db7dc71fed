// core/ggx.hpp against exact identities: D's normalisation, the visible normals' density
// integrating to one (Heitz 2014's projected-area identity), reciprocity, and the white furnace:
// the lobe's directional albedo by importance sampling of the visible normals against the same
// integral by quadrature, at roughness 0.1 to 1 and view angles to 85 degrees.
#include <tprobe/core/ggx.hpp>
#include <tprobe/core/sampling.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>

using namespace tprobe;

namespace {

constexpr double kPiD = 3.14159265358979323846;

// The integral of f(w) over the upper hemisphere by the midpoint rule in (cos theta, phi), which
// is uniform in solid angle: n x 4n cells.
template <typename F> double hemisphere(F&& f, int n) {
    double sum = 0;
    for (int i = 0; i < n; ++i) {
        const double z = (i + 0.5) / n, r = std::sqrt(std::fmax(0.0, 1 - z * z));
        for (int j = 0; j < 4 * n; ++j) {
            const double phi = (j + 0.5) * 2 * kPiD / (4 * n);
            sum += f(Vec3d{r * std::cos(phi), r * std::sin(phi), z});
        }
    }
    return sum * (2 * kPiD) / (double(n) * 4 * n);
}

// The same with cells crowded towards the pole (z = 1 - (1 - s)^3), for sharp lobes: the
// Jacobian dz/ds = 3 (1 - s)^2 weights each cell.
template <typename F> double hemisphere_sharp(F&& f, int n) {
    double sum = 0;
    for (int i = 0; i < n; ++i) {
        const double s = (i + 0.5) / n, t = 1 - s, z = 1 - t * t * t, dz = 3 * t * t;
        const double r = std::sqrt(std::fmax(0.0, 1 - z * z));
        for (int j = 0; j < 4 * n; ++j) {
            const double phi = (j + 0.5) * 2 * kPiD / (4 * n);
            sum += dz * f(Vec3d{r * std::cos(phi), r * std::sin(phi), z});
        }
    }
    return sum * (2 * kPiD) / (double(n) * 4 * n);
}

Vec3d view_at(double degrees) {
    const double t = degrees * kPiD / 180;
    return Vec3d{std::sin(t), 0, std::cos(t)};
}

} // namespace

TEST_CASE("ggx: D is normalised, and the visible normals' density integrates to one for every view", "[ggx]") {
    for (double roughness : {0.1, 0.2, 0.4, 0.6, 0.8, 1.0}) {
        const double alpha = ggx::alpha_of(roughness);
        INFO("roughness " << roughness);
        // integral of D(h) (n.h) dh = 1
        const double projected = hemisphere_sharp([&](const Vec3d& h) { return ggx::distribution(h, alpha) * h.z; }, 700);
        CHECK(std::fabs(projected - 1) < 1e-4);
        // integral of D_wo(h) dh = 1: the microfacets' projected area seen from wo is the surface's
        for (double deg : {0.0, 30.0, 60.0, 80.0}) {
            INFO("view " << deg << " degrees");
            const Vec3d wo = view_at(deg);
            const double visible = hemisphere_sharp([&](const Vec3d& h) { return ggx::visible_normal_pdf(wo, h, alpha); }, 700);
            CHECK(std::fabs(visible - 1) < 2e-4);
        }
    }
    // Masking: 1 at normal incidence, falling towards grazing; 0 below the surface.
    CHECK(ggx::masking(Vec3d{0, 0, 1}, 0.5) == 1.0);
    CHECK(ggx::masking(view_at(80), 0.5) < ggx::masking(view_at(40), 0.5));
    CHECK(ggx::masking(Vec3d{0, 0.6, -0.8}, 0.5) == 0.0);
    CHECK(ggx::alpha_of(0.0) > 0.0);
}

TEST_CASE("ggx: the BRDF is reciprocal, and Fresnel is F0 at normal incidence and 1 at grazing", "[ggx]") {
    Rng rng(7);
    double worst = 0;
    for (int k = 0; k < 2000; ++k) {
        auto dir = [&] {
            const double z = 1e-3 + (1 - 1e-3) * rng.next_double(), phi = 2 * kPiD * rng.next_double(), r = std::sqrt(1 - z * z);
            return Vec3d{r * std::cos(phi), r * std::sin(phi), z};
        };
        const Vec3d a = dir(), b = dir();
        const double alpha = ggx::alpha_of(0.05 + 0.95 * rng.next_double());
        const double ab = ggx::brdf(a, b, alpha), ba = ggx::brdf(b, a, alpha);
        REQUIRE(ab >= 0);
        worst = std::fmax(worst, std::fabs(ab - ba) / std::fmax(ab, 1e-300));
    }
    CHECK(worst < 1e-13);
    CHECK(ggx::brdf(Vec3d{0, 0, 1}, Vec3d{0, 0.6, -0.8}, 0.3) == 0.0); // light from below
    const Vec3d f0{0.04, 0.5, 0.95};
    const Vec3d at_normal = ggx::fresnel_schlick(f0, 1.0), at_grazing = ggx::fresnel_schlick(f0, 0.0);
    for (int c = 0; c < 3; ++c) {
        CHECK(at_normal[c] == f0[c]);
        CHECK(at_grazing[c] == Approx(1.0).margin(1e-15));
    }
}

TEST_CASE("ggx: white furnace: the lobe's albedo by sampling its visible normals is the quadrature's within 1%, roughness 0.1 to 1",
          "[ggx]") {
    std::printf("ggx white furnace (F = 1): directional albedo by quadrature / by sampling the visible normals (4096 samples)\n"
                "  %-9s %8s %8s %8s %8s %8s\n",
                "roughness", "0 deg", "30 deg", "60 deg", "75 deg", "85 deg");
    for (double roughness : {0.1, 0.2, 0.4, 0.6, 0.8, 1.0}) {
        const double alpha = ggx::alpha_of(roughness);
        std::printf("  %-9.1f", roughness);
        for (double deg : {0.0, 30.0, 60.0, 75.0, 85.0}) {
            const Vec3d wo = view_at(deg);
            // The albedo with F = 1: the integral of brdf(wo, wi) cos(wi) over wi.
            const double quad =
                hemisphere_sharp([&](const Vec3d& wi) { return ggx::brdf(wo, wi, alpha) * wi.z; }, roughness < 0.3 ? 1400 : 400);
            // Importance sampling of the visible normals, stratified on a 64 x 64 grid.
            double mc = 0;
            constexpr int kSide = 64;
            Rng rng(std::uint64_t(roughness * 1000) * 131 + std::uint64_t(deg));
            for (int i = 0; i < kSide; ++i)
                for (int j = 0; j < kSide; ++j) {
                    const double u1 = (i + rng.next_double()) / kSide, u2 = (j + rng.next_double()) / kSide;
                    const Vec3d h = ggx::sample_visible_normal(wo, alpha, u1, u2);
                    const Vec3d wi = ggx::reflect(wo, h);
                    const double w = ggx::albedo_weight(wo, wi, alpha);
                    if (w > 0) {
                        // The weight is brdf cos / pdf: the pdf the sample was drawn with.
                        const double direct = ggx::brdf(wo, wi, alpha) * wi.z / ggx::reflected_pdf(wo, wi, alpha);
                        REQUIRE(std::fabs(direct - w) <= 1e-9 * w);
                    }
                    mc += w;
                }
            mc /= kSide * kSide;
            std::printf(" %.4f/%.4f", quad, mc);
            INFO("roughness " << roughness << ", view " << deg << " degrees: quadrature " << quad << ", sampled " << mc);
            CHECK(std::fabs(mc - quad) <= 0.01 * quad);
            CHECK(quad <= 1.0 + 1e-3); // a single-scattering lobe loses energy, never gains it
            if (deg == 0.0) {
                // Seen head-on, Lambda(wo) = 0 and wi = reflect(n, h) is at twice h's angle. With
                // s = t / (alpha^2 + t), t = tan^2 of h's angle (GGX's CDF of D(h) n.h), the albedo
                // is the integral over s from 0 to 1 / (1 + alpha^2) (wi above the horizon) of
                // 1 / (1 + Lambda(wi)), tan^2 of wi's angle being 4 t / (1 - t)^2. At alpha = 1
                // it is 1 - ln 2 exactly.
                double head_on = 0;
                constexpr int kSteps = 200000;
                const double a2 = alpha * alpha, top = 1 / (1 + a2);
                for (int k = 0; k < kSteps; ++k) {
                    const double sk = (k + 0.5) * top / kSteps, t = a2 * sk / (1 - sk), tan2 = 4 * t / ((1 - t) * (1 - t));
                    head_on += 1 / (1 + (std::sqrt(1 + a2 * tan2) - 1) / 2);
                }
                head_on *= top / kSteps;
                CHECK(std::fabs(quad - head_on) < 2e-4);
                if (roughness == 1.0) CHECK(std::fabs(head_on - (1 - std::log(2.0))) < 1e-7);
            }
        }
        std::printf("\n");
    }
    // A smooth lobe seen head-on keeps nearly all: alpha 0.01 loses under 0.1%.
    const double smooth = hemisphere_sharp([](const Vec3d& wi) { return ggx::brdf(Vec3d{0, 0, 1}, wi, ggx::alpha_of(0.1)) * wi.z; }, 1500);
    CHECK(smooth > 0.995);
    CHECK(hemisphere([](const Vec3d& w) { return w.z; }, 200) == Approx(kPiD).epsilon(1e-4)); // the quadrature itself
}
