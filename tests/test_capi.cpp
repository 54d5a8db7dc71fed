// The runtime's C API (include/tprobe/runtime/tprobe_rt.h), called from C (tests/c/capi_check.c):
// the same bits as the C++ header for both containers, every decode, visibility on and off, on
// the four shipped scenes; and its answers to bad calls and bad files.
#include "bake_helpers.hpp"
#include "c/capi_check.h"

#include <tprobe/export.hpp>
#include <tprobe/runtime/runtime.hpp>
#include <tprobe/runtime/runtime_atlas.hpp>
#include <tprobe/runtime/tprobe_rt.h>

#include <catch2/catch.hpp>

#include <cstring>
#include <random>
#include <string>
#include <vector>

using namespace tprobe;

namespace {

// Points around the valid probes (within a spacing, so some fall between levels, near walls and
// outside the probes' reach), with random normals.
void lookups_around(const ProbeVolume& v, std::size_t count, std::vector<float>& p, std::vector<float>& n) {
    std::mt19937 g(7);
    std::uniform_real_distribution<float> u(-1, 1);
    std::vector<const ProbeRecord*> valid;
    for (const ProbeRecord& r : v.probes)
        if (r.valid) valid.push_back(&r);
    REQUIRE(!valid.empty());
    for (std::size_t i = 0; i < count; ++i) {
        const ProbeRecord& r = *valid[g() % valid.size()];
        const float h = float(v.spacing_of(r));
        const Vec3f c(v.nominal_position(r));
        const Vec3f q = c + Vec3f{u(g), u(g), u(g)} * (1.5f * h);
        const Vec3f d = normalize(Vec3f{u(g), u(g), u(g)} + Vec3f{0, 0.01f, 0});
        p.insert(p.end(), {q.x, q.y, q.z});
        n.insert(n.end(), {d.x, d.y, d.z});
    }
}

bool same_bits(const float* a, const float* b) {
    return std::memcmp(a, b, 3 * sizeof(float)) == 0;
}

// The C API on `bytes` against the C++ sampler `cpp` (sample(p, n, rgb, options)), every decode
// and visibility on and off. Returns how many lookups answered with the defaults.
template <typename Sampler>
std::size_t check_against(const std::string& bytes, int kind, const Sampler& cpp, const std::vector<float>& p,
                          const std::vector<float>& n) {
    const std::size_t count = p.size() / 3;
    std::vector<float> one(3 * count), many(3 * count);
    std::vector<int> answered(count);
    std::size_t answered_default = 0;
    for (int visibility = 0; visibility <= 1; ++visibility)
        for (int decode = -1; decode < TPROBE_RT_DECODE_COUNT; ++decode) {
            INFO("decode " << decode << ", visibility " << visibility);
            const capi_result r = capi_sample_bytes(bytes.data(), bytes.size(), p.data(), n.data(), count, decode, visibility, one.data(),
                                                    answered.data(), many.data());
            REQUIRE(r.status == TPROBE_RT_OK);
            CHECK(r.kind == kind);
            rt::SampleOptions o;
            o.decode = decode;
            o.visibility = visibility != 0;
            std::size_t mismatched = 0, answers = 0;
            for (std::size_t i = 0; i < count; ++i) {
                float rgb[3];
                const bool a = cpp.sample(&p[3 * i], &n[3 * i], rgb, o);
                answers += a;
                mismatched += a != (answered[i] != 0) || !same_bits(rgb, &one[3 * i]) || !same_bits(rgb, &many[3 * i]);
            }
            CHECK(mismatched == 0u);
            CHECK(r.answered_many == answers);
            if (decode == -1 && visibility == 1) answered_default = answers;
        }
    return answered_default;
}

} // namespace

