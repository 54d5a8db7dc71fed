// tprobe: diffuse light transport. Multi-bounce path tracing with next-event estimation to the
// analytic lights, emissive triangles and the environment (MIS with the power heuristic), and
// Russian roulette after three bounces.
#pragma once

#include "tprobe/core/sampling.hpp"
#include "tprobe/core/sh.hpp"
#include "tprobe/core/spherical_triangle.hpp"
#include "tprobe/core/tvector.hpp"
#include "tprobe/scene.hpp"
#include "trace/environment.hpp"
#include "trace/tracer.hpp"

#include <cstddef>
#include <cstdint>
#include <vector>

namespace tprobe {

// A light seen from a point as a direction and an irradiance at normal incidence (W m^-2), after
// the shadow ray: the exact contribution of a delta light (or one sample of a sun disc).
struct DirectLight {
    Vec3f dir;              // unit, from the point towards the light
    Vec3f E;                // irradiance on a surface facing the light
    std::uint8_t group = 0; // the light's group (Scene::light_groups)
};

// What the first ray segment saw. When radiance() is given a FirstHit, the radiance emitted at
// the first vertex (an emitter's front, or the environment on a miss) is left out of its result
// and reported here with the density light sampling from the origin would give that direction, so
// the caller can weight it against its own light samples (MIS at the probe or reference point).
struct FirstHit {
    bool hit = false;
    bool backface = false; // hit a back face (geometric orientation)
    float t = 0;
    Vec3f emitted{};        // radiance emitted towards the origin by the first vertex
    float light_pdf = 0;    // solid-angle density of light_samples() producing this direction
    bool emitter = false;   // `emitted` is an emissive triangle's (not the environment's)
    std::uint8_t group = 0; // the light group of `emitted`
};

// One light sample from a point, already shadow-tested: radiance Le arriving from wi with
// solid-angle density pdf.
struct LightSample {
    Vec3f wi, Le;
    float pdf;
    bool mis = true;        // false: the only technique for its directions (ProbeEmitters), weight 1 / pdf
    bool visible = true;    // its shadow ray passed (light_samples also reports blocked ProbeEmitters samples)
    std::uint8_t group = 0; // the light group of its emitter (or the environment)
};

// The emissive triangles facing one point (a probe), for drawing directions uniformly in their
// solid angles (Integrator::sample_probe_emitter). Each triangle is chosen in proportion to
// luma(Le) times its solid angle, so the density of a direction inside triangle t is
// luma(Le_t) / S with S the sum over t' of luma(Le_t') omega_t', and every unoccluded sample's luma
// estimate is S, whichever triangle and direction it drew: no luma noise where a probe sees its
// lights unshadowed. The table also holds the light the facing emitters would give the point
// unoccluded, exactly, for the probe estimator's control variate (probe_estimator.hpp,
// EmitterBatch). Built per probe at O(emissive triangles), so only for scenes with at most kLimit
// of them (`active`); beyond that probes sample emitters over their area as path vertices do.
struct ProbeEmitters {
    static constexpr std::size_t kLimit = 64;
    // A triangle's SH L2 quadrature: 16 Gauss-Legendre nodes, on each of 2 x 2 sub-squares of
    // Arvo's map beyond this solid angle (sr).
    static constexpr double kSplitSolidAngle = 0.5;
    struct Entry {
        SphericalTriangleSampler arvo; // its directions (unit vertex directions, solid angle)
        Vec3d p0, normal;              // vertex 0 relative to the point; unit normal (for the shadow ray's length)
        std::uint32_t record;
    };
    bool active = false;
    double total = 0; // sum of luma(Le) omega
    std::vector<Entry> entries;
    std::vector<double> cdf; // normalised, last entry 1
    // The facing emitters' light, unoccluded: the T-vector exactly (Y = total, v the sum of
    // luma(Le) times each triangle's direction integral), SH L0 and L1 exactly, L2 by Gauss-Legendre
    // quadrature on each triangle's equal-area map (tested against brute force to 0.2%).
    TVectord unoccluded_t{};
    SHL2RGB<double> unoccluded_sh{};
    // The same per light group, where the caller sized these (one entry per group; else empty).
    std::vector<TVectord> group_unoccluded_t;
    std::vector<SHL2RGB<double>> group_unoccluded_sh;
};
// One probe sample's draw from a ProbeEmitters table: (u, v) uniform in the unit square, u picking
// the triangle and its sub-triangle (Arvo's u1, rescaled within the triangle's share), v the point
// on the arc. The probe estimators pass a batch's samples as points of one shifted Fibonacci
// lattice, so a probe's emitter directions are stratified over its batch.
struct EmitterDraw {
    const ProbeEmitters* table = nullptr;
    double u = 0, v = 0;
};

// sample_emitter() for many points at once, in structure-of-arrays form: the same operations, in
// loops the compiler runs in SIMD lanes (IEEE arithmetic gives each lane the scalar bits). Fill
// p and the three variates sample_emitter() draws (u, u1, u2, in its order) for `size` points,
// then call Integrator::sample_emitters.
struct EmitterSampleBatch {
    std::size_t size = 0;
    std::vector<float> px, py, pz, u, u1, u2; // in
    std::vector<float> wx, wy, wz, dist, pdf; // out, where ok: direction, distance, density
    std::vector<float> Lx, Ly, Lz;            // out: the emitter's radiance
    std::vector<std::int32_t> ok;             // out: sample_emitter()'s result (1 or 0)
    std::vector<std::uint8_t> group;          // out: the emitter's light group
    // The chosen emitters' data, gathered for the lanes.
    std::vector<float> qx, qy, qz, nx, ny, nz, select_pdf, two_sided;
    void resize(std::size_t n);
};

// sample_probe_emitter() for many draws at once: the table lookups and libm's sine and cosine one
// at a time, the rest of Arvo's map in SIMD lanes, and SphericalTriangleSampler itself for the rare
// lane the fast path leaves (a length near the float limits, a degenerate arc), so that each sample
// has sample_probe_emitter()'s bits. Fill `draws` (tables kept alive), then call
// Integrator::sample_probe_emitters.
struct ProbeEmitterBatch {
    std::vector<EmitterDraw> draws;                   // in
    std::vector<Vec3f> wi, Le;                        // out, where ok
    std::vector<float> dist, pdf;                     // out, where ok
    std::vector<std::uint8_t> ok, group;              // out
    std::vector<const ProbeEmitters::Entry*> entries; // the drawn triangles (null: an empty table)
    std::vector<double> u1, u2, s, t, ax, ay, az, bx, by, bz, cx, cy, cz, cos_alpha, sin_alpha, cos_c, dx, dy, dz;
    std::vector<double> fast; // 1 where the lanes' direction is Arvo's map's
    void resize(std::size_t n);
};

// Diffuse albedo at a hit: the material's colour times its texture at the interpolated UV.
Vec3f surface_albedo(const Scene& scene, const Hit& h);

// A path that escaped to an environment map, its lookup left for later (Integrator::radiance's
// `escape`): the texel's cache miss then overlaps the caller's next ray query.
struct EscapeLookup {
    bool pending = false;
    bool first_segment = false; // the probe ray itself escaped: reported through FirstHit
    bool mis = false;           // weight against environment sampling (after a diffuse bounce)
    Vec3f beta{};               // path throughput
    float bsdf_pdf = 0;
    std::uint32_t pixel = 0;
};

class Integrator {
  public:
    Integrator(const Scene& scene, const Tracer& tracer, std::uint32_t bounces);

