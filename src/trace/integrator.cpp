#include "trace/integrator.hpp"

#include "tprobe/core/color.hpp"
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
} // namespace

Integrator::Integrator(const Scene& scene, const Tracer& tracer, std::uint32_t bounces)
    : scene_(scene), tracer_(tracer), env_(scene.env), bounces_(bounces) {
    const size_t nt = scene.triangle_count();
    select_pdf_over_area_.assign(nt, 0.0f);
    double total = 0;
    std::vector<double> power, areas;
    std::vector<std::uint32_t> emitters; // triangle indices
    for (size_t t = 0; t < nt; ++t) {
        const Material& m = scene.materials[scene.tri_material[t]];
        const float le = luma(m.emission);
        if (!(le > 0)) continue;
        const Vec3d a(scene.positions[scene.indices[3 * t]]), b(scene.positions[scene.indices[3 * t + 1]]),
            c(scene.positions[scene.indices[3 * t + 2]]);
        const double area = 0.5 * length(cross(b - a, c - a));
        emitters.push_back(std::uint32_t(t));
        areas.push_back(area);
        power.push_back(area * le);
        total += area * le;
    }
    double acc = 0;
    for (size_t i = 0; i < emitters.size(); ++i) {
        acc += power[i];
        emitter_cdf_.push_back(float(acc / total));
        const std::uint32_t t = emitters[i];
        select_pdf_over_area_[t] = float(power[i] / total / areas[i]);
        const Vec3f &pa = scene.positions[scene.indices[3 * t]], &pb = scene.positions[scene.indices[3 * t + 1]],
                    &pc = scene.positions[scene.indices[3 * t + 2]];
        const Material& m = scene.materials[scene.tri_material[t]];
        emitter_records_.push_back(
            {pa, pb - pa, pc - pa, normalize(cross(pb - pa, pc - pa)), m.emission, select_pdf_over_area_[t], m.two_sided, m.group_index});
    }
    if (!emitter_cdf_.empty()) emitter_cdf_.back() = 1.0f;
}

Vec3f surface_albedo(const Scene& s, const Hit& h) {
    const Material& m = s.materials[s.tri_material[h.prim]];
    if (m.albedo_texture < 0) return m.albedo;
    const std::uint32_t i0 = s.indices[3 * h.prim], i1 = s.indices[3 * h.prim + 1], i2 = s.indices[3 * h.prim + 2];
    const float w0 = 1 - h.u - h.v;
    const float u = s.uvs[2 * i0] * w0 + s.uvs[2 * i1] * h.u + s.uvs[2 * i2] * h.v;
    const float v = s.uvs[2 * i0 + 1] * w0 + s.uvs[2 * i1 + 1] * h.u + s.uvs[2 * i2 + 1] * h.v;
    return m.albedo * s.textures[size_t(m.albedo_texture)].sample_bilinear(u, v);
}

void Integrator::direct_lights(const Vec3f& p, Rng& rng, std::vector<DirectLight>& out) const {
    for_each_direct_light(p, rng, [&](const DirectLight& dl) { out.push_back(dl); });
}

bool Integrator::direct_light_query(const Light& l, const Vec3f& p, Rng& rng, DirectLight& dl, float& tfar) const {
    if (l.type == LightType::directional) {
        Vec3f wi = -l.direction;
        if (l.cos_radius < 1.0f) { // uniform direction in the sun's cone
            const float u1 = rng.next_float(), u2 = rng.next_float();
            const float ct = 1.0f - u1 * (1.0f - l.cos_radius), st = std::sqrt(std::max(0.0f, 1 - ct * ct));
            const float phi = float(2 * kPi) * u2;
            wi = normalize(to_world(Vec3f{st * std::cos(phi), st * std::sin(phi), ct}, wi));
        }
        dl = DirectLight{wi, l.color, l.group_index};
        tfar = std::numeric_limits<float>::infinity();
        return true;
    }
    const Vec3f to = l.position - p;
    const float d2 = dot(to, to);
    if (!(d2 > 0)) return false;
    const float d = std::sqrt(d2);
    const Vec3f wi = to / d;
    float falloff = 1.0f;
    if (l.type == LightType::spot) {
        const float c = dot(-wi, l.direction);
        if (c <= l.cos_outer) return false;
        if (c < l.cos_inner) {
            const float t = (c - l.cos_outer) / (l.cos_inner - l.cos_outer);
            falloff = t * t * (3 - 2 * t);
        }
    }
    dl = DirectLight{wi, l.color * (falloff / d2), l.group_index};
    tfar = d * (1 - 1e-5f);
    return true;
}