TEST_CASE("c api: tprobe_rt_sample from C gives the C++ runtime's bits on the shipped scenes, both containers", "[capi]") {
    const char* scenes[] = {"scenes/cornell-box/cornell-box.json", "scenes/two-rooms/two-rooms.json",
                            "scenes/sky-courtyard/sky-courtyard.json", "scenes/sparse-world/sparse-world.json"};
    for (const char* rel : scenes) {
        INFO(rel);
        Scene s = load_scene(tprobe_test::source_path(rel));
        BakeOptions bo;
        bo.rays = 8;
        if (std::string(rel).find("sparse-world") != std::string::npos) bo.spacing = 24;
        const ProbeVolume v = tprobe_test::bake_resolved(s, bo);
        ExportOptions eo;
        eo.zonal = eo.sh1 = eo.tl2 = eo.sh2 = true;
        ExportStats es;
        AtlasStats as;
        const std::string nvdb_bytes = export_nanovdb_bytes(v, eo, es), atlas_bytes = export_atlas_bytes(v, eo, as);
        rt::AlignedBytes aligned(nvdb_bytes.data(), nvdb_bytes.size());
        rt::Volume vol;
        REQUIRE(vol.load(aligned.data(), aligned.size()) == rt::Status::ok);
        rt::Atlas atlas;
        REQUIRE(atlas.load(atlas_bytes.data(), atlas_bytes.size()) == rt::AtlasStatus::ok);
        std::vector<float> p, n;
        lookups_around(v, 600, p, n);
        CHECK(check_against(nvdb_bytes, TPROBE_RT_KIND_NVDB, vol, p, n) > 100u);
        CHECK(check_against(atlas_bytes, TPROBE_RT_KIND_ATLAS, atlas, p, n) > 100u);
    }
}

TEST_CASE("c api: bad calls and bad files get a status or a black answer from C, never a crash", "[capi]") {
    Scene s = load_scene(tprobe_test::source_path("scenes/cornell-box/cornell-box.json"));
    BakeOptions bo;
    bo.rays = 8;
    const ProbeVolume v = tprobe_test::bake_resolved(s, bo);
    std::vector<float> p, n;
    lookups_around(v, 200, p, n);
    ExportStats es;
    AtlasStats as;
    const std::string missing = tprobe_test::source_path("tests/c/no such file.nvdb");
    for (const std::string& bytes : {export_nanovdb_bytes(v, ExportOptions{}, es), export_atlas_bytes(v, ExportOptions{}, as)}) {
        const char* first = nullptr;
        const int failed = capi_check_bad_input(missing.c_str(), bytes.data(), bytes.size(), p.data(), n.data(), p.size() / 3, &first);
        INFO("first failed check: " << first);
        CHECK(failed == 0);
    }
}

TEST_CASE("c api: Python's ctypes reads a volume through libtprobe_rt with the C++ runtime's bits", "[capi]") {
    Scene s = load_scene(tprobe_test::source_path("scenes/two-rooms/two-rooms.json"));
    BakeOptions bo;
    bo.rays = 8;
    const ProbeVolume v = tprobe_test::bake_resolved(s, bo);
    ExportOptions eo;
    eo.zonal = true;
    ExportStats es;
    const std::string bytes = export_nanovdb_bytes(v, eo, es);
    const std::string dir = tprobe_test::temp_dir("capi_python"), path = dir + "/v.nvdb";
    tprobe_test::write_text(path, bytes);
    rt::AlignedBytes aligned(bytes.data(), bytes.size());
    rt::Volume vol;
    REQUIRE(vol.load(aligned.data(), aligned.size()) == rt::Status::ok);
    std::vector<float> p, n;
    lookups_around(v, 40, p, n);
    // One Python process for every lookup (--stdin): a line "x y z nx ny nz decode" each.
    std::string input, expected;
    int answered = 0;
    for (std::size_t i = 0; i < p.size() / 3; ++i)
        for (int decode : {-1, int(Decode::tz), int(Decode::geomerics)}) {
            char line[256];
            std::snprintf(line, sizeof line, "%.9g %.9g %.9g %.9g %.9g %.9g %d\n", p[3 * i], p[3 * i + 1], p[3 * i + 2], n[3 * i],
                          n[3 * i + 1], n[3 * i + 2], decode);
            input += line;
            rt::SampleOptions o;
            o.decode = decode;
            float rgb[3];
            const bool a = vol.sample(&p[3 * i], &n[3 * i], rgb, o);
            answered += a;
            std::uint32_t bits[3];
            std::memcpy(bits, rgb, sizeof bits);
            std::snprintf(line, sizeof line, "%d %08x %08x %08x\n", a ? 1 : 0, bits[0], bits[1], bits[2]);
            expected += line;
        }
    tprobe_test::write_text(dir + "/points.txt", input);
    const std::string cmd = "python3 " + tprobe_test::source_path("examples/sample_volume.py") + " " + TPROBE_RT_LIBRARY + " " + path +
                            " --stdin --hex < " + dir + "/points.txt 2>&1";
    const tprobe_test::RunResult r = tprobe_test::run_command(cmd);
    CHECK(r.status == 0);
    CHECK(r.output == expected);
    CHECK(answered > 0);
}