    // Radiance arriving at o from direction d (the ray o + t d, t > tnear), excluding the analytic
    // lights (delta lights are added exactly by the caller through direct_lights).
    // first_env: the first vertex's environment sample, drawn (pick_environment_nee) and resolved
    // by the caller ahead of time so its lookups overlap earlier work; otherwise drawn here.
    // escape: when given and the path escapes to an environment map, the map lookup is left in it
    // (pending) and finish_escape() adds it later; its result is then the same.
    // group_L: when given, Scene::light_groups' size entries (zeroed by the caller), each
    // contribution to the result is also added to its light group's entry; they sum to the
    // result within float rounding (the result's own sum is unchanged).
    Vec3f radiance(const Vec3f& o, const Vec3f& d, Rng& rng, float tnear = 0.0f, FirstHit* first = nullptr,
                   const EnvironmentLight::Pick* first_env = nullptr, EscapeLookup* escape = nullptr, Vec3f* group_L = nullptr) const;
    // The radiance a pending escape adds to the path (0 when it is the first segment's, which goes
    // to first->emitted and first->light_pdf as radiance() would have put it).
    Vec3f finish_escape(const EscapeLookup& e, FirstHit* first) const;

    // The analytic lights' unoccluded contributions at point p (free space or spawned off a
    // surface). Appends to out; sun discs take one random direction each.
    void direct_lights(const Vec3f& p, Rng& rng, std::vector<DirectLight>& out) const;

