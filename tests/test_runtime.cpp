// The runtime header against the baker: exported volumes sample like `tprobe query`, and every
// truncated or corrupted file is rejected with a status, never undefined behaviour.
#include "bake_helpers.hpp"

#include <tprobe/bake.hpp>
#include <tprobe/eval/query.hpp>
#include <tprobe/export.hpp>
#include <tprobe/runtime/runtime_file.hpp>
#include <tprobe/scene.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <random>
#include <thread>
#include <vector>

using namespace tprobe;

namespace {

const ProbeVolume& cornell_volume() {
    static const ProbeVolume v = tprobe_test::bake_shipped("scenes/cornell-box/cornell-box.json", 32);
    return v;
}

// The file bytes in a 32-byte aligned buffer, as the runtime requires.
struct Aligned {
    rt::AlignedBytes bytes;
    unsigned char* data;
    size_t size;
    explicit Aligned(const std::string& b) : bytes(b.data(), b.size()), data(bytes.data()), size(bytes.size()) {}
};

std::string exported(bool half, bool sh1, bool zonal = true, const char* decode = "", bool tl2 = false, bool sh2 = false) {
    ExportOptions eo;
    eo.tl2 = tl2;
    eo.sh2 = sh2;
    eo.decode = decode;
    eo.half = half;
    eo.sh1 = sh1;
    eo.zonal = zonal;
    ExportStats es;
    return export_nanovdb_bytes(cornell_volume(), eo, es);
}

} // namespace

TEST_CASE("runtime: exported volume samples like tprobe query, for every lookup option", "[runtime]") {
    // With the zonal scalar the file's decode is tz; without it, the volume's (kDefaultDecode), and
    // a tz chosen at sample time decodes as hallucinated, as query's 6-scalar overload does.
    const bool zonal = GENERATE(true, false);
    const Aligned f(exported(false, true, zonal));
    rt::Volume vol;
    REQUIRE(vol.load(f.data, f.size) == rt::Status::ok);
    REQUIRE(vol.has_sh1());
    REQUIRE(vol.has_zonal() == zonal);
    const Basis file_basis = zonal ? Basis::tz : parse_basis(decode_name(kDefaultDecode));
    const ProbeVolume& v = cornell_volume();
    std::mt19937 g(4);
    std::uniform_real_distribution<float> u(-5, 560), un(-1, 1);
    rt::SampleOptions plain, defaults, no_visibility;
    plain.normal_bias = 0;
    plain.backface_weight = false;
    no_visibility.visibility = false;
    int compared = 0, fallback = 0;
    for (const rt::SampleOptions& o : {defaults, plain, no_visibility}) {
        for (int i = 0; i < 2000; ++i) {
            const float p[3] = {u(g), u(g), u(g)};
            Vec3f n = normalize(Vec3f{un(g), un(g), un(g)});
            const float nn[3] = {n.x, n.y, n.z};
            float rgb[3];
            const bool ok = vol.sample(p, nn, rgb, o);
            Vec3f q;
            bool q_ok = true;
            try {
                const Blend b = blend_at(v, Vec3d{p[0], p[1], p[2]}, Vec3d(n), o);
                fallback += b.fallback;
                q = evaluate(b, file_basis, n);
            } catch (const std::exception&) {
                q_ok = false;
            }
            REQUIRE(ok == q_ok);
            if (!ok) continue;
            for (int c = 0; c < 3; ++c)
                REQUIRE(rgb[c] == Approx(q[c]).epsilon(1e-5).margin(1e-6));
            // Every decode of the one table, chosen at sample time, is the query's basis of that name.
            if (i % 10 == 0)
                for (int d = 0; d < kDecodeCount; ++d) {
                    rt::SampleOptions dopt = o;
                    dopt.decode = d;
                    REQUIRE(vol.sample(p, nn, rgb, dopt));
                    const Basis named = parse_basis(kDecodeNames[d]);
                    // Without their parts in the file, tz, tl2 and sh2 decode the T-vector as hallucinated.
                    const bool missing = (named == Basis::tz && !zonal) || named == Basis::tl2 || named == Basis::sh2;
                    const Vec3f qd =
                        evaluate(blend_at(v, Vec3d{p[0], p[1], p[2]}, Vec3d(n), o), missing ? Basis::tvec_hallucinated : named, n);
                    for (int c = 0; c < 3; ++c)
                        REQUIRE(rgb[c] == Approx(qd[c]).epsilon(1e-5).margin(1e-6));
                }
            rt::SampleOptions shopt = o;
            shopt.use_sh1 = true;
            vol.sample(p, nn, rgb, shopt);
            const Vec3f qs = query_irradiance(v, Vec3d{p[0], p[1], p[2]}, Vec3d(n), Basis::sh1_linear, o);
            // SH L1's sums (from SH L2's first four coefficients here, 12 floats there) round differently;
            // where its linear reconstruction nearly cancels, that is up to about 1e-6 of the coefficients.
            for (int c = 0; c < 3; ++c)
                REQUIRE(rgb[c] == Approx(qs[c]).epsilon(1e-5).margin(2e-5));
            ++compared;
        }
    }
    CHECK(compared > 1500);
    CHECK(fallback > 0); // points near the walls take the fallback path too
}