template <class F> void Integrator::for_each_direct_light(const Vec3f& p, Rng& rng, F&& f) const {
    for (const Light& l : scene_.lights) {
        DirectLight dl;
        float tfar = 0;
        if (direct_light_query(l, p, rng, dl, tfar) && !tracer_.occluded(p, dl.dir, 0.0f, tfar)) f(dl);
    }
}

const Integrator::EmitterRecord& Integrator::emitter_point(float u, float u1, float u2, Vec3f& q) const {
    const size_t i = std::min(upper_bound_index(emitter_cdf_.data(), emitter_cdf_.size(), u), emitter_records_.size() - 1);
    const EmitterRecord& e = emitter_records_[i];
    const bool fold = u1 + u2 > 1; // a coin flip: selected, not branched to
    const float r1 = fold ? 1 - u1 : u1, r2 = fold ? 1 - u2 : u2;
    q = e.a + e.e1 * r1 + e.e2 * r2;
    return e;
}

bool Integrator::sample_emitter(const Vec3f& p, Rng& rng, Vec3f& wi, float& dist, Vec3f& Le, float& pdf, std::uint8_t* group) const {
    if (emitter_records_.empty()) return false;
    const float u = rng.next_float(), u1 = rng.next_float(), u2 = rng.next_float();
    Vec3f q;
    const EmitterRecord& e = emitter_point(u, u1, u2, q);
    const Vec3f to = q - p;
    const float d2 = dot(to, to);
    if (!(d2 > 0)) return false;
    dist = std::sqrt(d2);
    wi = to * (1.0f / dist);
    float cl = -dot(e.n, wi);
    if (e.two_sided) cl = std::fabs(cl);
    if (!(cl > 0)) return false;
    pdf = e.select_pdf_over_area * d2 / cl;
    Le = e.Le;
    if (group) *group = e.group;
    return pdf > 0;
}

namespace {
// The rest of sample_emitter() from the point q on the chosen triangle (its unit normal n,
// selection density over area, two-sidedness), lane by lane: no early return, the failing cases
// masked in ok. Restrict parameters, so that the compiler knows the arrays apart and vectorizes.
void emitter_sample_lanes(std::size_t count, const float* __restrict px, const float* __restrict py, const float* __restrict pz,
                          const float* __restrict qx, const float* __restrict qy, const float* __restrict qz, const float* __restrict nx,
                          const float* __restrict ny, const float* __restrict nz, const float* __restrict select_pdf,
                          const float* __restrict two_sided, float* __restrict wx, float* __restrict wy, float* __restrict wz,
                          float* __restrict dist, float* __restrict pdf, std::int32_t* __restrict ok) {
    for (std::size_t k = 0; k < count; ++k) {
        const float tx = qx[k] - px[k], ty = qy[k] - py[k], tz = qz[k] - pz[k];
        const float d2 = tx * tx + ty * ty + tz * tz;
        const float d = std::sqrt(d2), inv = 1.0f / d;
        const float x = tx * inv, y = ty * inv, z = tz * inv;
        const float facing = -(nx[k] * x + ny[k] * y + nz[k] * z);
        const float cl = two_sided[k] != 0 ? std::fabs(facing) : facing;
        const float density = select_pdf[k] * d2 / cl;
        wx[k] = x, wy[k] = y, wz[k] = z, dist[k] = d, pdf[k] = density;
        ok[k] = (d2 > 0) & (cl > 0) & (density > 0);
    }
}
} // namespace

