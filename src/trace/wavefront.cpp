#include "trace/wavefront.hpp"

#include "trace/bsdf.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <utility>

namespace tprobe {

namespace {
float max3(const Vec3f& v) {
    return std::max(v.x, std::max(v.y, v.z));
}
constexpr float kInf = std::numeric_limits<float>::infinity();

// The lane loops of ProbeWavefront::shade_diffuse, with restrict parameters so that the compiler
// knows the arrays apart and vectorizes.

// A diffuse vertex's light sample (emitter or environment) through its cosine lobe, weighted
// against the lobe: the contribution v (radiance()'s beta * f * Le * c * MIS / pdf) and whether
// it counts (lit: the sample's own ok, and the lobe reaches it).
void lit_lanes(std::size_t count, const float* __restrict nx, const float* __restrict ny, const float* __restrict nz,
               const float* __restrict wx, const float* __restrict wy, const float* __restrict wz, const float* __restrict pdf,
               const float* __restrict Lx, const float* __restrict Ly, const float* __restrict Lz, const float* __restrict bx,
               const float* __restrict by, const float* __restrict bz, const float* __restrict fx, const float* __restrict fy,
               const float* __restrict fz, const std::int32_t* __restrict ok, float* __restrict vx, float* __restrict vy,
               float* __restrict vz, std::int32_t* __restrict lit) {
    for (std::size_t k = 0; k < count; ++k) {
        const float c = nx[k] * wx[k] + ny[k] * wy[k] + nz[k] * wz[k];
        const float a2 = pdf[k] * pdf[k], bp = c * float(1.0 / kPi), b2 = bp * bp;
        const float mis = a2 + b2 > 0 ? a2 / (a2 + b2) : 0.0f; // power_heuristic(pdf, bp)
        const float w = c * mis / pdf[k];
        vx[k] = bx[k] * fx[k] * Lx[k] * w, vy[k] = by[k] * fy[k] * Ly[k] * w, vz[k] = bz[k] * fz[k] * Lz[k] * w;
        lit[k] = ok[k] & (c > 0);
    }
}

// A diffuse vertex's cosine bounce from variates (b1, b2): direction d and its density.
void bounce_lanes(std::size_t count, const float* __restrict nx, const float* __restrict ny, const float* __restrict nz,
                  const float* __restrict b1, const float* __restrict b2, float* __restrict dx, float* __restrict dy, float* __restrict dz,
                  float* __restrict pdf) {
    for (std::size_t k = 0; k < count; ++k) {
        const Vec3f n{nx[k], ny[k], nz[k]};
        const Vec3f d = to_world(cosine_hemisphere(b1[k], b2[k]), n);
        dx[k] = d.x, dy[k] = d.y, dz[k] = d.z;
        pdf[k] = std::max(dot(n, d), 0.0f) * float(1.0 / kPi);
    }
}
} // namespace

ProbeWavefront::ProbeWavefront(const Integrator& integ, bool groups)
    : integ_(integ), scene_(integ.scene()), tracer_(integ.tracer()), env_(integ.environment()),
      lights_per_path_(std::uint32_t(integ.scene().lights.size())),
      groups_(groups ? std::max<std::uint32_t>(1, std::uint32_t(integ.scene().light_groups.size())) : 0), queues_(lights_per_path_ + 3) {}

void ProbeWavefront::clear() {
    pos_.clear(), o_.clear(), d_.clear(), beta_.clear(), L_.clear(), prev_p_.clear();
    prev_pdf_.clear(), after_diffuse_.clear(), pick_sel_.clear();
    rng_.clear(), emitter_draw_.clear(), probe_pick_.clear(), vertex_pick_[0].clear(), vertex_pick_[1].clear();
    escape_.clear(), first_.clear(), results_.clear(), direct_.clear(), group_L_.clear();
}

std::uint32_t ProbeWavefront::add(const Vec3f& pos, const Vec3f& d, const Rng& rng, const EnvironmentLight::Pick& env_pick,
                                  const EnvironmentLight::Pick& vertex_pick, const EmitterDraw& emitter) {
    const auto slot = std::uint32_t(pos_.size());
    pos_.push_back(pos), o_.push_back(pos), d_.push_back(d), beta_.push_back({1, 1, 1}), L_.push_back({}), prev_p_.push_back(pos);
    prev_pdf_.push_back(0), after_diffuse_.push_back(0), pick_sel_.push_back(0);
    rng_.push_back(rng), emitter_draw_.push_back(emitter), probe_pick_.push_back(env_pick), vertex_pick_[0].push_back(vertex_pick),
        vertex_pick_[1].emplace_back();
    escape_.emplace_back(), first_.emplace_back(), results_.emplace_back();
    direct_.resize(direct_.size() + lights_per_path_);
    group_L_.resize(group_L_.size() + groups_);
    return slot;
}

void ProbeWavefront::queue_shadow(std::uint32_t queue, const Vec3f& o, const Vec3f& d, float tfar, const Shadow& s) {
    queues_[queue].queries.push_back({o, d, 0.0f, tfar});
    queues_[queue].shadows.push_back(s);
}

void ProbeWavefront::run() {
    const std::uint32_t n = size();
    // The probe-level environment picks the scalar estimator resolves before a sample's path: one
    // sweep, so each pick's texel prefetch has the other paths' work to hide behind.
    for (std::uint32_t i = 0; i < n; ++i)
        env_.resolve(probe_pick_[i]);
    live_.resize(n);
    for (std::uint32_t i = 0; i < n; ++i)
        live_[i] = i;
    const bool env_nee = !env_.black();
    const std::uint32_t bounces = integ_.bounces();
    for (std::uint32_t depth = 1; !live_.empty(); ++depth) {
        // Sweep 1: the next vertex's environment sample is drawn one vertex ahead (as in
        // radiance(), so each stream is consumed in its order), then every live path's next
        // segment goes to Embree at once.
        queries_.resize(live_.size());
        for (std::size_t j = 0; j < live_.size(); ++j) {
            const std::uint32_t i = live_[j];
            if (env_nee) integ_.draw_environment_nee(rng_[i], vertex_pick_[pick_sel_[i] ^ 1][i]);
            queries_[j] = {o_[i], d_[i], 0.0f, kInf};
        }
        hits_.resize(live_.size());
        tracer_.intersect_many(queries_.data(), queries_.size(), hits_.data());
        // A vertex's environment sample is looked up only where the path found a vertex to shade
        // (most probe rays of an open scene escape): its tables, then what shading reads of each
        // hit triangle, each fetched for all hits before any is used.
        const bool shading = depth <= bounces;
        if (env_nee && shading)
            for (std::size_t j = 0; j < live_.size(); ++j)
                if (hits_[j].hit) env_.pick(vertex_pick_[pick_sel_[live_[j]]][live_[j]]);
        for (const Hit& h : hits_)
            if (h.hit) tracer_.prefetch_triangle(h.prim);
        for (const Hit& h : hits_)
            if (h.hit) tracer_.prefetch_vertices(h.prim);
        if (env_nee && shading)
            for (std::size_t j = 0; j < live_.size(); ++j)
                if (hits_[j].hit) env_.resolve(vertex_pick_[pick_sel_[live_[j]]][live_[j]]);
        // Sweep 2 and 3.
        shade(depth);
        resolve_shadows();
        finish_paths();
        std::swap(live_, next_live_);
    }
}

void ProbeWavefront::end_path(std::uint32_t i) {
    queue_probe_samples(i);
    ending_.push_back(i);
}

// Integrator::light_samples() and direct_lights() at the probe, after the path's own draws.
void ProbeWavefront::queue_probe_samples(std::uint32_t i) {
    const Vec3f& pos = pos_[i];
    Rng& rng = rng_[i];
    if (env_.importance_sampled()) {
        float pdf = 0;
        Vec3f Le;
        const Vec3f wi = env_.sample(probe_pick_[i], pdf, Le);
        if (pdf > 0 && max3(Le) > 0)
            queue_shadow(probe_queue(), pos, wi, kInf, {i, ShadowKind::probe_light, Le, wi, pdf, true, integ_.environment_group()});
    }
    {
        Vec3f wi, Le;
        float dist = 0, pdf = 0;
        std::uint8_t group = 0;
        const EmitterDraw& draw = emitter_draw_[i];
        if (draw.table && draw.table->active) { // sampled with the other ending paths' (queue_probe_emitter_samples)
            probe_emitters_.draws.push_back(draw);
            probe_emitter_paths_.push_back(i);
        } else if (integ_.sample_emitter(pos, rng, wi, dist, Le, pdf, &group))
            queue_shadow(probe_queue(), pos, wi, dist * (1 - 1e-4f), {i, ShadowKind::probe_light, Le, wi, pdf, true, group});
    }
    for (const Light& l : scene_.lights) {
        DirectLight dl;
        float tfar = 0;
        if (integ_.direct_light_query(l, pos, rng, dl, tfar))
            queue_shadow(probe_queue(), pos, dl.dir, tfar, {i, ShadowKind::probe_direct, dl.E, dl.dir, 0.0f, true, dl.group});
    }
}

// One vertex of every live path: Integrator::radiance()'s loop body after its ray query, with the
// shadow rays queued instead of traced.
void ProbeWavefront::shade(std::uint32_t depth) {
    next_live_.clear();
    ending_.clear();
    diffuse_.start(live_.size());
    for (ShadowQueue& q : queues_)
        q.queries.clear(), q.shadows.clear();
    const std::uint32_t bounces = integ_.bounces();
    const bool env_nee = !env_.black();
    for (std::size_t j = 0; j < live_.size(); ++j) {
        const std::uint32_t i = live_[j];
        const Hit& h = hits_[j];
        const Vec3f d = d_[i];
        FirstHit& first = first_[i];
        Vec3f& L = L_[i];
        Vec3f* group_L = groups_ ? &group_L_[std::size_t(i) * groups_] : nullptr;
        auto add = [&](std::uint8_t group, const Vec3f& c) { // as Integrator::radiance's
            L += c;
            if (group_L) group_L[group] += c;
        };
        Vec3f& beta = beta_[i];
        Rng& rng = rng_[i];
        if (depth == 1) {
            first.hit = h.hit;
            first.t = h.t;
            first.backface = h.hit && !h.front;
            first.emitted = {};
            first.light_pdf = 0;
            first.emitter = false;
        }
        if (!h.hit) {
            EscapeLookup e;
            e.first_segment = depth == 1;
            e.mis = after_diffuse_[i] != 0;
            e.beta = beta;
            e.bsdf_pdf = prev_pdf_[i];
            if (env_.is_map()) { // the texel is read in finish_paths(), its prefetch issued now
                e.pending = true;
                e.pixel = env_.locate(d);
                escape_[i] = e;
            } else {
                float env_pdf = 0;
                const Vec3f Le = env_.eval(d, env_pdf);
                add(integ_.environment_group(), integ_.escaped(e, Le, env_pdf, &first));
            }
            end_path(i);
            continue;
        }
        const Material& m = scene_.materials[scene_.tri_material[h.prim]];
        if (!h.front && !m.two_sided) { // the back of a one-sided surface is black
            end_path(i);
            continue;
        }
        const Vec3f n = h.front ? h.ng : -h.ng;
        const Vec3f p = tracer_.hit_point(h);
        const bool after_diffuse = after_diffuse_[i] != 0;
        if (max3(m.emission) > 0) {
            if (depth == 1) {
                const float cl = std::fabs(dot(h.ng, d));
                first.emitted = m.emission;
                first.light_pdf = cl > 0 ? integ_.emitter_pdf_over_area(h.prim) * h.t * h.t / cl : 0.0f;
                first.emitter = true;
                first.group = m.group_index;
            } else if (!after_diffuse)
                add(m.group_index, beta * m.emission);
            else {
                const Vec3f to = p - prev_p_[i];
                const float cl = std::fabs(dot(h.ng, d));
                const float light_pdf = cl > 0 ? integ_.emitter_pdf_over_area(h.prim) * dot(to, to) / cl : 0.0f;
                add(m.group_index, beta * m.emission * power_heuristic(prev_pdf_[i], light_pdf));
            }
        }
        if (depth > bounces) {
            end_path(i);
            continue;
        }
        const Vec3f albedo = surface_albedo(scene_, h);
        std::optional<GlossyBsdf> glossy; // as radiance(): a glossy material shades through its BSDF
        if (m.specular) {
            glossy.emplace(m, albedo, n, -d);
            if (glossy->black()) {
                end_path(i);
                continue;
            }
        } else if (!(max3(albedo) > 0)) {
            end_path(i);
            continue;
        }
        const Vec3f f = albedo * float(1.0 / kPi);
        const Vec3f sp = tracer_.spawn(p, n, h.prim);
        // Next-event estimation, queued: analytic lights first (in stream order: a sun disc draws
        // its direction), then, for a diffuse vertex, the rest in lanes (shade_diffuse).
        for (std::uint32_t li = 0; li < lights_per_path_; ++li) {
            DirectLight dl;
            float tfar = 0;
            if (!integ_.direct_light_query(scene_.lights[li], sp, rng, dl, tfar)) continue;
            Vec3f value{};
            bool reaches = false;
            if (glossy) {
                float bsdf_pdf = 0;
                value = beta * glossy->eval(dl.dir, bsdf_pdf) * dl.E;
                reaches = bsdf_pdf > 0;
            } else {
                const float c = dot(n, dl.dir);
                reaches = c > 0;
                if (reaches) value = beta * f * dl.E * c;
            }
            if (reaches)
                queue_shadow(li, sp, dl.dir, tfar, {i, ShadowKind::vertex, value, {}, 0.0f, true, dl.group});
            else
                queue_shadow(li, sp, dl.dir, tfar,
                             {i, ShadowKind::vertex_unused, {}, {}, 0.0f, true, dl.group}); // traced all the same, as radiance() does
        }
        if (!glossy) {
            diffuse_.add(i, sp, n, beta, f, albedo);
            continue;
        }
        // A glossy vertex: the light samples through the BSDF with their MIS weight against it.
        auto lit = [&](const Vec3f& wi, const Vec3f& Le, float pdf, Vec3f& value) {
            float bsdf_pdf = 0;
            const Vec3f fc = glossy->eval(wi, bsdf_pdf);
            if (!(bsdf_pdf > 0)) return false;
            value = beta * fc * Le * (power_heuristic(pdf, bsdf_pdf) / pdf);
            return true;
        };
        {
            Vec3f wi, Le, value;
            float dist = 0, pdf = 0;
            std::uint8_t group = 0;
            if (integ_.sample_emitter(sp, rng, wi, dist, Le, pdf, &group) && lit(wi, Le, pdf, value))
                queue_shadow(emitter_queue(), sp, wi, dist * (1 - 1e-4f), {i, ShadowKind::vertex, value, {}, 0.0f, true, group});
        }
        if (env_nee) {
            float pdf = 0;
            Vec3f Le, value;
            const Vec3f wi = env_.sample(vertex_pick_[pick_sel_[i]][i], pdf, Le);
            if (pdf > 0 && max3(Le) > 0 && lit(wi, Le, pdf, value))
                queue_shadow(environment_queue(), sp, wi, kInf, {i, ShadowKind::vertex, value, {}, 0.0f, true, integ_.environment_group()});
        }
        // The BSDF's bounce and Russian roulette, as radiance().
        const float b1 = rng.next_float(), b2 = rng.next_float(), b3 = rng.next_float();
        Vec3f weight, nd;
        if (!glossy->sample(b1, b2, b3, nd, weight, prev_pdf_[i])) {
            end_path(i);
            continue;
        }
        beta = beta * weight;
        continue_path(i, depth, nd, sp);
    }
    shade_diffuse(depth);
    queue_probe_emitter_samples();
}

// The probe-level emitter samples of the paths that ended at this depth, after their environment
// samples in the probe queue as in Integrator::light_samples (no random numbers: their draws are
// the probe's lattice points).
void ProbeWavefront::queue_probe_emitter_samples() {
    ProbeEmitterBatch& b = probe_emitters_;
    if (b.draws.empty()) return;
    integ_.sample_probe_emitters(b);
    for (std::size_t k = 0; k < b.draws.size(); ++k) {
        const std::uint32_t i = probe_emitter_paths_[k];
        if (b.ok[k])
            queue_shadow(probe_queue(), pos_[i], b.wi[k], b.dist[k] * (1 - 1e-4f),
                         {i, ShadowKind::probe_light, b.Le[k], b.wi[k], b.pdf[k], false, b.group[k]});
    }
    b.draws.clear();
    probe_emitter_paths_.clear();
}

// The diffuse vertices of shade(): emitter sample, environment sample, cosine bounce and Russian
// roulette, as radiance() takes them, with the arithmetic of the light samples, their weights and
// the bounces in structure-of-arrays loops (SIMD lanes). Each path's random numbers are drawn first, in its
// stream's order (none depends on a result here), so every path has radiance()'s bits.
void ProbeWavefront::shade_diffuse(std::uint32_t depth) {
    DiffuseVertices& dv = diffuse_;
    const std::size_t m = dv.count;
    if (m == 0) return;
    const bool emitters = integ_.has_emitters(), env_nee = !env_.black();
    EmitterSampleBatch& eb = emitter_batch_;
    eb.resize(m);
    dv.b1.resize(m), dv.b2.resize(m);
    for (std::size_t k = 0; k < m; ++k) {
        Rng& rng = rng_[dv.path[k]];
        if (emitters) eb.u[k] = rng.next_float(), eb.u1[k] = rng.next_float(), eb.u2[k] = rng.next_float();
        dv.b1[k] = rng.next_float(), dv.b2[k] = rng.next_float();
        eb.px[k] = dv.sp[k].x, eb.py[k] = dv.sp[k].y, eb.pz[k] = dv.sp[k].z;
    }
    // The emitter samples through the cosine lobe, weighted against it (radiance()'s lit()).
    if (emitters) {
        integ_.sample_emitters(eb);
        dv.vx.resize(m), dv.vy.resize(m), dv.vz.resize(m), dv.lit.resize(m);
        lit_lanes(m, dv.nx.data(), dv.ny.data(), dv.nz.data(), eb.wx.data(), eb.wy.data(), eb.wz.data(), eb.pdf.data(), eb.Lx.data(),
                  eb.Ly.data(), eb.Lz.data(), dv.bx.data(), dv.by.data(), dv.bz.data(), dv.fx.data(), dv.fy.data(), dv.fz.data(),
                  eb.ok.data(), dv.vx.data(), dv.vy.data(), dv.vz.data(), dv.lit.data());
    }
    // The environment samples, through the lobe with the same weight.
    if (env_nee) {
        EnvironmentLight::SampleBatch& es = env_samples_;
        es.picks.resize(m);
        for (std::size_t k = 0; k < m; ++k)
            es.picks[k] = &vertex_pick_[pick_sel_[dv.path[k]]][dv.path[k]];
        env_.sample_many(es);
        dv.env_ok.resize(m), dv.ex.resize(m), dv.ey.resize(m), dv.ez.resize(m), dv.env_lit.resize(m);
        for (std::size_t k = 0; k < m; ++k)
            dv.env_ok[k] = es.pdf[k] > 0 && max3(Vec3f{es.Lx[k], es.Ly[k], es.Lz[k]}) > 0;
        lit_lanes(m, dv.nx.data(), dv.ny.data(), dv.nz.data(), es.wx.data(), es.wy.data(), es.wz.data(), es.pdf.data(), es.Lx.data(),
                  es.Ly.data(), es.Lz.data(), dv.bx.data(), dv.by.data(), dv.bz.data(), dv.fx.data(), dv.fy.data(), dv.fz.data(),
                  dv.env_ok.data(), dv.ex.data(), dv.ey.data(), dv.ez.data(), dv.env_lit.data());
    }
    for (std::size_t k = 0; k < m; ++k) {
        const std::uint32_t i = dv.path[k];
        const Vec3f& sp = dv.sp[k];
        if (emitters && dv.lit[k])
            queue_shadow(emitter_queue(), sp, {eb.wx[k], eb.wy[k], eb.wz[k]}, eb.dist[k] * (1 - 1e-4f),
                         {i, ShadowKind::vertex, {dv.vx[k], dv.vy[k], dv.vz[k]}, {}, 0.0f, true, eb.group[k]});
        if (env_nee && dv.env_lit[k]) {
            const EnvironmentLight::SampleBatch& es = env_samples_;
            queue_shadow(environment_queue(), sp, {es.wx[k], es.wy[k], es.wz[k]}, kInf,
                         {i, ShadowKind::vertex, {dv.ex[k], dv.ey[k], dv.ez[k]}, {}, 0.0f, true, integ_.environment_group()});
        }
    }
    // The cosine bounces.
    dv.dx.resize(m), dv.dy.resize(m), dv.dz.resize(m), dv.pdf.resize(m);
    bounce_lanes(m, dv.nx.data(), dv.ny.data(), dv.nz.data(), dv.b1.data(), dv.b2.data(), dv.dx.data(), dv.dy.data(), dv.dz.data(),
                 dv.pdf.data());
    for (std::size_t k = 0; k < m; ++k) {
        const std::uint32_t i = dv.path[k];
        prev_pdf_[i] = dv.pdf[k];
        if (!(dv.pdf[k] > 0)) {
            end_path(i);
            continue;
        }
        beta_[i] = Vec3f{dv.bx[k], dv.by[k], dv.bz[k]} * Vec3f{dv.ax[k], dv.ay[k], dv.az[k]};
        continue_path(i, depth, {dv.dx[k], dv.dy[k], dv.dz[k]}, dv.sp[k]);
    }
}

// Russian roulette from the third vertex on, as radiance(); then the path goes on along nd.
void ProbeWavefront::continue_path(std::uint32_t i, std::uint32_t depth, const Vec3f& nd, const Vec3f& sp) {
    Vec3f& beta = beta_[i];
    if (depth >= 3) {
        const float q = std::min(0.95f, max3(beta));
        if (rng_[i].next_float() >= q) {
            end_path(i);
            return;
        }
        beta = beta / q;
    }
    d_[i] = nd;
    after_diffuse_[i] = 1;
    pick_sel_[i] ^= 1;
    prev_p_[i] = sp;
    o_[i] = sp;
    next_live_.push_back(i);
}

void ProbeWavefront::DiffuseVertices::start(std::size_t capacity) {
    count = 0;
    if (path.size() >= capacity) return;
    path.resize(capacity), sp.resize(capacity);
    for (std::vector<float>* v : {&nx, &ny, &nz, &bx, &by, &bz, &fx, &fy, &fz, &ax, &ay, &az})
        v->resize(capacity);
}

void ProbeWavefront::DiffuseVertices::add(std::uint32_t i, const Vec3f& sp_, const Vec3f& n, const Vec3f& beta, const Vec3f& f,
                                          const Vec3f& albedo) {
    const std::size_t k = count++;
    path[k] = i, sp[k] = sp_;
    nx[k] = n.x, ny[k] = n.y, nz[k] = n.z;
    bx[k] = beta.x, by[k] = beta.y, bz[k] = beta.z;
    fx[k] = f.x, fy[k] = f.y, fz[k] = f.z;
    ax[k] = albedo.x, ay[k] = albedo.y, az[k] = albedo.z;
}

void ProbeWavefront::resolve_shadows() {
    for (const ShadowQueue& q : queues_) {
        occluded_.resize(q.queries.size());
        tracer_.occluded_many(q.queries.data(), q.queries.size(), occluded_.data());
        for (std::size_t k = 0; k < q.shadows.size(); ++k) {
            const Shadow& s = q.shadows[k];
            // A blocked solid-angle emitter sample is reported too (LightSample::visible).
            if (occluded_[k] && !(s.kind == ShadowKind::probe_light && !s.mis)) continue;
            switch (s.kind) {
            case ShadowKind::vertex:
                L_[s.path] += s.value;
                if (groups_) group_L_[std::size_t(s.path) * groups_ + s.group] += s.value;
                break;
            case ShadowKind::vertex_unused:
                break;
            case ShadowKind::probe_light: {
                SampleResult& r = results_[s.path];
                r.lights[r.light_count++] = LightSample{s.dir, s.value, s.pdf, s.mis, !occluded_[k], s.group};
                break;
            }
            case ShadowKind::probe_direct:
                direct_[std::size_t(s.path) * lights_per_path_ + results_[s.path].direct_count++] = DirectLight{s.dir, s.value, s.group};
                break;
            }
        }
    }
}

void ProbeWavefront::finish_paths() {
    for (const std::uint32_t i : ending_) {
        Vec3f L = L_[i];
        if (escape_[i].pending) {
            const Vec3f e = integ_.finish_escape(escape_[i], &first_[i]);
            L = L + e;
            if (groups_) group_L_[std::size_t(i) * groups_ + integ_.environment_group()] += e;
        }
        SampleResult& r = results_[i];
        r.L = L;
        r.emitted = first_[i].emitted;
        r.light_pdf = first_[i].light_pdf;
        r.emitter = first_[i].emitter;
        r.emitted_group = first_[i].group;
    }
}

} // namespace tprobe