// A tl2 file: its decode is tl2, and its lookups are query's tl2 (the same probes' 8-bit bytes,
// blended by the same weights), to float rounding; in half precision the T-vector the bytes are
// scaled by changes by half's rounding, so an answer moves by that and by at most one 8-bit step.
TEST_CASE("runtime: tl2 files sample like query's tl2, in float and in half", "[runtime][tl2]") {
    const Aligned ff(exported(false, false, true, "", true)), fh(exported(true, false, true, "", true));
    rt::Volume a, b;
    REQUIRE(a.load(ff.data, ff.size) == rt::Status::ok);
    REQUIRE(b.load(fh.data, fh.size) == rt::Status::ok);
    REQUIRE(a.has_tl2());
    REQUIRE(a.payload()->decode == std::uint32_t(Decode::tl2));
    REQUIRE(a.has_zonal());
    const ProbeVolume& v = cornell_volume();
    std::mt19937 g(14);
    std::uniform_real_distribution<float> u(-5, 560), un(-1, 1);
    int compared = 0;
    double worst_half = 0;
    for (int i = 0; i < 3000; ++i) {
        const float p[3] = {u(g), u(g), u(g)};
        const Vec3f n = normalize(Vec3f{un(g), un(g), un(g)});
        const float nn[3] = {n.x, n.y, n.z};
        float x[3], y[3];
        const bool ok = a.sample(p, nn, x);
        REQUIRE(b.sample(p, nn, y) == ok);
        if (!ok) continue;
        const Vec3f q = query_irradiance(v, Vec3d{p[0], p[1], p[2]}, Vec3d(n), Basis::tl2, rt::SampleOptions{});
        for (int c = 0; c < 3; ++c)
            REQUIRE(x[c] == Approx(q[c]).epsilon(1e-5).margin(1e-5));
        // The point's scale: the largest answer over the axis normals and this one.
        float top = 0;
        for (int axis = 0; axis < 6; ++axis) {
            float an[3] = {0, 0, 0}, e[3];
            an[axis / 2] = axis % 2 ? -1.0f : 1.0f;
            a.sample(p, an, e);
            top = std::max(top, std::max(e[0], std::max(e[1], e[2])));
        }
        top = std::max(top, std::max(x[0], std::max(x[1], x[2])));
        for (int c = 0; c < 3; ++c)
            worst_half = std::max(worst_half, double(std::fabs(x[c] - y[c]) / top));
        // Tz through the same file still reads the zonal scalar.
        rt::SampleOptions tz;
        tz.decode = int(Decode::tz);
        a.sample(p, nn, x, tz);
        const Vec3f qz = query_irradiance(v, Vec3d{p[0], p[1], p[2]}, Vec3d(n), Basis::tz, rt::SampleOptions{});
        for (int c = 0; c < 3; ++c)
            REQUIRE(x[c] == Approx(qz[c]).epsilon(1e-5).margin(1e-5));
        ++compared;
    }
    CHECK(compared > 2000);
    // One 8-bit step of a coefficient is at most 2 |ratio| / 127 of c_Y0 (the exponent's rounding
    // up): about 1.6% of the scale for the largest ratio; half adds 4 x 2^-11.
    INFO("worst half-vs-float difference, of the point's scale: " << worst_half);
    CHECK(worst_half < 0.02);
}

// An sh2 file: its decode is sh2, SH L2 itself, and its lookups are query's sh2 (the probes' SH L2,
// blended by the same weights) to float rounding; alone at a probe, sh_irradiance_linear of its SH
// L2; in half, within half's rounding of the float file's.
TEST_CASE("runtime: sh2 files sample like query's sh2, in float and in half", "[runtime][sh2]") {
    const Aligned ff(exported(false, false, false, "", false, true)), fh(exported(true, false, false, "", false, true));
    const Aligned all(exported(false, true, true, "", true, true));
    rt::Volume a, b, c;
    REQUIRE(a.load(ff.data, ff.size) == rt::Status::ok);
    REQUIRE(b.load(fh.data, fh.size) == rt::Status::ok);
    REQUIRE(c.load(all.data, all.size) == rt::Status::ok);
    REQUIRE(a.has_sh2());
    REQUIRE(!a.has_tl2());
    REQUIRE(a.payload()->decode == std::uint32_t(Decode::sh2));
    REQUIRE(c.has_sh2());
    REQUIRE(c.payload()->decode == std::uint32_t(Decode::tl2)); // all: tl2 stays the file's decode
    // T-vector 6 + 21 scalars in half: 54 bytes beside the flags and the visibility block (the
    // record padded to 4 bytes).
    CHECK(b.payload()->record_stride == ((4 + 54 + rt::kVisibilityBlockBytes + 3) & ~3u));
    const ProbeVolume& v = cornell_volume();
    std::mt19937 g(15);
    std::uniform_real_distribution<float> u(-5, 560), un(-1, 1);
    rt::SampleOptions sh2;
    sh2.decode = int(Decode::sh2);
    int compared = 0;
    double worst_float = 0, worst_half = 0;
    for (int i = 0; i < 3000; ++i) {
        const float p[3] = {u(g), u(g), u(g)};
        const Vec3f n = normalize(Vec3f{un(g), un(g), un(g)});
        const float nn[3] = {n.x, n.y, n.z};
        float x[3], y[3], z[3];
        const bool ok = a.sample(p, nn, x);
        REQUIRE(b.sample(p, nn, y) == ok);
        REQUIRE(c.sample(p, nn, z, sh2) == ok);
        if (!ok) continue;
        // The sh2 decode of a file with every channel reads the same numbers.
        for (int k = 0; k < 3; ++k)
            REQUIRE(z[k] == x[k]);
        // The point's scale: the largest answer over the axis normals and this one.
        float top = std::max(x[0], std::max(x[1], x[2]));
        for (int axis = 0; axis < 6; ++axis) {
            float an[3] = {0, 0, 0}, e[3];
            an[axis / 2] = axis % 2 ? -1.0f : 1.0f;
            a.sample(p, an, e);
            top = std::max(top, std::max(e[0], std::max(e[1], e[2])));
        }
        const Vec3f q = query_irradiance(v, Vec3d{p[0], p[1], p[2]}, Vec3d(n), Basis::sh2, rt::SampleOptions{});
        for (int k = 0; k < 3; ++k) {
            worst_float = std::max(worst_float, double(std::fabs(x[k] - q[k]) / top));
            REQUIRE(x[k] == Approx(q[k]).epsilon(1e-5).margin(1e-5 * top));
            worst_half = std::max(worst_half, double(std::fabs(x[k] - y[k]) / top));
        }
        ++compared;
    }
    CHECK(compared > 2000);
    INFO("worst float difference from query's sh2, of the point's scale: " << worst_float);
    INFO("worst half-vs-float difference, of the point's scale: " << worst_half);
    // Each of the 27 coefficients carries half's 2^-11 relative rounding; the reconstruction sums
    // them with weights of about the answer's scale.
    CHECK(worst_half < 8 * 0x1p-11);
    std::printf("runtime sh2: %d points; worst |float - query| %.3g and |half - float| %.3g of the point's scale\n", compared, worst_float,
                worst_half);

    // Alone at a probe (its lattice point, no normal bias, backface weight or visibility: weight 1
    // on that probe), the decode is sh_irradiance_linear of the probe's SH L2.
    rt::SampleOptions alone;
    alone.normal_bias = 0;
    alone.backface_weight = false;
    alone.visibility = false;
    int probes = 0;
    for (std::size_t k = 0; k < v.probes.size() && probes < 200; k += 3) {
        const ProbeRecord& r = v.probes[k];
        if (r.level != 0 || !r.valid || r.samples == 0) continue;
        const float h = float(v.spacing);
        const float p[3] = {float(r.i) * h, float(r.j) * h, float(r.k) * h};
        for (int d = 0; d < 4; ++d) {
            const Vec3f n = normalize(Vec3f{un(g), un(g), un(g)});
            const float nn[3] = {n.x, n.y, n.z};
            float x[3];
            if (!a.sample(p, nn, x, alone)) continue;
            const Vec3f e = sh_irradiance_linear(r.sh, n);
            float scale = 0;
            for (int i = 0; i < 9; ++i)
                scale = std::max(scale, std::fabs(r.sh.c[i].x) + std::fabs(r.sh.c[i].y) + std::fabs(r.sh.c[i].z));
            for (int ch = 0; ch < 3; ++ch)
                REQUIRE(x[ch] == Approx(e[ch]).epsilon(1e-5).margin(1e-5 * scale));
        }
        ++probes;
    }
    CHECK(probes >= 50);
}