void EmitterSampleBatch::resize(std::size_t n) {
    size = n;
    for (std::vector<float>* v :
         {&px, &py, &pz, &u, &u1, &u2, &wx, &wy, &wz, &dist, &pdf, &Lx, &Ly, &Lz, &qx, &qy, &qz, &nx, &ny, &nz, &select_pdf, &two_sided})
        v->resize(n);
    ok.resize(n);
    group.resize(n);
}

void Integrator::sample_emitters(EmitterSampleBatch& b) const {
    const std::size_t n = b.size;
    if (emitter_records_.empty()) {
        std::fill(b.ok.begin(), b.ok.begin() + std::ptrdiff_t(n), 0);
        return;
    }
    // Each point's emitter and its point on the triangle, gathered (table lookups, one at a time).
    for (std::size_t k = 0; k < n; ++k) {
        Vec3f q;
        const EmitterRecord& e = emitter_point(b.u[k], b.u1[k], b.u2[k], q);
        b.qx[k] = q.x, b.qy[k] = q.y, b.qz[k] = q.z;
        b.nx[k] = e.n.x, b.ny[k] = e.n.y, b.nz[k] = e.n.z;
        b.select_pdf[k] = e.select_pdf_over_area;
        b.two_sided[k] = e.two_sided ? 1.0f : 0.0f;
        b.Lx[k] = e.Le.x, b.Ly[k] = e.Le.y, b.Lz[k] = e.Le.z;
        b.group[k] = e.group;
    }
    emitter_sample_lanes(n, b.px.data(), b.py.data(), b.pz.data(), b.qx.data(), b.qy.data(), b.qz.data(), b.nx.data(), b.ny.data(),
                         b.nz.data(), b.select_pdf.data(), b.two_sided.data(), b.wx.data(), b.wy.data(), b.wz.data(), b.dist.data(),
                         b.pdf.data(), b.ok.data());
}

void Integrator::light_samples(const Vec3f& p, Rng& rng, std::vector<LightSample>& out) const {
    EnvironmentLight::Pick pk;
    pick_environment(rng, pk);
    env_.resolve(pk);
    light_samples(p, pk, rng, out);
}

namespace {
// The SH of radiance Le over a spherical triangle: L0 and L1 from its solid angle and direction
// integral w (closed forms), L2 by 4 x 4 Gauss-Legendre on Arvo's equal-area map (smooth in
// (u1, u2), so the rule converges fast), on 2 x 2 sub-squares beyond kSplitSolidAngle.
SHL2RGB<double> triangle_sh(const SphericalTriangleSampler& arvo, const Vec3d& Le, const Vec3d& w) {
    static constexpr double kNode[4] = {0.5 - 0.5 * 0.86113631159405258, 0.5 - 0.5 * 0.33998104358485626, 0.5 + 0.5 * 0.33998104358485626,
                                        0.5 + 0.5 * 0.86113631159405258};
    static constexpr double kWeight[4] = {0.5 * 0.34785484513745386, 0.5 * 0.65214515486254614, 0.5 * 0.65214515486254614,
                                          0.5 * 0.34785484513745386};
    SHL2RGB<double> sh{};
    const int rows = arvo.omega > ProbeEmitters::kSplitSolidAngle ? 2 : 1;
    for (int r = 0; r < rows; ++r)
        for (int k = 0; k < rows; ++k)
            for (int gi = 0; gi < 4; ++gi)
                for (int gj = 0; gj < 4; ++gj) {
                    const double u1 = (r + kNode[gi]) / rows, u2 = (k + kNode[gj]) / rows;
                    sh_project_add(sh, Le, arvo(u1, u2), arvo.omega * kWeight[gi] * kWeight[gj] / double(rows * rows));
                }
    sh.c[0] = Le * (arvo.omega * sh::kY0);
    sh.c[1] = Le * (w.y * sh::kY1);
    sh.c[2] = Le * (w.z * sh::kY1);
    sh.c[3] = Le * (w.x * sh::kY1);
    return sh;
}
} // namespace

