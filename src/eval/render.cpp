#include "tprobe/eval/render.hpp"

#include "tprobe/core/color.hpp"
#include "tprobe/error.hpp"
#include "trace/integrator.hpp"
#include "trace/tracer.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <mutex>

namespace tprobe {

namespace {

struct CameraFrame {
    Vec3f origin, forward, right, up;
    float tan_half;
    float aspect;
};

CameraFrame frame(const Camera& c, int w, int h) {
    CameraFrame f;
    f.origin = Vec3f(c.from);
    f.forward = Vec3f(normalize(c.at - c.from));
    f.right = normalize(cross(f.forward, Vec3f(c.up)));
    f.up = cross(f.right, f.forward);
    f.tan_half = float(std::tan(c.fov_deg * kPi / 360.0));
    f.aspect = float(w) / float(h);
    return f;
}

Vec3f ray_dir(const CameraFrame& f, float px, float py, int w, int h) {
    const float sx = (2 * px / float(w) - 1) * f.tan_half * f.aspect, sy = (1 - 2 * py / float(h)) * f.tan_half;
    return normalize(f.forward + f.right * sx + f.up * sy);
}

// Valid probe centres of a runtime volume (for --probes), from its NanoVDB leaves.
std::vector<Vec3f> probe_centres(const rt::Volume& vol, const unsigned char* grid_bytes) {
    std::vector<Vec3f> out;
    (void)grid_bytes;
    const auto* grid = vol.grid();
    const auto& tree = grid->tree();
    const auto* leaf = tree.getFirstNode<0>();
    for (std::uint32_t n = 0; n < tree.nodeCount(0); ++n, ++leaf)
        for (auto it = leaf->data()->mValueMask.beginOn(); it; ++it) {
            const nanovdb::Coord c = leaf->offsetToGlobalCoord(*it);
            out.push_back(Vec3f{float(c[0]), float(c[1]), float(c[2])} * vol.spacing());
        }
    return out;
}

// A glossy material lit by the volume (trace/bsdf.hpp's BSDF, reconstructed): the Lambertian term
// from the irradiance E, weighted by what its coat leaves for view wo, plus the lobe's outgoing
// radiance from sample_specular with F0 = mix(f0, albedo, metallic).
Vec3f glossy_probe_lit(const rt::Volume& vol, const Material& m, const Vec3f& albedo, const float p[3], const Vec3f& n, const Vec3f& wo,
                       const Vec3f& E, const rt::SampleOptions& o) {
    const float metal = std::clamp(m.metallic, 0.0f, 1.0f);
    const Vec3f f0 = m.f0 * (1 - metal) + albedo * metal;
    const float nn[3] = {n.x, n.y, n.z}, view[3] = {wo.x, wo.y, wo.z}, f0a[3] = {f0.x, f0.y, f0.z};
    float spec[3] = {0, 0, 0};
    vol.sample_specular(p, nn, view, m.roughness, f0a, spec, o);
    const Vec3f diffuse = albedo * (1 - metal) * specular::diffuse_fresnel_weight(n, wo, m.f0);
    return diffuse * E * float(1.0 / kPi) + Vec3f{spec[0], spec[1], spec[2]};
}

} // namespace

static Image blank_image(int w, int h) {
    Image img;
    img.width = w;
    img.height = h;
    img.pixels.assign(size_t(w) * size_t(h), Vec3f{});
    return img;
}

Image render_probe_lit(const Scene& scene, const rt::Volume& vol, const Camera& cam, const RenderOptions& opt) {
    if (!vol.loaded()) throw Error("render: the probe volume is not loaded");
    Tracer tracer(scene);
    const CameraFrame f = frame(cam, opt.width, opt.height);
    std::vector<Vec3f> probes;
    if (opt.draw_probes) probes = probe_centres(vol, nullptr);
    const float r = opt.probe_radius * vol.spacing();
    const EnvironmentLight env(scene.env); // its sampling tables are built once, not per pixel that escapes
    Image img = blank_image(opt.width, opt.height);
    tbb::parallel_for(tbb::blocked_range<int>(0, opt.height), [&](const tbb::blocked_range<int>& rows) {
        for (int y = rows.begin(); y != rows.end(); ++y)
            for (int x = 0; x < opt.width; ++x) {
                const Vec3f d = ray_dir(f, float(x) + 0.5f, float(y) + 0.5f, opt.width, opt.height);
                const Hit h = tracer.intersect(f.origin, d);
                float tmax = h.hit ? h.t : INFINITY;
                Vec3f out{};
                // Probe spheres in front of the surface, shaded by their own T-vector.
                int best = -1;
                Vec3f best_n{};
                for (size_t k = 0; k < probes.size(); ++k) {
                    const Vec3f oc = f.origin - probes[k];
                    const float b = dot(oc, d), c = dot(oc, oc) - r * r, disc = b * b - c;
                    if (disc < 0) continue;
                    const float t = -b - std::sqrt(disc);
                    if (t > 0 && t < tmax) tmax = t, best = int(k), best_n = normalize(f.origin + d * t - probes[k]);
                }
                if (best >= 0) {
                    const float pc[3] = {probes[size_t(best)].x, probes[size_t(best)].y, probes[size_t(best)].z};
                    const float nn[3] = {best_n.x, best_n.y, best_n.z};
                    float e[3];
                    rt::SampleOptions o = opt.lookup;
                    o.normal_bias = 0;
                    o.backface_weight = false;
                    vol.sample(pc, nn, e, o);
                    out = Vec3f{e[0], e[1], e[2]} * float(1.0 / kPi);
                } else if (h.hit) {
                    const Material& m = scene.materials[scene.tri_material[h.prim]];
                    if (!h.front && !m.two_sided) {
                        out = {};
                    } else {
                        const Vec3f n = h.front ? h.ng : -h.ng;
                        const Vec3f p = tracer.hit_point(h);
                        const float pp[3] = {p.x, p.y, p.z}, nn[3] = {n.x, n.y, n.z};
                        float e[3];
                        vol.sample(pp, nn, e, opt.lookup);
                        const Vec3f albedo = surface_albedo(scene, h);
                        if (m.specular)
                            out = m.emission + glossy_probe_lit(vol, m, albedo, pp, n, -d, Vec3f{e[0], e[1], e[2]}, opt.lookup);
                        else
                            out = m.emission + albedo * Vec3f{e[0], e[1], e[2]} * float(1.0 / kPi);
                    }
                } else {
                    out = env.eval(d);
                }
                img.at(x, y) = out;
            }
    });
    return img;
}

Image render_reference(const Scene& scene, const Camera& cam, const RenderOptions& opt, Image* luma_std_error) {
    const TraceContext ctx(scene, opt.bounces + 1); // the camera hit is one more vertex
    const Integrator& integ = ctx.integrator;
    const CameraFrame f = frame(cam, opt.width, opt.height);
    Image img = blank_image(opt.width, opt.height);
    if (luma_std_error) *luma_std_error = blank_image(opt.width, opt.height);
    std::atomic<std::uint64_t> rows_done{0};
    std::mutex progress_lock; // the callback hears one thread at a time; a row that finds it busy skips its report
    tbb::parallel_for(tbb::blocked_range<int>(0, opt.height), [&](const tbb::blocked_range<int>& rows) {
        for (int y = rows.begin(); y != rows.end(); ++y) {
            for (int x = 0; x < opt.width; ++x) {
                Vec3d sum{};
                double l_mean = 0, l_m2 = 0; // Welford over the samples' luma
                const Vec3f d = ray_dir(f, float(x) + 0.5f, float(y) + 0.5f, opt.width, opt.height);
                for (int s = 0; s < opt.reference_spp; ++s) {
                    Rng rng(hash_combine(opt.seed, std::uint64_t(y) * 65536u + std::uint64_t(x)), std::uint64_t(s));
                    Vec3f L = integ.radiance(f.origin, d, rng);
                    if (!isfinite(L)) L = {};
                    sum += Vec3d(L);
                    const double l = luma(L), delta = l - l_mean;
                    l_mean += delta / double(s + 1);
                    l_m2 += delta * (l - l_mean);
                }
                const double n = double(opt.reference_spp);
                img.at(x, y) = Vec3f(sum / n);
                if (luma_std_error) {
                    const float se = n > 1 ? float(std::sqrt(l_m2 / (n - 1) / n)) : INFINITY;
                    luma_std_error->at(x, y) = {se, se, se};
                }
            }
            const std::uint64_t done = ++rows_done;
            if (opt.progress && progress_lock.try_lock()) {
                opt.progress(done, std::uint64_t(opt.height));
                progress_lock.unlock();
            }
        }
    });
    return img;
}

void block_error(const Image& a, const Image& b, int block, ErrorSummary& summary, const Image* b_std_error) {
    if (a.width != b.width || a.height != b.height) throw Error("render: --diff images differ in size");
    if (b_std_error && b_std_error->pixels.size() != b.pixels.size()) throw Error("render: --diff standard errors differ in size");
    if (block < 1) throw Error("render: the error block must be at least 1 pixel, not " + std::to_string(block));
    double mean_b = 0;
    for (const Vec3f& p : b.pixels)
        mean_b += luma(p);
    mean_b /= double(std::max<size_t>(1, b.pixels.size()));
    double sum = 0, noise = 0;
    std::size_t blocks = 0;
    for (int y0 = 0; y0 < b.height; y0 += block)
        for (int x0 = 0; x0 < b.width; x0 += block) {
            double la = 0, lb = 0, var = 0;
            int n = 0;
            for (int y = y0; y < std::min(b.height, y0 + block); ++y)
                for (int x = x0; x < std::min(b.width, x0 + block); ++x) {
                    const std::size_t i = std::size_t(y) * std::size_t(b.width) + std::size_t(x);
                    la += luma(a.pixels[i]), lb += luma(b.pixels[i]), ++n;
                    if (b_std_error) var += double(b_std_error->pixels[i].x) * double(b_std_error->pixels[i].x);
                }
            la /= n, lb /= n;
            const double denom = std::max(lb, 0.01 * mean_b + 1e-30);
            sum += std::fabs(la - lb) / denom;
            // The block mean's standard error: independent pixels, sqrt(sum of variances) / n.
            noise += std::sqrt(2.0 / kPi) * std::sqrt(var) / n / denom;
            ++blocks;
        }
    summary.block = block;
    summary.block_rel_error = blocks ? sum / double(blocks) : 0.0;
    summary.block_reference_noise = b_std_error && blocks ? noise / double(blocks) : NAN;
}

Image error_heatmap(const Image& a, const Image& b, ErrorSummary& summary, const Image* b_std_error, int block) {
    block_error(a, b, block, summary, b_std_error);
    if (a.width != b.width || a.height != b.height) throw Error("render: --diff images differ in size");
    double mean_b = 0;
    for (const Vec3f& p : b.pixels)
        mean_b += luma(p);
    mean_b /= double(std::max<size_t>(1, b.pixels.size()));
    Image h;
    h.width = a.width;
    h.height = a.height;
    h.pixels.resize(a.pixels.size());
    if (b_std_error && b_std_error->pixels.size() != b.pixels.size()) throw Error("render: --diff standard errors differ in size");
    double mean_rel = 0, noise = 0;
    for (size_t i = 0; i < a.pixels.size(); ++i) {
        const double la = luma(a.pixels[i]), lb = luma(b.pixels[i]);
        const double denom = std::max(lb, 0.01 * mean_b + 1e-30);
        const double e = std::fabs(la - lb) / denom;
        mean_rel += e;
        if (b_std_error) noise += std::sqrt(2.0 / kPi) * double(b_std_error->pixels[i].x) / denom;
        const float t = float(std::min(1.0, e));
        // black -> red (0.1) -> yellow (0.3) -> white (1)
        const float rch = std::min(1.0f, t / 0.1f), gch = std::clamp((t - 0.1f) / 0.2f, 0.0f, 1.0f),
                    bch = std::clamp((t - 0.3f) / 0.7f, 0.0f, 1.0f);
        h.pixels[i] = {rch, gch, bch};
    }
    const double count = double(std::max<size_t>(1, a.pixels.size()));
    summary.mean_rel_error = mean_rel / count;
    summary.reference_noise = b_std_error ? noise / count : NAN;
    return h;
}

float display_exposure(const Image& img) {
    std::vector<float> l;
    for (const Vec3f& p : img.pixels)
        l.push_back(luma(p));
    if (l.empty()) return 1.0f;
    std::nth_element(l.begin(), l.begin() + long(l.size() * 99 / 100), l.end());
    const float top = l[l.size() * 99 / 100];
    return top > 0 ? 1.0f / top : 1.0f;
}

Image exposed(const Image& img, float k) {
    Image out = img;
    for (Vec3f& p : out.pixels)
        p = p * k;
    return out;
}

} // namespace tprobe