    // One environment sample (maps and sky only) and one emissive-triangle sample from p, each only
    // if present and unoccluded. Appends to out.
    void light_samples(const Vec3f& p, Rng& rng, std::vector<LightSample>& out) const;
    // The same with the environment sample's random numbers drawn earlier by pick_environment()
    // and resolved (EnvironmentLight::resolve), so its table lookups overlapped other work.
    void pick_environment(Rng& rng, EnvironmentLight::Pick& p) const;
    // The environment sample radiance() takes at a path vertex (any non-black environment).
    void pick_environment_nee(Rng& rng, EnvironmentLight::Pick& p) const;
    // Its random numbers only, at the same place in rng's stream: the table lookups are left to
    // EnvironmentLight::pick(p), for a caller that makes them only where the vertex is shaded.
    void draw_environment_nee(Rng& rng, EnvironmentLight::Pick& p) const;
    // With an emitter draw from an active table built for p, the emitter sample is that draw's
    // (LightSample::mis false) and takes nothing from rng.
    void light_samples(const Vec3f& p, const EnvironmentLight::Pick& env_pick, Rng& rng, std::vector<LightSample>& out,
                       const EmitterDraw* emitter = nullptr) const;

    const EnvironmentLight& environment() const { return env_; }
    std::uint32_t bounces() const { return bounces_; }
    const Scene& scene() const { return scene_; }
    const Tracer& tracer() const { return tracer_; }

    // The pieces radiance() is made of, shared with the wavefront integrator (trace/wavefront.hpp),
    // which runs the same arithmetic with the ray queries of many paths batched.
    // A delta light seen from p before its shadow ray: false when it cannot reach p (outside a
    // spot's cone, p at a point light); otherwise dl and the shadow ray's far end tfar. Draws a sun
    // disc's direction from rng.
    bool direct_light_query(const Light& l, const Vec3f& p, Rng& rng, DirectLight& dl, float& tfar) const;
    // One emissive-triangle sample from p (three random numbers, always drawn): direction, distance,
    // emitted radiance and solid-angle density; false when there is none or it faces away.
    bool sample_emitter(const Vec3f& p, Rng& rng, Vec3f& wi, float& dist, Vec3f& Le, float& pdf, std::uint8_t* group = nullptr) const;
    // sample_emitter() for every point of b (b.ok all 0 without emitters, when sample_emitter()
    // draws nothing).
    void sample_emitters(EmitterSampleBatch& b) const;
    bool has_emitters() const { return !emitter_records_.empty(); }
    // The emitters facing p, for sample_probe_emitter; out.active is false (and out empty) when the
    // scene has none or more than ProbeEmitters::kLimit.
    void probe_emitters(const Vec3f& p, ProbeEmitters& out) const;
    // One direction uniform in the solid angle of an emitter of draw.table (built for the probe):
    // direction, distance to the triangle, radiance, density.
    bool sample_probe_emitter(const EmitterDraw& draw, Vec3f& wi, float& dist, Vec3f& Le, float& pdf, std::uint8_t* group = nullptr) const;
    // sample_probe_emitter() for every draw of b.
    void sample_probe_emitters(ProbeEmitterBatch& b) const;
    // The light group of emitter record `record` (ProbeEmitters::Entry::record) and of the environment.
    std::uint8_t emitter_group(std::uint32_t record) const { return emitter_records_[record].group; }
    std::uint8_t environment_group() const { return scene_.env.group_index; }
    // The light group of an emissive triangle.
    std::uint8_t triangle_group(std::uint32_t prim) const { return scene_.materials[scene_.tri_material[prim]].group_index; }
    // Emitter selection density over area for triangle prim (0 for non-emitters).
    float emitter_pdf_over_area(std::uint32_t prim) const { return select_pdf_over_area_[prim]; }
    // What an escaped path adds, given the environment's radiance and density in its direction
    // (shared by the immediate lookup and finish_escape()).
    Vec3f escaped(const EscapeLookup& e, const Vec3f& Le, float env_pdf, FirstHit* first) const;