void Integrator::probe_emitters(const Vec3f& p, ProbeEmitters& out) const {
    out.active = false;
    out.total = 0;
    out.entries.clear();
    out.cdf.clear();
    out.unoccluded_t = {};
    out.unoccluded_sh = {};
    std::fill(out.group_unoccluded_t.begin(), out.group_unoccluded_t.end(), TVectord{});
    std::fill(out.group_unoccluded_sh.begin(), out.group_unoccluded_sh.end(), SHL2RGB<double>{});
    if (emitter_records_.empty() || emitter_records_.size() > ProbeEmitters::kLimit) return;
    out.active = true;
    const Vec3d o(p);
    for (std::size_t i = 0; i < emitter_records_.size(); ++i) {
        const EmitterRecord& e = emitter_records_[i];
        const Vec3d a = Vec3d(e.a) - o, b = a + Vec3d(e.e1), c = a + Vec3d(e.e2);
        const Vec3d n = normalize(cross(Vec3d(e.e1), Vec3d(e.e2)));
        // One-sided emitters light only the side their normal faces.
        const double side = -dot(n, a);
        if (!(side > 0) && !(e.two_sided && side < 0)) continue;
        const double omega = spherical_triangle_solid_angle(a, b, c);
        const double weight = double(luma(e.Le)) * omega;
        if (!(weight > 0)) continue;
        const ProbeEmitters::Entry entry{SphericalTriangleSampler(normalize(a), normalize(b), normalize(c), omega), a, n, std::uint32_t(i)};
        out.entries.push_back(entry);
        out.total += weight;
        out.cdf.push_back(out.total);
        const Vec3d Le(e.Le), w = spherical_triangle_direction_integral(a, b, c);
        const BasicYCoCg<double> chroma = rgb_to_ycocg(Le * omega);
        TVectord t{};
        t.v = w * double(luma(e.Le)); // luma-weighted, as encode_sample
        t.Y = chroma.Y, t.Co = chroma.Co, t.Cg = chroma.Cg;
        const SHL2RGB<double> sh = triangle_sh(entry.arvo, Le, w);
        out.unoccluded_t.v += t.v;
        out.unoccluded_t.Y += t.Y;
        out.unoccluded_t.Co += t.Co;
        out.unoccluded_t.Cg += t.Cg;
        out.unoccluded_sh += sh;
        if (e.group < out.group_unoccluded_t.size()) {
            accumulate(out.group_unoccluded_t[e.group], t);
            out.group_unoccluded_sh[e.group] += sh;
        }
    }
    for (double& c : out.cdf)
        c /= out.total;
    if (!out.cdf.empty()) out.cdf.back() = 1.0;
}