TEST_CASE("runtime: half precision stays within its documented error", "[runtime][half]") {
    const Aligned ff(exported(false, false)), fh(exported(true, false));
    rt::Volume a, b;
    REQUIRE(a.load(ff.data, ff.size) == rt::Status::ok);
    REQUIRE(b.load(fh.data, fh.size) == rt::Status::ok);
    CHECK(b.payload()->exposure != 1.0f);
    std::mt19937 g(5);
    std::uniform_real_distribution<float> u(20, 530), un(-1, 1);
    for (int i = 0; i < 2000; ++i) {
        const float p[3] = {u(g), u(g), u(g)};
        const Vec3f n = normalize(Vec3f{un(g), un(g), un(g)});
        const float nn[3] = {n.x, n.y, n.z};
        float x[3], y[3];
        rt::SampleOptions plain;
        plain.normal_bias = 0;
        plain.backface_weight = false;
        if (!a.sample(p, nn, x, plain)) continue;
        REQUIRE(b.sample(p, nn, y, plain));
        // Each stored scalar carries 2^-11 relative error at half's 11 bits; the decode combines a
        // few of them, so the error is bounded by 4 * 2^-11 of the point's irradiance scale (the
        // largest value over the six axis normals), not of the value at this normal.
        float top = 0;
        for (int axis = 0; axis < 6; ++axis) {
            float an[3] = {0, 0, 0}, e[3];
            an[axis / 2] = axis % 2 ? -1.0f : 1.0f;
            a.sample(p, an, e, plain);
            top = std::max(top, std::max(e[0], std::max(e[1], e[2])));
        }
        for (int c = 0; c < 3; ++c)
            REQUIRE(std::fabs(x[c] - y[c]) <= 4 * 0x1p-11f * top + 1e-6f);
    }
}

TEST_CASE("runtime: every truncated prefix is rejected", "[runtime][robustness]") {
    const std::string bytes = exported(false, false);
    const Aligned full(bytes);
    rt::Volume vol;
    REQUIRE(vol.load(full.data, full.size) == rt::Status::ok);
    for (size_t len = 0; len < full.size; ++len) {
        const rt::Status s = vol.load(full.data, len);
        REQUIRE(s != rt::Status::ok);
        REQUIRE_FALSE(vol.loaded());
    }
    CHECK(vol.load(nullptr, 100) == rt::Status::too_small);
}

TEST_CASE("runtime: corrupted files are rejected, forged ones never crash", "[runtime][robustness]") {
    const std::string bytes = exported(true, true);
    std::mt19937 g(6);
    rt::Volume vol;
    // Any flipped byte outside the reserved header words is caught (most by the checksum).
    std::uniform_int_distribution<size_t> pos(0, bytes.size() - 1);
    for (int i = 0; i < 400; ++i) {
        std::string b = bytes;
        size_t at = pos(g);
        if (at >= 44 && at < 64) at = 0; // reserved words are ignored by design
        b[at] = char(b[at] ^ (1 + int(g() % 255)));
        const Aligned a(b);
        REQUIRE(vol.load(a.data, a.size) != rt::Status::ok);
    }
    // Newer version; the older layout without visibility data is refused with its own status.
    {
        std::string b = bytes;
        const std::uint32_t v = rt::kFormatVersion + 1;
        std::memcpy(&b[8], &v, 4);
        const Aligned a(b);
        CHECK(vol.load(a.data, a.size) == rt::Status::newer_version);
        for (std::uint32_t old = 1; old < rt::kOldestReadableVersion; ++old) { // no visibility data; 26 planes
            std::memcpy(&b[8], &old, 4);
            const Aligned o(b);
            CHECK(vol.load(o.data, o.size) == rt::Status::older_version);
        }
        // A file header of version 5 over a version-6 payload is inconsistent.
        const std::uint32_t five = 5;
        std::memcpy(&b[8], &five, 4);
        const Aligned o(b);
        CHECK(vol.load(o.data, o.size) == rt::Status::bad_payload);
        CHECK(std::string(rt::status_text(rt::Status::older_version)).find("export it again") != std::string::npos);
    }
    // Forged: corrupt the grid and then fix the checksum, so only structural checks stand guard.
    // The load may succeed or fail, but it and any sampling must stay inside the buffer (ASan).
    std::uniform_int_distribution<size_t> gpos(64, bytes.size() - 1);
    int rejected = 0;
    for (int i = 0; i < 300; ++i) {
        std::string b = bytes;
        for (int k = 0; k < 4; ++k) {
            const size_t at = gpos(g);
            b[at] = char(g());
        }
        rt::FileHeader h;
        std::memcpy(&h, b.data(), sizeof h);
        h.checksum = rt::fnv1a64(reinterpret_cast<const unsigned char*>(b.data()) + 64, b.size() - 64);
        std::memcpy(&b[0], &h, sizeof h);
        const Aligned a(b);
        if (vol.load(a.data, a.size) != rt::Status::ok) {
            ++rejected;
            continue;
        }
        std::uniform_real_distribution<float> u(-100, 700);
        for (int k = 0; k < 50; ++k) {
            const float p[3] = {u(g), u(g), u(g)}, n[3] = {0, 1, 0};
            float rgb[3];
            vol.sample(p, n, rgb);
            REQUIRE(std::isfinite(rgb[0] + rgb[1] + rgb[2]));
        }
    }
    CHECK(rejected > 0);
}