TEST_CASE("C API: light-group weights blend a layered .nvdb's and atlas's layers as the C++ headers do, bit for bit", "[capi][layers]") {
    BakeOptions o;
    o.rays = 8;
    o.layers = true;
    const ProbeVolume v = tprobe_test::bake_resolved(tprobe_test::grouped_light_scene(), o); // sun, lamp, spot, environment
    ExportStats es;
    AtlasStats as;
    const std::string nvdb_bytes = export_nanovdb_bytes(v, ExportOptions{}, es), atlas_bytes = export_atlas_bytes(v, ExportOptions{}, as);
    std::vector<float> p, n;
    lookups_around(v, 400, p, n);
    const std::size_t count = p.size() / 3;
    rt::AlignedBytes file(nvdb_bytes.data(), nvdb_bytes.size());
    rt::Volume cpp;
    REQUIRE(cpp.load(file.data(), file.size()) == rt::Status::ok);
    rt::Atlas atlas;
    REQUIRE(atlas.load(atlas_bytes.data(), atlas_bytes.size()) == rt::AtlasStatus::ok);
    const float weights[4] = {0.3f, 0.0f, 2.0f, 1.5f};
    for (const bool is_atlas : {false, true}) {
        const std::string& bytes = is_atlas ? atlas_bytes : nvdb_bytes;
        for (int weight_count : {4, 3, 0}) {
            INFO((is_atlas ? "atlas, " : ".nvdb, ") << weight_count << " weights");
            std::vector<float> rgb(p.size()), many(p.size());
            std::vector<int> answered(count);
            int layers = -1;
            char name[16] = {};
            REQUIRE(capi_sample_layered(bytes.data(), bytes.size(), p.data(), n.data(), count, weights, weight_count, &layers, name,
                                        sizeof name, rgb.data(), answered.data(), many.data()) == TPROBE_RT_OK);
            CHECK(layers == 4);
            CHECK(std::string(name) == "sun");
            rt::SampleOptions so;
            so.layer_weights = weights;
            so.layer_weight_count = weight_count;
            int lit = 0;
            for (std::size_t i = 0; i < count; ++i) {
                float c[3];
                const bool ok = is_atlas ? atlas.sample(&p[3 * i], &n[3 * i], c, so) : cpp.sample(&p[3 * i], &n[3 * i], c, so);
                REQUIRE(ok == (answered[i] != 0));
                REQUIRE(std::memcmp(c, &rgb[3 * i], sizeof c) == 0);
                REQUIRE(std::memcmp(c, &many[3 * i], sizeof c) == 0);
                lit += ok;
            }
            CHECK((weight_count == 3) == (lit == 0)); // 3 weights for 4 layers: no answer anywhere
        }
    }
}