namespace {
// The pick of a draw's triangle in table and Arvo's u1 within it: u's position in the triangle's
// share of [0, 1) is uniform.
std::size_t pick_probe_emitter(const ProbeEmitters& table, double u, double& u1) {
    const std::size_t i = std::min(upper_bound_index(table.cdf.data(), table.cdf.size(), u), table.entries.size() - 1);
    const double lo = i > 0 ? table.cdf[i - 1] : 0.0, share = table.cdf[i] - lo;
    u1 = share > 0 ? std::min(std::max((u - lo) / share, 0.0), 1.0) : 0.5;
    return i;
}

// SphericalTriangleSampler::operator() after its sine and cosine (s, t), lane by lane, where both
// of its lengths take their plain square root and the arc is not degenerate (fast; elsewhere the
// caller runs the sampler itself).
void arvo_lanes(std::size_t count, const double* __restrict s, const double* __restrict t, const double* __restrict u2,
                const double* __restrict ax, const double* __restrict ay, const double* __restrict az, const double* __restrict bx,
                const double* __restrict by, const double* __restrict bz, const double* __restrict cx, const double* __restrict cy,
                const double* __restrict cz, const double* __restrict cos_alpha, const double* __restrict sin_alpha,
                const double* __restrict cos_c, double* __restrict dx, double* __restrict dy, double* __restrict dz,
                double* __restrict fast) {
    constexpr double kLow = std::numeric_limits<double>::min() / std::numeric_limits<double>::epsilon();
    constexpr double kHigh = std::numeric_limits<double>::max(), kQuarter = std::numeric_limits<double>::max() / 4;
    for (std::size_t k = 0; k < count; ++k) {
        const double u = t[k] - cos_alpha[k], v = s[k] + sin_alpha[k] * cos_c[k];
        const double den = (v * s[k] + u * t[k]) * sin_alpha[k];
        double q = den != 0 ? ((v * t[k] - u * s[k]) * cos_alpha[k] - v) / den : 1.0;
        q = q > 1 ? 1.0 : q < -1 ? -1.0 : q;
        const double r = std::sqrt(1 - q * q);
        const double c1x = ax[k] * q + cx[k] * r, c1y = ay[k] * q + cy[k] * r, c1z = az[k] * q + cz[k] * r;
        const double cos_bc1 = c1x * bx[k] + c1y * by[k] + c1z * bz[k];
        const double z = 1 - u2[k] * (1 - cos_bc1);
        const double cbx = c1x - bx[k] * cos_bc1, cby = c1y - by[k] * cos_bc1, cbz = c1z - bz[k] * cos_bc1;
        const double lcb2 = cbx * cbx + cby * cby + cbz * cbz, lcb = std::sqrt(lcb2);
        const double h = 1 - z * z, w = std::sqrt(h > 0 ? h : 0.0) / lcb;
        const double mx = bx[k] * z + cbx * w, my = by[k] * z + cby * w, mz = bz[k] * z + cbz * w;
        const double l2 = mx * mx + my * my + mz * mz, l = std::sqrt(l2), inv = 1.0 / l;
        dx[k] = mx * inv, dy[k] = my * inv, dz[k] = mz * inv;
        const bool plain = lcb2 >= kLow && lcb2 <= kHigh && lcb > 0 && l2 >= kLow && l2 <= kHigh && l > 0 && l < kQuarter;
        fast[k] = plain ? 1.0 : 0.0;
    }
}
} // namespace

bool Integrator::sample_probe_emitter(const EmitterDraw& draw, Vec3f& wi, float& dist, Vec3f& Le, float& pdf, std::uint8_t* group) const {
    const ProbeEmitters& table = *draw.table;
    if (table.entries.empty()) return false;
    double u1 = 0;
    const ProbeEmitters::Entry& t = table.entries[pick_probe_emitter(table, draw.u, u1)];
    return probe_emitter_sample(table, t, t.arvo(u1, draw.v), wi, dist, Le, pdf, group);
}

bool Integrator::probe_emitter_sample(const ProbeEmitters& table, const ProbeEmitters::Entry& t, const Vec3d& d, Vec3f& wi, float& dist,
                                      Vec3f& Le, float& pdf, std::uint8_t* group) const {
    // The shadow ray ends at the triangle's plane, just short of it.
    const double cn = dot(t.normal, d);
    if (!(std::fabs(cn) > 0)) return false;
    const double dist_d = dot(t.normal, t.p0) / cn;
    if (!(dist_d > 0) || !std::isfinite(dist_d)) return false;
    const EmitterRecord& e = emitter_records_[t.record];
    wi = Vec3f(d);
    dist = float(dist_d);
    Le = e.Le;
    if (group) *group = e.group;
    pdf = float(double(luma(e.Le)) / table.total);
    return pdf > 0 && std::isfinite(pdf);
}

void ProbeEmitterBatch::resize(std::size_t n) {
    draws.resize(n), wi.resize(n), Le.resize(n), dist.resize(n), pdf.resize(n), ok.resize(n), group.resize(n), entries.resize(n);
    for (std::vector<double>* v :
         {&u1, &u2, &s, &t, &ax, &ay, &az, &bx, &by, &bz, &cx, &cy, &cz, &cos_alpha, &sin_alpha, &cos_c, &dx, &dy, &dz})
        v->resize(n);
    fast.resize(n);
}