// Version 5 is version 6 without the zonal channel: such a file loads and samples exactly as the
// same volume exported today without the zonal scalar; with the zonal channel or a zonal decode it
// is refused.
TEST_CASE("runtime: version-5, 6 and 7 files load as they are, and parts they cannot hold are refused", "[runtime][robustness]") {
    // The file with its payload header changed by `edit` and its versions set to `version`, the
    // checksum fixed so that only the layout checks stand guard.
    auto forge = [](std::string b, std::uint32_t version, const std::function<void(rt::PayloadHeader&)>& edit) {
        rt::FileHeader h;
        std::memcpy(&h, b.data(), sizeof h);
        h.version = version;
        const auto* gd = reinterpret_cast<const nanovdb::GridData*>(b.data() + h.grid_offset);
        const auto* meta = reinterpret_cast<const nanovdb::GridBlindMetaData*>(b.data() + h.grid_offset + gd->mBlindMetadataOffset);
        const size_t pl = size_t(h.grid_offset + gd->mBlindMetadataOffset) + size_t(meta->mByteOffset);
        rt::PayloadHeader ph;
        std::memcpy(&ph, b.data() + pl, sizeof ph);
        ph.version = version;
        edit(ph);
        std::memcpy(&b[pl], &ph, sizeof ph);
        h.checksum = rt::fnv1a64(reinterpret_cast<const unsigned char*>(b.data()) + h.grid_offset, size_t(h.grid_size));
        std::memcpy(&b[0], &h, sizeof h);
        return b;
    };
    const auto as_version5 = [&](const std::string& b, std::uint32_t channels_or, std::uint32_t decode) {
        return forge(b, 5, [&](rt::PayloadHeader& ph) {
            ph.channels |= channels_or;
            if (decode != ~0u) ph.decode = decode;
        });
    };
    const std::string now = exported(true, false, false, "geomerics"); // a decode version 5 knows
    const Aligned a(now), old(as_version5(now, 0, ~0u));
    rt::Volume va, vo;
    REQUIRE(va.load(a.data, a.size) == rt::Status::ok);
    REQUIRE(vo.load(old.data, old.size) == rt::Status::ok);
    std::mt19937 g(9);
    std::uniform_real_distribution<float> u(20, 530), un(-1, 1);
    for (int i = 0; i < 500; ++i) {
        const float p[3] = {u(g), u(g), u(g)};
        const Vec3f n = normalize(Vec3f{un(g), un(g), un(g)});
        const float nn[3] = {n.x, n.y, n.z};
        float e1[3], e2[3];
        REQUIRE(va.sample(p, nn, e1) == vo.sample(p, nn, e2));
        for (int c = 0; c < 3; ++c)
            REQUIRE(e1[c] == e2[c]);
    }
    const Aligned with_zonal(as_version5(now, rt::kZonal, ~0u)), with_tz(as_version5(now, 0, std::uint32_t(Decode::tz))),
        with_hallucinated(as_version5(now, 0, std::uint32_t(Decode::hallucinated)));
    CHECK(vo.load(with_zonal.data, with_zonal.size) == rt::Status::bad_payload);
    CHECK(vo.load(with_tz.data, with_tz.size) == rt::Status::bad_payload);
    CHECK(vo.load(with_hallucinated.data, with_hallucinated.size) == rt::Status::bad_payload);
    // Version 6: the tz decode needs the zonal channel, and the zonal scalar must lie inside the
    // record, clear of SH L1 and the visibility block.
    const std::string tz = exported(true, true, true);
    const Aligned ok(forge(tz, 6, [](rt::PayloadHeader&) {}));
    REQUIRE(vo.load(ok.data, ok.size) == rt::Status::ok);
    CHECK(vo.has_zonal());
    const std::vector<std::function<void(rt::PayloadHeader&)>> bad{
        [](rt::PayloadHeader& ph) { ph.channels &= ~std::uint32_t(rt::kZonal); },
        [](rt::PayloadHeader& ph) { ph.zonal_offset = ph.visibility_offset; },
        [](rt::PayloadHeader& ph) { ph.zonal_offset = ph.sh1_offset + 2; },
        [](rt::PayloadHeader& ph) { ph.zonal_offset = ph.record_stride; },
        [](rt::PayloadHeader& ph) { ph.zonal_offset = 4; },
        [](rt::PayloadHeader& ph) { ph.zonal_offset += 1; },
        [](rt::PayloadHeader& ph) { ph.channels |= 16u; },
    };
    for (const auto& edit : bad) {
        const Aligned f(forge(tz, 6, edit));
        CHECK(vo.load(f.data, f.size) == rt::Status::bad_payload);
    }
    // Version 8: the tl2 bytes lie inside the record, clear of every other block; the tl2 decode
    // needs them; a version-6 file has none; the reserved word is zero. Version 7 files load
    // without tl2 and are refused by name with it (their tl2 scales are another layout).
    const std::string tl2 = exported(true, true, true, "", true);
    const Aligned ok8(forge(tl2, 8, [](rt::PayloadHeader&) {}));
    REQUIRE(vo.load(ok8.data, ok8.size) == rt::Status::ok);
    CHECK(vo.has_tl2());
    const Aligned tl2_as_7(forge(tl2, 7, [](rt::PayloadHeader&) {}));
    CHECK(vo.load(tl2_as_7.data, tl2_as_7.size) == rt::Status::older_version);
    const std::string tz8 = exported(true, true, true);
    const Aligned tz_as_7(forge(tz8, 7, [](rt::PayloadHeader&) {})), tz_as_8(tz8);
    REQUIRE(vo.load(tz_as_7.data, tz_as_7.size) == rt::Status::ok);
    CHECK(!vo.has_tl2());
    rt::Volume v8;
    REQUIRE(v8.load(tz_as_8.data, tz_as_8.size) == rt::Status::ok);
    for (int i = 0; i < 200; ++i) {
        const float p[3] = {u(g), u(g), u(g)};
        const Vec3f n = normalize(Vec3f{un(g), un(g), un(g)});
        const float nn[3] = {n.x, n.y, n.z};
        float e1[3], e2[3];
        REQUIRE(vo.sample(p, nn, e1) == v8.sample(p, nn, e2));
        for (int c = 0; c < 3; ++c)
            REQUIRE(e1[c] == e2[c]);
    }
    const std::vector<std::function<void(rt::PayloadHeader&)>> bad7{
        [](rt::PayloadHeader& ph) { ph.channels &= ~std::uint32_t(rt::kTl2); },
        [](rt::PayloadHeader& ph) { ph.tl2_offset = ph.visibility_offset; },
        [](rt::PayloadHeader& ph) { ph.tl2_offset = ph.visibility_offset - 21; },
        [](rt::PayloadHeader& ph) { ph.tl2_offset = ph.sh1_offset + 2; },
        [](rt::PayloadHeader& ph) { ph.tl2_offset = ph.zonal_offset; },
        [](rt::PayloadHeader& ph) { ph.tl2_offset = ph.record_stride - 21; },
        [](rt::PayloadHeader& ph) { ph.tl2_offset = 4; },
        [](rt::PayloadHeader& ph) { ph.tl2_offset = 0xFFFFFFF0u; },
        [](rt::PayloadHeader& ph) { ph.sh2_offset = ph.tl2_offset; }, // sh2_offset without the sh2 channel
        [](rt::PayloadHeader& ph) { ph.channels |= 64u; },
    };
    for (const auto& edit : bad7) {
        const Aligned f(forge(tl2, 8, edit));
        CHECK(vo.load(f.data, f.size) == rt::Status::bad_payload);
    }
    const Aligned tl2_as_6(forge(tl2, 6, [](rt::PayloadHeader&) {})),
        decode_as_6(forge(exported(true, true, true), 6, [](rt::PayloadHeader&ph) { ph.decode = std::uint32_t(Decode::tl2); }));
    CHECK(vo.load(tl2_as_6.data, tl2_as_6.size) == rt::Status::bad_payload);
    CHECK(vo.load(decode_as_6.data, decode_as_6.size) == rt::Status::bad_payload);

    // Version 8's sh2 scalars lie inside the record, aligned to the scalar size, clear of every
    // other block; the sh2 decode needs them; a version-7 file has none.
    for (const bool half : {true, false}) {
        const std::uint32_t scalar = half ? 2 : 4, bytes = rt::kSH2Scalars * scalar;
        const std::string sh2 = exported(half, true, true, "sh2", true, true);
        const Aligned ok_sh2(forge(sh2, 8, [](rt::PayloadHeader&) {}));
        REQUIRE(vo.load(ok_sh2.data, ok_sh2.size) == rt::Status::ok);
        CHECK(vo.has_sh2());
        CHECK(vo.payload()->decode == std::uint32_t(Decode::sh2));
        const std::vector<std::function<void(rt::PayloadHeader&)>> bad8{
            [](rt::PayloadHeader& ph) { ph.channels &= ~std::uint32_t(rt::kSH2); }, // decode sh2, and the offset, without it
            [](rt::PayloadHeader& ph) { ph.channels &= ~std::uint32_t(rt::kSH2), ph.sh2_offset = 0; }, // decode sh2 without the channel
            [&](rt::PayloadHeader& ph) { ph.sh2_offset = ph.record_stride - bytes + scalar; },         // past the record
            [](rt::PayloadHeader& ph) { ph.sh2_offset = ph.record_stride; },
            [](rt::PayloadHeader& ph) { ph.sh2_offset = 0xFFFFFFF0u; },
            [](rt::PayloadHeader& ph) { ph.sh2_offset = 0; },
            [](rt::PayloadHeader& ph) { ph.sh2_offset = 4; },                       // the T-vector
            [](rt::PayloadHeader& ph) { ph.sh2_offset += 1; },                      // misaligned
            [&](rt::PayloadHeader& ph) { ph.sh2_offset = ph.sh1_offset + scalar; }, // SH L1
            [](rt::PayloadHeader& ph) { ph.sh2_offset = ph.zonal_offset; },         // the zonal scalar
            [&](rt::PayloadHeader& ph) { ph.sh2_offset = ph.tl2_offset - scalar; }, // the tl2 bytes
            [&](rt::PayloadHeader& ph) { ph.sh2_offset = ph.visibility_offset + kVisibilityDataBytes - bytes + 2 * scalar; }, // visibility
            [&](rt::PayloadHeader& ph) { ph.tl2_offset = ph.sh2_offset + bytes - 2; },        // tl2 over sh2
            [&](rt::PayloadHeader& ph) { ph.zonal_offset = ph.sh2_offset + bytes - scalar; }, // zonal over sh2
        };
        for (std::size_t k = 0; k < bad8.size(); ++k) {
            INFO("sh2 edit " << k << (half ? " (half)" : " (float)"));
            const Aligned f(forge(sh2, 8, bad8[k]));
            CHECK(vo.load(f.data, f.size) == rt::Status::bad_payload);
        }
        // A version-7 header cannot hold the channel, its offset or its decode (here without tl2,
        // which version 7 refuses by name).
        const std::string sh2_only = exported(half, false, true, "", false, true);
        const Aligned sh2_as_7(forge(sh2_only, 7, [](rt::PayloadHeader&) {})),
            offset_as_7(forge(exported(half, false, true), 7, [](rt::PayloadHeader&ph) { ph.sh2_offset = 32; })),
            sh2_decode_as_7(forge(exported(half, false, true), 7, [](rt::PayloadHeader&ph) { ph.decode = std::uint32_t(Decode::sh2); }));
        CHECK(vo.load(sh2_as_7.data, sh2_as_7.size) == rt::Status::bad_payload);
        CHECK(vo.load(offset_as_7.data, offset_as_7.size) == rt::Status::bad_payload);
        CHECK(vo.load(sh2_decode_as_7.data, sh2_decode_as_7.size) == rt::Status::bad_payload);
        // The sh2 decode asked of a file without the channel is the T-vector's hallucinated decode.
        const Aligned plain(exported(half, false, true));
        rt::Volume vp;
        REQUIRE(vp.load(plain.data, plain.size) == rt::Status::ok);
        rt::SampleOptions ask_sh2, hallucinated;
        ask_sh2.decode = int(Decode::sh2);
        hallucinated.decode = int(Decode::hallucinated);
        for (int i = 0; i < 100; ++i) {
            const float p[3] = {u(g), u(g), u(g)};
            const Vec3f n = normalize(Vec3f{un(g), un(g), un(g)});
            const float nn[3] = {n.x, n.y, n.z};
            float e1[3], e2[3];
            REQUIRE(vp.sample(p, nn, e1, ask_sh2) == vp.sample(p, nn, e2, hallucinated));
            for (int ch = 0; ch < 3; ++ch)
                REQUIRE(e1[ch] == e2[ch]);
        }
    }
}

