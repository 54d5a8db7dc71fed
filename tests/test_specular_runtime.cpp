// The runtime's glossy lookup (rt::Volume::sample_specular) against the host's: the same blend of
// the same probes, reconstructed by the same core/specular.hpp functions, for every method.
#include "bake_helpers.hpp"

#include <tprobe/eval/query.hpp>
#include <tprobe/export.hpp>
#include <tprobe/runtime/runtime.hpp>
#include <tprobe/runtime/runtime_atlas.hpp>
#include <tprobe/runtime/tprobe_rt.h>

#include <catch2/catch.hpp>

#include <cmath>
#include <random>

using namespace tprobe;

namespace {

const ProbeVolume& cornell() {
    static const ProbeVolume v = tprobe_test::bake_shipped("scenes/cornell-box/cornell-box.json", 32);
    return v;
}

rt::AlignedBytes exported(bool tl2, bool sh2) {
    ExportOptions eo;
    eo.half = false;
    eo.sh1 = true;
    eo.zonal = true;
    eo.tl2 = tl2;
    eo.sh2 = sh2;
    ExportStats es;
    const std::string b = export_nanovdb_bytes(cornell(), eo, es);
    return rt::AlignedBytes(b.data(), b.size());
}

} // namespace

TEST_CASE("specular runtime: sample_specular is the host's reconstruction of the same blend", "[specular][runtime]") {
    const bool sh2 = GENERATE(false, true);
    const rt::AlignedBytes bytes = exported(!sh2, sh2);
    rt::Volume vol;
    REQUIRE(vol.load(bytes.data(), bytes.size()) == rt::Status::ok);
    REQUIRE(vol.has_sh2() == sh2);
    std::mt19937 g(11);
    std::uniform_real_distribution<float> u(-5, 560), un(-1, 1), ur(0, 1);
    int compared = 0;
    for (int i = 0; i < 600; ++i) {
        const float p[3] = {u(g), u(g), u(g)};
        const Vec3f n = normalize(Vec3f{un(g), un(g), un(g)});
        Vec3f wo = normalize(Vec3f{un(g), un(g), un(g)});
        if (dot(wo, n) < 0) wo = -wo;
        const float nn[3] = {n.x, n.y, n.z}, view[3] = {wo.x * 3, wo.y * 3, wo.z * 3}; // the view need not be unit
        const float roughness = 0.05f + 0.95f * ur(g), f0[3] = {ur(g), ur(g), ur(g)};
        const specular::Lobe lobe{roughness, {f0[0], f0[1], f0[2]}};
        Blend b;
        bool q_ok = true;
        try {
            b = blend_at(cornell(), Vec3d{p[0], p[1], p[2]}, Vec3d(n), rt::SampleOptions{});
        } catch (const std::exception&) {
            q_ok = false;
        }
        for (int m = -1; m < specular::kMethodCount; ++m) {
            rt::SampleOptions o;
            o.specular = m;
            float rgb[3];
            REQUIRE(vol.sample_specular(p, nn, view, roughness, f0, rgb, o) == q_ok);
            if (!q_ok) continue;
            // The file's best: SH L2 from the sh2 scalars, else tl2. The host's sh2 is RGB SH L2 in
            // float; the file's is the T-vector and its 21 scalars, the same sums in another order.
            specular::Method want = m < 0 ? (sh2 ? specular::Method::sh2 : specular::Method::tl2) : specular::Method(m);
            if (want == specular::Method::sh2 && !sh2) want = specular::Method::hallucinated;
            if (want == specular::Method::tl2 && sh2) want = specular::Method::hallucinated;
            const Vec3f q = evaluate_specular(b, want, n, wo, lobe);
            INFO("method " << m << " point " << i);
            const float scale = std::max(1e-6f, std::max(q.x, std::max(q.y, q.z)));
            for (int c = 0; c < 3; ++c)
                REQUIRE(std::fabs(rgb[c] - q[c]) <= 2e-4f * scale + 1e-7f);
            ++compared;
        }
    }
    CHECK(compared > 2000);
}