void Integrator::sample_probe_emitters(ProbeEmitterBatch& b) const {
    const std::size_t n = b.draws.size();
    b.resize(n);
    for (std::size_t k = 0; k < n; ++k) {
        const ProbeEmitters& table = *b.draws[k].table;
        b.entries[k] = nullptr;
        if (table.entries.empty()) { // a lane of zeros, its result not read
            b.s[k] = b.t[k] = b.u2[k] = 0;
            b.ax[k] = b.ay[k] = b.az[k] = b.bx[k] = b.by[k] = b.bz[k] = b.cx[k] = b.cy[k] = b.cz[k] = 0;
            b.cos_alpha[k] = b.sin_alpha[k] = b.cos_c[k] = 0;
            continue;
        }
        const ProbeEmitters::Entry& e = table.entries[pick_probe_emitter(table, b.draws[k].u, b.u1[k])];
        const SphericalTriangleSampler& arvo = e.arvo;
        b.entries[k] = &e;
        const double area = b.u1[k] * arvo.omega;
        b.s[k] = std::sin(area - arvo.alpha), b.t[k] = std::cos(area - arvo.alpha);
        b.u2[k] = b.draws[k].v;
        b.ax[k] = arvo.a.x, b.ay[k] = arvo.a.y, b.az[k] = arvo.a.z;
        b.bx[k] = arvo.b.x, b.by[k] = arvo.b.y, b.bz[k] = arvo.b.z;
        b.cx[k] = arvo.c_perp.x, b.cy[k] = arvo.c_perp.y, b.cz[k] = arvo.c_perp.z;
        b.cos_alpha[k] = arvo.cos_alpha, b.sin_alpha[k] = arvo.sin_alpha, b.cos_c[k] = arvo.cos_c;
    }
    arvo_lanes(n, b.s.data(), b.t.data(), b.u2.data(), b.ax.data(), b.ay.data(), b.az.data(), b.bx.data(), b.by.data(), b.bz.data(),
               b.cx.data(), b.cy.data(), b.cz.data(), b.cos_alpha.data(), b.sin_alpha.data(), b.cos_c.data(), b.dx.data(), b.dy.data(),
               b.dz.data(), b.fast.data());
    for (std::size_t k = 0; k < n; ++k) {
        b.ok[k] = 0;
        if (!b.entries[k]) continue;
        const ProbeEmitters::Entry& e = *b.entries[k];
        const Vec3d d = b.fast[k] != 0 ? Vec3d{b.dx[k], b.dy[k], b.dz[k]} : e.arvo(b.u1[k], b.u2[k]);
        b.ok[k] = probe_emitter_sample(*b.draws[k].table, e, d, b.wi[k], b.dist[k], b.Le[k], b.pdf[k], &b.group[k]);
    }
}

void Integrator::light_samples(const Vec3f& p, const EnvironmentLight::Pick& env_pick, Rng& rng, std::vector<LightSample>& out,
                               const EmitterDraw* emitter) const {
    // A constant environment is left to the caller's own (stratified) directions: sampling it
    // uniformly again would only add noise.
    if (env_.importance_sampled()) {
        float pdf = 0;
        Vec3f Le;
        const Vec3f wi = env_.sample(env_pick, pdf, Le);
        if (pdf > 0 && max3(Le) > 0 && !tracer_.occluded(p, wi)) out.push_back({wi, Le, pdf, true, true, environment_group()});
    }
    Vec3f wi, Le;
    float dist = 0, pdf = 0;
    std::uint8_t group = 0;
    if (emitter && emitter->table && emitter->table->active) {
        if (sample_probe_emitter(*emitter, wi, dist, Le, pdf, &group))
            out.push_back({wi, Le, pdf, false, !tracer_.occluded(p, wi, 0.0f, dist * (1 - 1e-4f)), group});
        return;
    }
    if (sample_emitter(p, rng, wi, dist, Le, pdf, &group) && !tracer_.occluded(p, wi, 0.0f, dist * (1 - 1e-4f)))
        out.push_back({wi, Le, pdf, true, true, group});
}

Vec3f Integrator::escaped(const EscapeLookup& e, const Vec3f& Le, float env_pdf, FirstHit* first) const {
    if (e.first_segment) {
        if (first) {
            first->emitted = Le;
            first->group = environment_group();
            // light_samples() leaves a constant sky to the caller's own directions
            first->light_pdf = env_.importance_sampled() ? env_pdf : 0.0f;
        }
        return {};
    }
    if (!e.mis) return e.beta * Le;
    return max3(Le) > 0 ? e.beta * Le * power_heuristic(e.bsdf_pdf, env_pdf) : Vec3f{};
}