// Regression for a libFuzzer find: a forged root offset one byte off NanoVDB's 32-byte alignment
// passed the range checks and was dereferenced as a RootNode (UB). Every node offset in the tree
// header and the blind metadata offset must keep the alignment.
TEST_CASE("runtime: misaligned node and metadata offsets are rejected (fuzzer regression)", "[runtime][robustness]") {
    const std::string bytes = exported(false, false);
    rt::FileHeader h0;
    std::memcpy(&h0, bytes.data(), sizeof h0);
    const size_t grid = size_t(h0.grid_offset);
    const size_t tree = grid + sizeof(nanovdb::GridData);
    auto forge = [&](size_t at, std::int64_t delta, bool is_signed) {
        std::string b = bytes;
        std::uint64_t v;
        std::memcpy(&v, &b[at], 8);
        v = is_signed ? std::uint64_t(std::int64_t(v) + delta) : v + std::uint64_t(delta);
        std::memcpy(&b[at], &v, 8);
        rt::FileHeader h;
        std::memcpy(&h, b.data(), sizeof h);
        h.checksum = rt::fnv1a64(reinterpret_cast<const unsigned char*>(b.data()) + grid, size_t(h.grid_size));
        std::memcpy(&b[0], &h, sizeof h);
        return b;
    };
    rt::Volume vol;
    for (int level = 0; level < 4; ++level)
        for (std::int64_t delta : {1, 3, 16, -1}) {
            const Aligned a(forge(tree + offsetof(nanovdb::TreeData<3>, mNodeOffset) + 8 * size_t(level), delta, false));
            CHECK(vol.load(a.data, a.size) == rt::Status::bad_tree);
        }
    for (std::int64_t delta : {1, 8, -4}) {
        const Aligned a(forge(grid + offsetof(nanovdb::GridData, mBlindMetadataOffset), delta, true));
        CHECK(vol.load(a.data, a.size) != rt::Status::ok);
    }
    const Aligned ok(bytes);
    CHECK(vol.load(ok.data, ok.size) == rt::Status::ok);
}