TEST_CASE("specular runtime: bad arguments answer false and black", "[specular][runtime]") {
    const rt::AlignedBytes bytes = exported(false, false);
    rt::Volume vol;
    REQUIRE(vol.load(bytes.data(), bytes.size()) == rt::Status::ok);
    const float p[3] = {278, 270, 280}, n[3] = {0, 1, 0}, view[3] = {0, 1, 1}, f0[3] = {1, 1, 1};
    float rgb[3];
    REQUIRE(vol.sample_specular(p, n, view, 0.5f, f0, rgb));
    CHECK(rgb[0] + rgb[1] + rgb[2] > 0);
    const float zero[3] = {0, 0, 0}, nan3[3] = {NAN, 0, 1}, inf_f0[3] = {1, INFINITY, 1};
    for (const auto& call : {+[](const rt::Volume&v, float out[3]) {
                                 const float pp[3] = {278, 270, 280}, nn[3] = {0, 1, 0}, ff[3] = {1, 1, 1}, zz[3] = {0, 0, 0};
                                 return v.sample_specular(pp, nn, zz, 0.5f, ff, out);
                             },
                             +[](const rt::Volume&v, float out[3]) {
                                 const float pp[3] = {278, 270, 280}, nn[3] = {0, 1, 0}, ff[3] = {1, 1, 1}, vv[3] = {0, 1, 1};
                                 return v.sample_specular(pp, nn, vv, NAN, ff, out);
                             }}) {
        rgb[0] = rgb[1] = rgb[2] = 7;
        CHECK_FALSE(call(vol, rgb));
        CHECK(rgb[0] == 0);
        CHECK(rgb[1] == 0);
        CHECK(rgb[2] == 0);
    }
    rgb[0] = 7;
    CHECK_FALSE(vol.sample_specular(p, n, nan3, 0.5f, f0, rgb));
    CHECK_FALSE(vol.sample_specular(p, n, view, 0.5f, inf_f0, rgb));
    CHECK_FALSE(vol.sample_specular(p, zero, view, 0.5f, f0, rgb));
    CHECK(rgb[0] == 0);
    // Out-of-range roughness and F0 are clamped: 2 reads as 1, -1 as 0.
    float a[3], b[3];
    const float f0_big[3] = {3, 3, 3};
    REQUIRE(vol.sample_specular(p, n, view, 2.0f, f0_big, a));
    REQUIRE(vol.sample_specular(p, n, view, 1.0f, f0, b));
    for (int c = 0; c < 3; ++c)
        CHECK(a[c] == b[c]);
}

TEST_CASE("specular runtime: the atlas and the C API answer as the .nvdb", "[specular][runtime][atlas][capi]") {
    ExportOptions eo;
    eo.half = true;
    eo.sh1 = true;
    eo.zonal = true;
    eo.tl2 = true;
    ExportStats es;
    AtlasStats as;
    const std::string nb = export_nanovdb_bytes(cornell(), eo, es), ab = export_atlas_bytes(cornell(), eo, as);
    const rt::AlignedBytes nvdb(nb.data(), nb.size()), atlas_bytes(ab.data(), ab.size());
    rt::Volume vol;
    rt::Atlas atlas;
    REQUIRE(vol.load(nvdb.data(), nvdb.size()) == rt::Status::ok);
    REQUIRE(atlas.load(atlas_bytes.data(), atlas_bytes.size()) == rt::AtlasStatus::ok);
    tprobe_rt_volume *cv = nullptr, *ca = nullptr;
    REQUIRE(tprobe_rt_load_memory(nb.data(), nb.size(), &cv) == TPROBE_RT_OK);
    REQUIRE(tprobe_rt_load_memory(ab.data(), ab.size(), &ca) == TPROBE_RT_OK);
    std::mt19937 g(5);
    std::uniform_real_distribution<float> u(-5, 560), un(-1, 1), ur(0, 1);
    int answered = 0;
    for (int i = 0; i < 400; ++i) {
        const float p[3] = {u(g), u(g), u(g)}, n[3] = {un(g), un(g), un(g) + 0.01f}, view[3] = {un(g), un(g), un(g) + 0.01f};
        const float roughness = ur(g), f0[3] = {ur(g), ur(g), ur(g)};
        for (int m = -1; m < specular::kMethodCount; ++m) {
            if (m == int(specular::Method::sh2)) continue; // the atlas holds no sh2 scalars
            rt::SampleOptions o;
            o.specular = m;
            float a[3], b[3], c[3], d[3];
            const bool ok = vol.sample_specular(p, n, view, roughness, f0, a, o);
            REQUIRE(atlas.sample_specular(p, n, view, roughness, f0, b, o) == ok);
            REQUIRE(tprobe_rt_sample_specular(cv, p, n, view, roughness, f0, m, nullptr, c) == int(ok));
            REQUIRE(tprobe_rt_sample_specular(ca, p, n, view, roughness, f0, m, nullptr, d) == int(ok));
            for (int k = 0; k < 3; ++k) {
                REQUIRE(b[k] == a[k]); // the same blend of the same half values
                REQUIRE(c[k] == a[k]);
                REQUIRE(d[k] == a[k]);
            }
            answered += ok;
        }
    }
    CHECK(answered > 1000);
    float rgb[3] = {7, 7, 7};
    const float p[3] = {278, 270, 280}, n[3] = {0, 1, 0}, view[3] = {0, 1, 1}, f0[3] = {1, 1, 1};
    CHECK(tprobe_rt_sample_specular(cv, p, n, view, 0.5f, f0, TPROBE_RT_SPECULAR_COUNT, nullptr, rgb) == 0); // no such method
    CHECK(rgb[0] == 0);
    CHECK(tprobe_rt_sample_specular(cv, p, n, nullptr, 0.5f, f0, -1, nullptr, rgb) == 0);
    tprobe_rt_free(cv);
    tprobe_rt_free(ca);
}