Vec3f Integrator::finish_escape(const EscapeLookup& e, FirstHit* first) const {
    float env_pdf = 0;
    const Vec3f Le = env_.texel(e.pixel, env_pdf);
    return escaped(e, Le, env_pdf, first);
}

Vec3f Integrator::radiance(const Vec3f& o_in, const Vec3f& d_in, Rng& rng, float tnear, FirstHit* first,
                           const EnvironmentLight::Pick* first_env, EscapeLookup* escape, Vec3f* group_L) const {
    Vec3f L{}, beta{1, 1, 1};
    // Each contribution to L, also to its light group's entry.
    auto add = [&](std::uint8_t group, const Vec3f& c) {
        L += c;
        if (group_L) group_L[group] += c;
    };
    Vec3f o = o_in, d = d_in;
    float prev_bsdf_pdf = 0;
    bool after_diffuse = false;
    Vec3f prev_p = o;
    const bool env_nee = !env_.black();
    // Environment samples are drawn one vertex ahead: the sample for vertex k is picked before the
    // ray query that finds vertex k-1 and resolved before the one that finds vertex k, so both of
    // its dependent table lookups are in flight while Embree traverses (EnvironmentLight::pick).
    // Two slots used in turn, swapped by pointer (copying a Pick stalls store forwarding).
    EnvironmentLight::Pick slots[2];
    EnvironmentLight::Pick *env_pick = &slots[0], *env_next = &slots[1];
    bool resolved = false;
    if (env_nee) {
        if (first_env)
            slots[0] = *first_env, resolved = true;
        else
            pick_environment_nee(rng, slots[0]);
    }
    for (std::uint32_t depth = 1;; ++depth) {
        if (env_nee) {
            if (!resolved) env_.resolve(*env_pick);
            resolved = false;
            pick_environment_nee(rng, *env_next);
        }
        const Hit h = tracer_.intersect(o, d, after_diffuse ? 0.0f : tnear);
        if (first && depth == 1) {
            first->hit = h.hit;
            first->t = h.t;
            first->backface = h.hit && !h.front;
            first->emitted = {};
            first->light_pdf = 0;
            first->emitter = false;
        }
        if (!h.hit) {
            EscapeLookup e;
            e.first_segment = first && depth == 1;
            e.mis = after_diffuse;
            e.beta = beta;
            e.bsdf_pdf = prev_bsdf_pdf;
            if (escape && env_.is_map()) { // leave the map lookup to finish_escape()
                e.pending = true;
                e.pixel = env_.locate(d);
                *escape = e;
            } else {
                float env_pdf = 0;
                const Vec3f Le = env_.eval(d, env_pdf);
                add(environment_group(), escaped(e, Le, env_pdf, first));
            }
            break;
        }
        const Material& m = scene_.materials[scene_.tri_material[h.prim]];
        if (!h.front && !m.two_sided) break; // the back of a one-sided surface is black
        const Vec3f n = h.front ? h.ng : -h.ng;
        const Vec3f p = tracer_.hit_point(h);
        if (max3(m.emission) > 0) {
            if (first && depth == 1) {
                const float cl = std::fabs(dot(h.ng, d));
                first->emitted = m.emission;
                first->light_pdf = cl > 0 ? select_pdf_over_area_[h.prim] * h.t * h.t / cl : 0.0f;
                first->emitter = true;
                first->group = m.group_index;
            } else if (!after_diffuse)
                add(m.group_index, beta * m.emission);
            else {
                const Vec3f to = p - prev_p;
                const float cl = std::fabs(dot(h.ng, d));
                const float light_pdf = cl > 0 ? select_pdf_over_area_[h.prim] * dot(to, to) / cl : 0.0f;
                add(m.group_index, beta * m.emission * power_heuristic(prev_bsdf_pdf, light_pdf));
            }
        }
        if (depth > bounces_) break;
        const Vec3f albedo = surface_albedo(scene_, h);
        // A glossy material shades through its BSDF; a Lambertian one keeps the cosine's own,
        // shorter arithmetic (and its random numbers).
        std::optional<GlossyBsdf> glossy;
        if (m.specular) {
            glossy.emplace(m, albedo, n, -d);
            if (glossy->black()) break;
        } else if (!(max3(albedo) > 0)) {
            break;
        }
        const Vec3f f = albedo * float(1.0 / kPi);
        const Vec3f sp = tracer_.spawn(p, n, h.prim);
        // Next-event estimation: analytic lights exactly, one emitter and one environment sample
        // (the environment last, giving its texel the longest to arrive).
        for_each_direct_light(sp, rng, [&](const DirectLight& dl) {
            if (glossy) {
                float bsdf_pdf = 0;
                const Vec3f fc = glossy->eval(dl.dir, bsdf_pdf);
                if (bsdf_pdf > 0) add(dl.group, beta * fc * dl.E);
                return;
            }
            const float c = dot(n, dl.dir);
            if (c > 0) add(dl.group, beta * f * dl.E * c);
        });
        {
            Vec3f wi, Le;
            float dist = 0, pdf = 0;
            std::uint8_t group = 0;
            if (sample_emitter(sp, rng, wi, dist, Le, pdf, &group)) {
                if (glossy) {
                    float bsdf_pdf = 0;
                    const Vec3f fc = glossy->eval(wi, bsdf_pdf);
                    if (bsdf_pdf > 0 && !tracer_.occluded(sp, wi, 0.0f, dist * (1 - 1e-4f)))
                        add(group, beta * fc * Le * (power_heuristic(pdf, bsdf_pdf) / pdf));
                } else {
                    const float c = dot(n, wi);
                    if (c > 0 && !tracer_.occluded(sp, wi, 0.0f, dist * (1 - 1e-4f)))
                        add(group, beta * f * Le * (c * power_heuristic(pdf, c * float(1.0 / kPi)) / pdf));
                }
            }
        }
        if (env_nee) {
            float pdf = 0;
            Vec3f Le;
            const Vec3f wi = env_.sample(*env_pick, pdf, Le);
            if (glossy) {
                float bsdf_pdf = 0;
                const Vec3f fc = glossy->eval(wi, bsdf_pdf);
                if (pdf > 0 && bsdf_pdf > 0 && max3(Le) > 0 && !tracer_.occluded(sp, wi))
                    add(environment_group(), beta * fc * Le * (power_heuristic(pdf, bsdf_pdf) / pdf));
            } else {
                const float c = dot(n, wi);
                if (pdf > 0 && c > 0 && max3(Le) > 0 && !tracer_.occluded(sp, wi))
                    add(environment_group(), beta * f * Le * (c * power_heuristic(pdf, c * float(1.0 / kPi)) / pdf));
            }
        }
        if (glossy) {
            // The BSDF's bounce: the lobe's visible normals or the cosine, weighted f cos / pdf.
            const float b1 = rng.next_float(), b2 = rng.next_float(), b3 = rng.next_float();
            Vec3f weight;
            if (!glossy->sample(b1, b2, b3, d, weight, prev_bsdf_pdf)) break;
            beta = beta * weight;
        } else {
            // Continue with a cosine-weighted bounce: the estimator weight f cos / pdf is the albedo.
            const float b1 = rng.next_float(), b2 = rng.next_float();
            const Vec3f local = cosine_hemisphere(b1, b2);
            d = to_world(local, n); // unit to a few ulps: an orthonormal basis applied to a unit vector
            prev_bsdf_pdf = std::max(dot(n, d), 0.0f) * float(1.0 / kPi);
            if (!(prev_bsdf_pdf > 0)) break;
            beta = beta * albedo;
        }
        if (depth >= 3) {
            const float q = std::min(0.95f, max3(beta));
            if (rng.next_float() >= q) break;
            beta = beta / q;
        }
        after_diffuse = true;
        std::swap(env_pick, env_next);
        prev_p = sp;
        o = sp;
    }
    return L;
}

} // namespace tprobe