  private:
    struct EmitterRecord;
    // sample_emitter()'s emitter for variate u and its point q on the triangle from (u1, u2).
    const EmitterRecord& emitter_point(float u, float u1, float u2, Vec3f& q) const;
    // The end of sample_probe_emitter() from the direction d drawn in triangle t of table.
    bool probe_emitter_sample(const ProbeEmitters& table, const ProbeEmitters::Entry& t, const Vec3d& d, Vec3f& wi, float& dist, Vec3f& Le,
                              float& pdf, std::uint8_t* group) const;
    template <class F> void for_each_direct_light(const Vec3f& p, Rng& rng, F&& f) const;
    void draw_environment(Rng& rng, EnvironmentLight::Pick& p) const {
        const float u1 = rng.next_float(), u2 = rng.next_float(), u3 = rng.next_float(), u4 = rng.next_float();
        env_.pick(u1, u2, u3, u4, p);
    }

    const Scene& scene_;
    const Tracer& tracer_;
    EnvironmentLight env_;
    std::uint32_t bounces_;
    // Emissive triangles chosen in proportion to area * luma(emission).
    std::vector<float> emitter_cdf_;
    // What sampling an emitter needs, precomputed (a unit normal costs a square root and a division).
    struct EmitterRecord {
        Vec3f a, e1, e2, n; // vertex 0, edges to vertices 1 and 2, unit normal
        Vec3f Le;
        float select_pdf_over_area;
        bool two_sided;
        std::uint8_t group;
    };
    std::vector<EmitterRecord> emitter_records_;
    std::vector<float> select_pdf_over_area_; // per triangle; 0 for non-emitters
};

inline void Integrator::pick_environment(Rng& rng, EnvironmentLight::Pick& p) const {
    if (env_.importance_sampled()) draw_environment(rng, p);
}

inline void Integrator::pick_environment_nee(Rng& rng, EnvironmentLight::Pick& p) const {
    if (!env_.black()) draw_environment(rng, p);
}

inline void Integrator::draw_environment_nee(Rng& rng, EnvironmentLight::Pick& p) const {
    if (env_.black()) return;
    p.u1 = rng.next_float(), p.u2 = rng.next_float(), p.u3 = rng.next_float(), p.u4 = rng.next_float();
}

// A scene's BVH and light tables with the transport settings, built once and shared by every
// query of a command (compare's reference points, render's reference pixels).
struct TraceContext {
    TraceContext(const Scene& scene, std::uint32_t bounces) : tracer(scene), integrator(scene, tracer, bounces) {}
    Tracer tracer; // declared first: the integrator refers to it
    Integrator integrator;
};

} // namespace tprobe