// Every input the fuzzer ever crashed on (fuzz/regressions/runtime) and the starting corpus, replayed
// with the checksum re-forged so the structural checks, not the checksum, must stop them.
TEST_CASE("runtime: fuzzer regressions and corpus load or fail cleanly", "[runtime][robustness]") {
    int files = 0;
    for (const char* dir : {"fuzz/regressions/runtime", "fuzz/corpus/runtime"}) {
        for (const auto& e : std::filesystem::directory_iterator(tprobe_test::source_path(dir))) {
            std::ifstream in(e.path(), std::ios::binary);
            std::string b((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
            if (b.size() >= sizeof(rt::FileHeader)) {
                rt::FileHeader h;
                std::memcpy(&h, b.data(), sizeof h);
                if (h.grid_offset <= b.size() && h.grid_size <= b.size() - h.grid_offset) {
                    h.checksum = rt::fnv1a64(reinterpret_cast<const unsigned char*>(b.data()) + h.grid_offset, size_t(h.grid_size));
                    std::memcpy(&b[0], &h, sizeof h);
                }
            }
            const Aligned a(b);
            rt::Volume vol;
            const rt::Status st = vol.load(a.data, a.size);
            // The fuzzer starts from valid files of the current layout (re-export them when it changes).
            if (std::string(dir) == "fuzz/corpus/runtime") CHECK(st == rt::Status::ok);
            const float weights[rt::kMaxLayers] = {0.5f, 2.0f, 0.0f, 1.0f, 3.0f, 0.25f, 1.5f, 0.75f};
            rt::SampleOptions weighted;
            weighted.layer_weights = weights;
            weighted.layer_weight_count = vol.layer_count();
            if (st == rt::Status::ok)
                for (int i = 0; i < 16; ++i) {
                    const float p[3] = {float(i) * 37.0f, float(i % 4) * 91.0f, float(i % 7) * 53.0f}, n[3] = {0, 1, 0};
                    float rgb[3];
                    vol.sample(p, n, rgb);
                    REQUIRE(std::isfinite(rgb[0] + rgb[1] + rgb[2]));
                    vol.sample(p, n, rgb, weighted); // the layers too, where the file has them
                    REQUIRE(std::isfinite(rgb[0] + rgb[1] + rgb[2]));
                }
            ++files;
        }
    }
    CHECK(files >= 3);
}

TEST_CASE("runtime: concurrent sampling from two threads gives the same answers", "[runtime]") {
    const Aligned f(exported(false, false));
    rt::Volume vol;
    REQUIRE(vol.load(f.data, f.size) == rt::Status::ok);
    std::vector<float> a(3000), b(3000);
    auto work = [&](std::vector<float>& out) {
        std::mt19937 g(8);
        std::uniform_real_distribution<float> u(20, 530);
        for (size_t i = 0; i < out.size(); i += 3) {
            const float p[3] = {u(g), u(g), u(g)}, n[3] = {0, 1, 0};
            vol.sample(p, n, &out[i]);
        }
    };
    std::thread t1(work, std::ref(a)), t2(work, std::ref(b));
    t1.join();
    t2.join();
    CHECK(a == b);
}

#if defined(__SSE2__)
TEST_CASE("runtime: SSE and scalar corner weights are bit-identical", "[runtime]") {
    std::mt19937 g(11);
    std::uniform_real_distribution<float> u(-1, 1), f(0, 1);
    std::uniform_int_distribution<int> b(-100000, 100000);
    for (int i = 0; i < 20000; ++i) {
        const float h = std::exp2(float(int(g() % 20)) - 10.0f) * (1.0f + f(g));
        const std::int32_t base[3] = {b(g), b(g), b(g)};
        const float tx = f(g), ty = f(g), tz = f(g);
        const tprobe::Vec3f n = tprobe::normalize(tprobe::Vec3f{u(g), u(g), u(g)});
        const tprobe::Vec3f p{(float(base[0]) + tx) * h, (float(base[1]) + ty) * h, (float(base[2]) + tz) * h};
        const tprobe::Vec3f surface = p - n * (0.25f * h);
        rt::SampleOptions o;
        o.backface_weight = (i % 7) != 0;
        float a[8], c[8];
        std::uint8_t cut_a, cut_c;
        tprobe::corner_weights(base, h, p, surface, n, tx, ty, tz, o, a, cut_a);
        rt::detail::corner_weights_sse(base, h, p, surface, n, tx, ty, tz, o, c, cut_c);
        REQUIRE(std::memcmp(a, c, sizeof a) == 0);
        REQUIRE(cut_a == cut_c);
        // The cut corners are those behind the surface's tangent plane (none without the backface weight).
        for (int k = 0; k < 8; ++k) {
            const tprobe::Vec3f probe{float(base[0] + (k & 1)) * h, float(base[1] + (k >> 1 & 1)) * h, float(base[2] + (k >> 2 & 1)) * h};
            REQUIRE(((cut_a >> k & 1) != 0) == (o.backface_weight && tprobe::dot(probe - surface, n) < 0));
        }
    }
    // The d2 = 0 corner (lookup exactly on a probe) takes the 1.0 branch in both.
    float a[8], c[8];
    std::uint8_t cut_a, cut_c;
    const tprobe::Vec3f p{0, 0, 0}, n{0, 1, 0};
    const std::int32_t zero[3] = {0, 0, 0};
    tprobe::corner_weights(zero, 1.0f, p, p - n * 0.25f, n, 0, 0, 0, rt::SampleOptions{}, a, cut_a);
    rt::detail::corner_weights_sse(zero, 1.0f, p, p - n * 0.25f, n, 0, 0, 0, rt::SampleOptions{}, c, cut_c);
    CHECK(std::memcmp(a, c, sizeof a) == 0);
    CHECK(a[0] > 0);
}
#endif

#if defined(__SSE2__)
TEST_CASE("runtime: the 4-lane visibility test on decoded planes is bit-identical to visibility_weight", "[runtime][visibility]") {
    std::mt19937 g(23);
    std::uniform_real_distribution<float> u(-1, 1), f(0, 1), d(-2.5f, 2.5f);
    // Visibility data: encoded from random planes (some directions hit nothing), and raw random
    // bytes (palette indices 5 and 6 included, which read as no plane).
    std::vector<VisibilityData> data;
    for (int i = 0; i < 300; ++i) {
        VisibilityData v{};
        if (i % 3 == 2) {
            for (auto& b : v)
                b = std::uint8_t(g());
            v[kVisibilityDataBytes - 1] = 0;
        } else {
            PlaneCode planes[kFreeDirections];
            const int distinct = 1 + int(g() % 8);
            PlaneCode pool[8];
            for (int k = 0; k < distinct; ++k)
                pool[k] = plane_code(Vec3f{u(g), u(g), u(g)} * 1.5f, normalize(Vec3f{u(g), u(g), u(g)}));
            for (auto& p : planes)
                if (g() % 3) p = pool[g() % unsigned(distinct)];
            v = encode_visibility(planes);
        }
        data.push_back(v);
    }
    // The table the atlas builds: entries 28 bytes apart, decoded once.
    const std::size_t stride = 28;
    std::vector<std::uint8_t> table(data.size() * stride);
    std::vector<rt::detail::DecodedVisibility> decoded(data.size());
    for (std::size_t e = 0; e < data.size(); ++e) {
        std::memcpy(table.data() + e * stride, data[e].data(), kVisibilityDataBytes);
        decoded[e] = rt::detail::decode_visibility(data[e].data());
    }
    const rt::detail::VisibilityTest<rt::detail::PlanesFromTable> simd{{table.data(), stride, decoded.data()}};
    // Offsets with ties between components, zeros of both signs and axis directions, where the
    // cone choice is decided by its tie rules.
    auto offset = [&]() {
        float c[3] = {d(g), d(g), d(g)};
        switch (g() % 6) {
        case 0:
            c[1] = std::copysign(c[0], c[1]);
            break;
        case 1:
            c[2] = c[0], c[1] = -c[0];
            break;
        case 2:
            c[g() % 3] = (g() & 1) ? 0.0f : -0.0f;
            break;
        case 3:
            c[0] = c[1] = 0, c[2] = (g() & 1) ? 1.0f : -0.0f;
            break;
        default:
            break;
        }
        return Vec3f{c[0], c[1], c[2]};
    };
    LookupOptions o;
    int partial = 0, hidden = 0, seen = 0;
    for (int i = 0; i < 40000; ++i) {
        const int count = 1 + int(g() % 9);
        ProbeView views[9];
        const ProbeView* pv[9];
        Vec3f ds[9];
        for (int k = 0; k < count; ++k) {
            const std::size_t e = g() % data.size();
            views[k].free = table.data() + e * stride;
            views[k].clear = (g() % 4) ? clear_octants(data[e].data()) : 0;
            pv[k] = &views[k];
            ds[k] = offset();
        }
        o.visibility_start = (i % 5) ? 0.02f : 0.0f;
        o.visibility_end = (i % 5) ? 0.06f : 0.3f;
        float a[9], b[9];
        ScalarVisibilityTest{}(pv, ds, count, o, a);
        simd(pv, ds, count, o, b);
        for (int k = 0; k < count; ++k) {
            REQUIRE(std::memcmp(&a[k], &b[k], sizeof(float)) == 0);
            partial += a[k] > 0 && a[k] < 1, hidden += a[k] == 0, seen += a[k] == 1;
        }
    }
    // Every branch of the weight was exercised.
    CHECK(partial > 100);
    CHECK(hidden > 1000);
    CHECK(seen > 1000);
}
#endif

#if defined(__SSE2__)
TEST_CASE("runtime: the surface presence's shared cone planes and 4-lane evidence are bit-identical to the scalar rule",
          "[runtime][visibility]") {
    std::mt19937 g(29);
    std::uniform_real_distribution<float> u(-1, 1), f(0, 1), d(-1.5f, 1.5f);
    std::vector<VisibilityData> data;
    for (int i = 0; i < 300; ++i) {
        VisibilityData v{};
        if (i % 3 == 2) {
            for (auto& b : v)
                b = std::uint8_t(g());
            v[kVisibilityDataBytes - 1] = 0;
        } else {
            PlaneCode planes[kFreeDirections];
            const int distinct = 1 + int(g() % 8);
            PlaneCode pool[8];
            for (int k = 0; k < distinct; ++k)
                pool[k] = plane_code(Vec3f{u(g), u(g), u(g)} * 1.2f, normalize(Vec3f{u(g), u(g), u(g)}));
            for (auto& p : planes)
                if (g() % 3) p = pool[g() % unsigned(distinct)];
            v = encode_visibility(planes);
        }
        data.push_back(v);
    }
    const std::size_t stride = 28;
    std::vector<std::uint8_t> table(data.size() * stride);
    std::vector<rt::detail::DecodedVisibility> decoded(data.size());
    for (std::size_t e = 0; e < data.size(); ++e) {
        std::memcpy(table.data() + e * stride, data[e].data(), kVisibilityDataBytes);
        decoded[e] = rt::detail::decode_visibility(data[e].data());
    }
    const rt::detail::PlanesFromTable planes{table.data(), stride, decoded.data()};
    LookupOptions o;
    const float h = 0.5f;
    int partial = 0, near = 0, cone_kept = 0;
    for (int i = 0; i < 20000; ++i) {
        // A cell's 8 corners around the origin, some absent, and a point in it (ties and zeros too).
        ProbeView views[8];
        bool present[8];
        for (int c = 0; c < 8; ++c) {
            const std::size_t e = g() % data.size();
            views[c].free = table.data() + e * stride;
            views[c].clear = (g() % 4) ? clear_octants(data[e].data()) : 0;
            views[c].position = Vec3f{float(c & 1), float(c >> 1 & 1), float(c >> 2 & 1)} * h + Vec3f{u(g), u(g), u(g)} * (0.05f * h);
            present[c] = g() % 5 != 0;
        }
        float t[3] = {f(g), f(g), f(g)};
        if (g() % 8 == 0) t[g() % 3] = (g() & 1) ? 0.0f : 0.5f;
        const Vec3f surface{t[0] * h, t[1] * h, t[2] * h};
        const float scalar = surface_presence(surface, h, t[0], t[1], t[2], views, present);
        OcclusionCone cones[8];
        const float cached = surface_presence(surface, h, t[0], t[1], t[2], views, present, cones);
        const float lanes = rt::detail::surface_presence_lanes(planes, surface, h, t[0], t[1], t[2], views, present);
        REQUIRE(std::memcmp(&scalar, &cached, 4) == 0);
        REQUIRE(std::memcmp(&scalar, &lanes, 4) == 0);
        partial += scalar > 0 && scalar < 1;
        for (int c = 0; c < 8; ++c)
            near += present[c] && corner_surface_evidence(views[c], surface, 1.0f / h) == 1.0f;
        // The visibility test after it, at a lifted point and at the fallback's farther offsets,
        // taking the planes the presence kept: ScalarVisibilityTest's bits.
        const Vec3f seen = surface + normalize(Vec3f{u(g), u(g), u(g)}) * ((g() % 4 ? 0.02f : d(g)) * h);
        const ProbeView* pv[8];
        Vec3f ds[8];
        for (int c = 0; c < 8; ++c)
            pv[c] = &views[c], ds[c] = (seen - views[c].position) * (1.0f / h);
        float a[8], b[8];
        ScalarVisibilityTest{}(pv, ds, 8, o, a);
        for (int c = 0; c < 8; ++c)
            cone_kept += cones[c].data != nullptr;
        CachedVisibilityTest{cones, 8}(pv, ds, 8, o, b);
        REQUIRE(std::memcmp(a, b, sizeof a) == 0);
    }
    CHECK(partial > 1000);
    CHECK(near > 1000);
    CHECK(cone_kept > 10000);
}
#endif

#if defined(__SSE2__)
TEST_CASE("runtime: the SSE half decoder is bit-identical to the scalar one for all 65536 halves", "[runtime][half]") {
    for (std::uint32_t h0 = 0; h0 < 65536; h0 += 4) {
        std::uint16_t in[4];
        for (std::uint32_t k = 0; k < 4; ++k)
            in[k] = std::uint16_t(h0 + k);
        for (const float scale : {1.0f, 0.25f, 1.0f / 3.0f}) {
            float out[4];
            rt::detail::half4_to_float_sse(in, scale, out);
            for (int k = 0; k < 4; ++k) {
                const float ref = tprobe::half_bits_to_float(in[k]) * scale;
                if (std::isnan(ref))
                    REQUIRE(std::isnan(out[k]));
                else
                    REQUIRE(std::memcmp(&ref, &out[k], 4) == 0);
            }
        }
    }
}
#endif

TEST_CASE("runtime: AlignedBytes copies and moves keep 32-byte aligned, independent storage", "[runtime]") {
    const std::string b = exported(true, false);
    rt::AlignedBytes a(b.data(), b.size());
    rt::AlignedBytes copy(a);
    REQUIRE(copy.size() == b.size());
    CHECK(copy.data() != a.data());
    CHECK(reinterpret_cast<std::uintptr_t>(copy.data()) % NANOVDB_DATA_ALIGNMENT == 0);
    CHECK(std::memcmp(copy.data(), b.data(), b.size()) == 0);
    a.data()[0] ^= 1; // the copy does not see writes to the original
    CHECK(copy.data()[0] == static_cast<unsigned char>(b[0]));
    const unsigned char* where = copy.data();
    rt::AlignedBytes moved(std::move(copy));
    CHECK(moved.data() == where); // a move keeps the buffer
    CHECK(moved.size() == b.size());
    rt::AlignedBytes assigned;
    assigned = moved;
    CHECK(reinterpret_cast<std::uintptr_t>(assigned.data()) % NANOVDB_DATA_ALIGNMENT == 0);
    rt::Volume vol;
    CHECK(vol.load(assigned.data(), assigned.size()) == rt::Status::ok);
}

TEST_CASE("runtime: read_file loads an exported file and refuses what is not one", "[runtime][robustness]") {
    const std::string dir = tprobe_test::temp_dir("runtime_read_file");
    const std::string b = exported(false, true), path = dir + "/v.nvdb";
    std::ofstream(path, std::ios::binary).write(b.data(), std::streamsize(b.size()));
    rt::AlignedBytes bytes;
    REQUIRE(rt::read_file(path, bytes));
    REQUIRE(bytes.size() == b.size());
    CHECK(reinterpret_cast<std::uintptr_t>(bytes.data()) % NANOVDB_DATA_ALIGNMENT == 0);
    CHECK(std::memcmp(bytes.data(), b.data(), b.size()) == 0);
    rt::Volume vol;
    CHECK(vol.load(bytes.data(), bytes.size()) == rt::Status::ok);

    CHECK_FALSE(rt::read_file(dir + "/missing.nvdb", bytes));
    CHECK(bytes.size() == 0);
    CHECK_FALSE(rt::read_file(dir, bytes)); // a folder
    std::ofstream(dir + "/empty.nvdb", std::ios::binary).flush();
    REQUIRE(rt::read_file(dir + "/empty.nvdb", bytes)); // readable; load() then says what is wrong
    CHECK(vol.load(bytes.data(), bytes.size()) == rt::Status::too_small);
}
