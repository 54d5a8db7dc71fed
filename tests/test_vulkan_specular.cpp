// The GLSL glossy lookup executed: tests/vulkan/specular_parity.comp runs
// include/tprobe/runtime/runtime_specular.glsl (over runtime.glsl's blend) on a Vulkan device (Mesa's
// lavapipe) over the Cornell box, baked small and exported with every channel in float (two files:
// tl2 + SH L1 + zonal, and sh2 alone), at random points, normals, views (not unit, some behind the
// surface), roughness and F0 (some outside [0, 1], which both sides clamp), with every method
// (-1 and 0 .. kMethodCount - 1, and -1 with use_sh1) and, where the bake has light-group layers,
// two weightings of them; each result is compared with rt::Volume::sample_specular.
//
// The bound, per query: every channel within kRel of the query's largest channel (of either side)
// plus kAbs L, L the mean luma of the lit answers of the file's best method. The two sides differ
// by float rounding (the blend's order, the driver's FMA contraction, division and sqrt), which
// the GGX lobe and the clamps at 0 amplify near grazing views. The second test case shows the bound
// is tight: copies of runtime_specular.glsl with one plausible slip each (kMutations) fail it.
//
// Skips visibly without Vulkan at build time or a device or glslangValidator at run time; with
// TPROBE_REQUIRE_VULKAN=1 it fails instead.
#include "bake_helpers.hpp"
#include "vulkan/harness.hpp"

#include <tprobe/core/specular.hpp>
#include <tprobe/error.hpp>
#include <tprobe/export.hpp>
#include <tprobe/runtime/runtime.hpp>
#include <tprobe/scene.hpp>

#include <catch2/catch.hpp>

#include <cctype>
#include <string>

using namespace tprobe_vk_test;

// runtime_specular.glsl repeats specular.hpp's method numbers and table constants; they must agree
// (no Vulkan needed).
TEST_CASE("glsl: runtime_specular.glsl's constants are specular.hpp's", "[glsl][specular]") {
    const std::string glsl = tprobe_test::read_bytes(tprobe_test::source_path("include/tprobe/runtime/runtime_specular.glsl"));
    auto define = [&](const std::string& name) {
        const std::size_t at = glsl.find("#define " + name + " ");
        INFO(name);
        REQUIRE(at != std::string::npos);
        return std::stod(glsl.substr(at + 9 + name.size()));
    };
    CHECK(define("TPROBE_SPECULAR_METHOD_COUNT") == tprobe::specular::kMethodCount);
    for (int m = 0; m < tprobe::specular::kMethodCount; ++m) {
        std::string name = tprobe::specular::kMethodNames[m]; // "tvector-linear" is TPROBE_SPECULAR_TVECTOR_LINEAR
        for (char& c : name)
            c = c == '-' ? '_' : char(std::toupper(static_cast<unsigned char>(c)));
        CHECK(define("TPROBE_SPECULAR_" + name) == m);
    }
    CHECK(define("TPROBE_SPECULAR_TABLE_SIZE") == tprobe::specular::kTableSize);
    CHECK(define("TPROBE_SPECULAR_ENTRY_FLOATS") * 4 == sizeof(tprobe::specular::TableEntry));
    CHECK(define("TPROBE_SPECULAR_TABLE_FLOATS") == 14.0 * tprobe::specular::kTableSize * tprobe::specular::kTableSize);
    CHECK(float(define("TPROBE_SPECULAR_MIN_COS_VIEW")) == tprobe::specular::kMinCosView);
    CHECK(float(define("TPROBE_SPECULAR_INV_4PI")) == float(0.25 / tprobe::ggx::kPi<double>));
}

#if !defined(TPROBE_HAVE_VULKAN)

TEST_CASE("vulkan specular: runtime_specular.glsl on lavapipe matches rt::Volume::sample_specular", "[vulkan][glsl][specular]") {
    unavailable("built without Vulkan (Debian packages libvulkan-dev, mesa-vulkan-drivers)");
}
TEST_CASE("vulkan specular: parity fails on mutated copies of runtime_specular.glsl", "[vulkan][glsl][specular]") {
    unavailable("built without Vulkan (Debian packages libvulkan-dev, mesa-vulkan-drivers)");
}

#else

#include "vulkan/compute.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <random>
#include <sstream>
#include <vector>

using namespace tprobe;

namespace {

constexpr float kRel = 1e-3f; // of the query's largest channel
constexpr float kAbs = 1e-5f; // of the file's mean luma
constexpr int kQueries = 3000;

// specular_parity.comp's Query (std430).
struct GpuSpecularQuery {
    float p[4], n[4], v[4], f0[4], o[4];
    std::uint32_t f[4];
};
static_assert(sizeof(GpuSpecularQuery) == 96, "specular_parity.comp's Query layout");

struct SpecularQuery {
    float p[3], n[3], view[3], roughness, f0[3];
    rt::SampleOptions o; // specular, use_sh1 and the layer weights are set per pass
};

struct SpecularBaked {
    ProbeVolume vol;
    std::vector<SpecularQuery> queries;
};

// Points in the probe bounds (most), on or near the walls, and just outside; normals random,
// some not unit; views random, an eighth behind the surface (n.wo below zero, which the lobe takes
// as grazing), scaled; roughness and F0 in [-0.1, 1.1]; three in eight with other lookup options.
std::vector<SpecularQuery> make_queries(const Scene& scene, const ProbeVolume& vol, std::uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u01(0.0f, 1.0f);
    Vec3d lo, hi;
    scene.probe_bounds(lo, hi);
    const Vec3f flo{float(lo.x), float(lo.y), float(lo.z)}, ext = Vec3f{float(hi.x), float(hi.y), float(hi.z)} - flo;
    const float h = float(vol.spacing);
    std::vector<SpecularQuery> qs;
    while (qs.size() < std::size_t(kQueries)) {
        SpecularQuery q{};
        Vec3f p = flo + Vec3f{ext.x * u01(rng), ext.y * u01(rng), ext.z * u01(rng)};
        Vec3f n = random_unit(rng);
        const float kind = u01(rng);
        if (kind < 0.3f) { // near a wall of the box: snapped to a face of the bounds, normal inward
            const int axis = int(u01(rng) * 3.0f) % 3;
            const bool low = u01(rng) < 0.5f;
            (&p.x)[axis] = low ? (&flo.x)[axis] + u01(rng) * 0.3f * h : (&flo.x)[axis] + (&ext.x)[axis] - u01(rng) * 0.3f * h;
            if (u01(rng) < 0.7f) {
                n = Vec3f{0, 0, 0};
                (&n.x)[axis] = low ? 1.0f : -1.0f;
            }
        } else if (kind < 0.37f) { // just outside the bounds
            const int axis = int(u01(rng) * 3.0f) % 3;
            (&p.x)[axis] = u01(rng) < 0.5f ? (&flo.x)[axis] - u01(rng) * 2.0f * h : (&flo.x)[axis] + (&ext.x)[axis] + u01(rng) * 2.0f * h;
        }
        Vec3f wo = random_unit(rng);
        if (dot(wo, n) < 0 && u01(rng) < 0.75f) wo = wo * -1.0f;
        const float ns = u01(rng) < 0.2f ? 0.5f + 3.0f * u01(rng) : 1.0f, vs = 0.1f + 5.0f * u01(rng);
        for (int k = 0; k < 3; ++k) {
            q.p[k] = (&p.x)[k], q.n[k] = (&n.x)[k] * ns, q.view[k] = (&wo.x)[k] * vs;
            q.f0[k] = -0.1f + 1.2f * u01(rng);
        }
        q.roughness = -0.1f + 1.2f * u01(rng);
        switch (rng() % 8) {
        case 5:
            q.o.visibility = false;
            break;
        case 6:
            q.o.backface_weight = false;
            break;
        case 7:
            q.o.normal_bias = 0.1f, q.o.backface_floor = 0.5f, q.o.visibility_start = 0.01f, q.o.visibility_end = 0.1f;
            break;
        default:
            break;
        }
        qs.push_back(q);
    }
    return qs;
}

const SpecularBaked& baked() {
    static std::unique_ptr<SpecularBaked> cache;
    if (!cache) {
        auto b = std::make_unique<SpecularBaked>();
        Scene scene = load_scene(tprobe_test::source_path("scenes/cornell-box/cornell-box.json"));
        assign_light_groups(scene);
        BakeOptions o;
        o.rays = 16;
        o.layers = true;
        b->vol = tprobe_test::bake_resolved(scene, o);
        b->queries = make_queries(scene, b->vol, 20261225u);
        cache = std::move(b);
    }
    return *cache;
}

// The two files: every channel in float, tl2 + SH L1 + zonal, and sh2 alone.
std::vector<ExportOptions> exports() {
    ExportOptions a, b;
    a.half = false, a.sh1 = true, a.zonal = true, a.tl2 = true, a.sh2 = false;
    b.half = false, b.sh1 = false, b.zonal = false, b.tl2 = false, b.sh2 = true;
    return {a, b};
}
std::string export_label(const ExportOptions& eo) {
    return eo.sh2 ? "f32 sh2" : "f32 tl2+sh1+zonal";
}

struct SpecularPass {
    int method; // SampleOptions::specular
    bool sh1;
    std::vector<float> layer_weights = {};
};
// Every method and -1 with use_sh1; with layers, -1 and two methods under two weightings.
std::vector<SpecularPass> passes(std::size_t layers) {
    std::vector<SpecularPass> ps;
    for (int m = -1; m < specular::kMethodCount; ++m)
        ps.push_back({m, false});
    ps.push_back({-1, true});
    if (layers > 0 && layers <= 8)
        for (const float w : {0.4f, 2.5f})
            for (int m : {-1, int(specular::Method::tvector), int(specular::Method::sh1_dominant)})
                ps.push_back({m, false, std::vector<float>(layers, w)});
    return ps;
}

// specular::specular_table() flattened as runtime_specular.glsl reads it: 14 floats per entry in
// TableEntry's field order, entry (nv i, roughness j) at j * kTableSize + i.
std::vector<float> flattened_table() {
    const std::vector<specular::TableEntry>& t = specular::specular_table();
    std::vector<float> out;
    out.reserve(t.size() * 14);
    for (const specular::TableEntry& e : t) {
        for (const specular::Moments* m : {&e.a, &e.b})
            for (float x : {m->m0, m->m1x, m->m1z, m->qxx, m->qyy, m->qxz})
                out.push_back(x);
        out.push_back(e.diffuse_a);
        out.push_back(e.diffuse_b);
    }
    return out;
}

struct SpecularAgreement {
    std::uint64_t queries = 0, values = 0, lit = 0, beyond = 0; // lookups, channels, non-zero on either side, beyond
    std::uint64_t answered_both = 0, answered_one = 0;          // lookups lit on both sides, on one only
    float max_rel = 0;                                          // max |gpu - cpu| / the query's largest channel
    float max_rel_lit = 0;                                      // the same over lookups whose largest channel is >= 1% of L
    float worst_excess = 0;                                     // max |gpu - cpu| / bound
    std::string worst;
};
struct SpecularRun {
    SpecularAgreement all;
};

struct Timing {
    double pipeline = 0, dispatch = 0, cpu = 0;
};

// Compiles specular_parity.comp (include paths: `first` if not empty, include/, NanoVDB's).
std::vector<std::uint32_t> compile_specular(const std::string& work, const std::string& first, std::string& log) {
    const std::string out = work + "/specular.spv", txt = work + "/glslang.txt";
    std::string cmd = "glslangValidator -V";
    if (!first.empty()) cmd += " -I" + first;
    cmd += " -I" + tprobe_test::source_path("include") + " -I/usr/include/nanovdb " +
           tprobe_test::source_path("tests/vulkan/specular_parity.comp") + " -o " + out + " >" + txt + " 2>&1";
    std::filesystem::remove(out);
    const int rc = std::system(cmd.c_str());
    log = tprobe_test::read_bytes(txt);
    if (rc != 0) return {};
    const std::string bytes = tprobe_test::read_bytes(out);
    std::vector<std::uint32_t> words(bytes.size() / 4);
    std::memcpy(words.data(), bytes.data(), words.size() * 4);
    return words;
}

// The shader compiled into a pipeline, with runtime_specular.glsl replaced by `text` if not empty.
std::unique_ptr<tprobe_vk::Program> specular_program(tprobe_vk::Device& dev, const std::string& work, const std::string& text,
                                                     Timing& time) {
    std::string first;
    if (!text.empty()) {
        namespace fs = std::filesystem;
        first = work + "/shadow";
        const fs::path to = fs::path(first) / "tprobe" / "runtime";
        fs::create_directories(to);
        fs::copy(tprobe_test::source_path("include/tprobe/runtime"), to,
                 fs::copy_options::overwrite_existing | fs::copy_options::recursive);
        tprobe_test::write_text((to / "runtime_specular.glsl").string(), text);
    }
    std::string log;
    const std::vector<std::uint32_t> spirv = compile_specular(work, first, log);
    INFO("glslangValidator: " << log);
    REQUIRE(!spirv.empty());
    const auto t0 = std::chrono::steady_clock::now();
    auto program = std::make_unique<tprobe_vk::Program>(dev, spirv);
    time.pipeline += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return program;
}

// Runs `program` over the volume exported with `eo`, for every pass and each of `mutants`, and
// compares every result with rt::Volume::sample_specular; runs[m] gets mutant m's.
void compare_specular(tprobe_vk::Device& dev, tprobe_vk::Program& program, const ExportOptions& eo,
                      const std::vector<std::uint32_t>& mutants, std::vector<SpecularRun>& runs, Timing& time,
                      std::size_t query_limit = std::size_t(-1)) {
    const SpecularBaked& b = baked();
    ExportStats es;
    const std::string bytes = export_nanovdb_bytes(b.vol, eo, es);
    rt::AlignedBytes file(bytes.data(), bytes.size());
    rt::Volume rv;
    REQUIRE(rv.load(file.data(), file.size()) == rt::Status::ok);
    rt::FileHeader fh;
    std::memcpy(&fh, file.data(), sizeof fh);
    const std::vector<SpecularPass> ps = passes(std::size_t(rv.layer_count()));
    const std::size_t nq = std::min(b.queries.size(), query_limit), np = ps.size();
    const std::vector<float> table = flattened_table();
    REQUIRE(table.size() == std::size_t(specular::kTableSize) * specular::kTableSize * 14);

    RunBuffers buf(dev);
    buf.grid = upload_grid(dev, file.data(), fh);
    // The table, then the queries (specular_parity.comp's Queries block).
    buf.queries = dev.create_buffer(table.size() * 4 + nq * sizeof(GpuSpecularQuery));
    std::memcpy(buf.queries.mapped, table.data(), table.size() * 4);
    auto* gq = reinterpret_cast<GpuSpecularQuery*>(static_cast<unsigned char*>(buf.queries.mapped) + table.size() * 4);
    for (std::size_t i = 0; i < nq; ++i) {
        const SpecularQuery& q = b.queries[i];
        gq[i] = GpuSpecularQuery{{q.p[0], q.p[1], q.p[2], 0},
                                 {q.n[0], q.n[1], q.n[2], 0},
                                 {q.view[0], q.view[1], q.view[2], q.roughness},
                                 {q.f0[0], q.f0[1], q.f0[2], 0},
                                 {q.o.normal_bias, q.o.backface_floor, q.o.visibility_start, q.o.visibility_end},
                                 {q.o.backface_weight ? 1u : 0u, q.o.visibility ? 1u : 0u, 0, 0}};
    }
    buf.results = dev.create_buffer(nq * np * mutants.size() * 16);
    const std::vector<tprobe_vk::Dispatch> ds = parity_dispatches(
        nq, np, mutants,
        [&](std::size_t k) {
            return std::vector<std::uint32_t>{std::uint32_t(ps[k].method), ps[k].sh1 ? 1u : 0u};
        },
        [&](std::size_t k) -> const std::vector<float>& { return ps[k].layer_weights; });
    auto t0 = std::chrono::steady_clock::now();
    program.run(buf.grid, buf.queries, buf.results, ds);
    time.dispatch += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const float* gpu = static_cast<const float*>(buf.results.mapped);

    t0 = std::chrono::steady_clock::now();
    std::vector<float> cpu(nq * np * 3);
    double lsum = 0;
    std::size_t lcount = 0;
    for (std::size_t k = 0; k < np; ++k)
        for (std::size_t i = 0; i < nq; ++i) {
            const SpecularQuery& q = b.queries[i];
            rt::SampleOptions o = q.o;
            o.specular = ps[k].method;
            o.use_sh1 = ps[k].sh1;
            o.layer_weights = ps[k].layer_weights.data();
            o.layer_weight_count = int(ps[k].layer_weights.size());
            float* c = &cpu[3 * (k * nq + i)];
            rv.sample_specular(q.p, q.n, q.view, q.roughness, q.f0, c, o);
            if (k == 0 && c[0] + c[1] + c[2] > 0) lsum += (c[0] + c[1] + c[2]) / 3.0, ++lcount;
        }
    time.cpu += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    REQUIRE(lcount > nq / 4);
    const float L = float(lsum / double(lcount));

    for (std::size_t m = 0; m < mutants.size(); ++m) {
        SpecularAgreement& a = runs[m].all;
        for (std::size_t k = 0; k < np; ++k)
            for (std::size_t i = 0; i < nq; ++i) {
                const float* g = gpu + 4 * ((m * np + k) * nq + i);
                const float* c = &cpu[3 * (k * nq + i)];
                float big = 0;
                for (int ch = 0; ch < 3; ++ch)
                    big = std::max(big, std::max(std::fabs(g[ch]), std::fabs(c[ch])));
                const bool glit = g[0] + g[1] + g[2] > 0, clit = c[0] + c[1] + c[2] > 0;
                ++a.queries;
                if (glit && clit) ++a.answered_both;
                if (glit != clit) ++a.answered_one;
                const float bound = kRel * big + kAbs * L;
                bool beyond = false;
                for (int ch = 0; ch < 3; ++ch) {
                    const float diff = std::fabs(g[ch] - c[ch]);
                    ++a.values;
                    if (std::max(std::fabs(g[ch]), std::fabs(c[ch])) > 0) ++a.lit;
                    if (big > 0) a.max_rel = std::max(a.max_rel, diff / big);
                    if (big >= 0.01f * L) a.max_rel_lit = std::max(a.max_rel_lit, diff / big);
                    float excess = diff / bound;
                    if (!(diff <= bound)) ++a.beyond, beyond = true, excess = std::isnan(excess) ? INFINITY : excess;
                    if (excess > a.worst_excess) {
                        a.worst_excess = excess;
                        const SpecularQuery& q = b.queries[i];
                        std::ostringstream w;
                        w.precision(9);
                        w << "[" << export_label(eo) << "] method " << ps[k].method << " use_sh1 " << ps[k].sh1 << " layers "
                          << ps[k].layer_weights.size() << ", query " << i << " p (" << q.p[0] << ", " << q.p[1] << ", " << q.p[2]
                          << ") n (" << q.n[0] << ", " << q.n[1] << ", " << q.n[2] << ") view (" << q.view[0] << ", " << q.view[1] << ", "
                          << q.view[2] << ") roughness " << q.roughness << " f0 (" << q.f0[0] << ", " << q.f0[1] << ", " << q.f0[2]
                          << "): channel " << ch << " gpu " << g[ch] << " cpu " << c[ch] << " (" << excess << " x the bound; L " << L
                          << ")";
                        a.worst = w.str();
                    }
                }
                (void)beyond;
            }
    }
}

std::string device_label(const tprobe_vk::Device& dev) {
    return dev.name() + " (driver " + dev.driver() + ")";
}

// Slips a port could make, each planted alone (harness.hpp's Mutation): a constant off by 0.3%,
// the table's half-texel offset, one of the table's fields read from the next slot, an SH L2 index.
const Mutation kMutations[] = {
    {"1/(4 pi) times 1.003", "#define TPROBE_SPECULAR_INV_4PI 0.07957747154594766788", "0.07957747154594766788", "0.0798162039"},
    {"table lookup: half-texel offset 0.5 as 0.45", "float s = x * float(TPROBE_SPECULAR_TABLE_SIZE) - 0.5;", "0.5", "0.45"},
    {"table fields: a.qxx read from a.qyy's slot", "e.a.qxx = r[3], e.a.qyy", "r[3]", "r[4]"},
    {"GGX Lambda: (sqrt - 1) / 2 as / 2.01", "return (sqrt(1.0 + alpha * alpha * t2) - 1.0) / 2.0;", "2.0", "2.01"},
    {"SH L2 polynomial: zz from c[6] as c[8]", "zz = 2.0 * yb * c[6];", "c[6]", "c[8]"},
};
constexpr int kMutationCount = int(sizeof kMutations / sizeof kMutations[0]);

} // namespace

TEST_CASE("vulkan specular: runtime_specular.glsl on lavapipe matches rt::Volume::sample_specular", "[vulkan][glsl][specular]") {
    tprobe_vk::Device* dev = nullptr;
    if (!ready(dev)) return;
    const auto t0 = std::chrono::steady_clock::now();
    const std::string work = tprobe_test::temp_dir("vulkan-specular");
    Timing time;
    std::vector<SpecularRun> runs(1);
    try {
        const auto program = specular_program(*dev, work, "", time);
        for (const ExportOptions& eo : exports())
            compare_specular(*dev, *program, eo, {0}, runs, time);
    } catch (const tprobe_vk::Error& e) {
        FAIL("Vulkan: " << e.what());
    }
    const SpecularAgreement& a = runs[0].all;
    std::printf("vulkan specular parity on %s: %llu lookups, %llu channels (%llu lit), %llu beyond the bound (|gpu - cpu| <= %g x the "
                "query's largest channel + %g L); lit on both sides %llu, on one only %llu; max |gpu - cpu| / largest %.3g (%.3g where the "
                "largest is >= 1%% of L), "
                "worst %.3g of the bound; pipeline %.2f s, dispatches %.2f s, C++ %.2f s, total %.1f s\n",
                device_label(*dev).c_str(), (unsigned long long)a.queries, (unsigned long long)a.values, (unsigned long long)a.lit,
                (unsigned long long)a.beyond, double(kRel), double(kAbs), (unsigned long long)a.answered_both,
                (unsigned long long)a.answered_one, double(a.max_rel), double(a.max_rel_lit), double(a.worst_excess), time.pipeline,
                time.dispatch, time.cpu, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    std::fflush(stdout);
    INFO("device " << device_label(*dev) << "; worst: " << a.worst);
    CHECK(a.queries >= std::uint64_t(2 * kQueries * (specular::kMethodCount + 2)));
    CHECK(a.answered_both > a.queries / 2);
    CHECK(a.answered_one == 0);
    CHECK(a.beyond == 0);
    std::filesystem::remove_all(work);
}

TEST_CASE("vulkan specular: parity fails on mutated copies of runtime_specular.glsl", "[vulkan][glsl][specular]") {
    tprobe_vk::Device* dev = nullptr;
    if (!ready(dev)) return;
    const auto t0 = std::chrono::steady_clock::now();
    std::string glsl = tprobe_test::read_bytes(tprobe_test::source_path("include/tprobe/runtime/runtime_specular.glsl"));
    for (int k = 0; k < kMutationCount; ++k) {
        const Mutation& m = kMutations[k];
        INFO("mutation " << k + 1 << ", " << m.what << ": its context must occur exactly once in runtime_specular.glsl");
        REQUIRE(plant_mutation(glsl, m, k + 1));
    }
    const std::string work = tprobe_test::temp_dir("vulkan-specular-mutants");
    Timing time;
    std::vector<std::uint32_t> mutants;
    for (int k = 0; k <= kMutationCount; ++k)
        mutants.push_back(std::uint32_t(k));
    std::vector<SpecularRun> runs(mutants.size());
    try {
        const auto program = specular_program(*dev, work, glsl, time);
        for (const ExportOptions& eo : exports())
            compare_specular(*dev, *program, eo, mutants, runs, time, kQueries / 3);
    } catch (const tprobe_vk::Error& e) {
        FAIL("Vulkan: " << e.what());
    }
    std::printf("vulkan specular mutants on %s (pipeline %.2f s, dispatches %.2f s, total %.1f s): channels beyond the bound, of %llu\n",
                device_label(*dev).c_str(), time.pipeline, time.dispatch,
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), (unsigned long long)runs[0].all.values);
    for (std::size_t k = 0; k < runs.size(); ++k) {
        const std::string what = k == 0 ? std::string("(none: the copy as is)") : std::string(kMutations[k - 1].what);
        std::printf("  %-48s %8llu  max |gpu - cpu| / largest %.3g, worst %.3g x the bound\n", what.c_str(),
                    (unsigned long long)runs[k].all.beyond, double(runs[k].all.max_rel), double(runs[k].all.worst_excess));
    }
    std::fflush(stdout);
    {
        INFO("the unmutated copy, compiled the same way, agrees; worst: " << runs[0].all.worst);
        CHECK(runs[0].all.beyond == 0);
    }
    for (int k = 1; k <= kMutationCount; ++k) {
        INFO("mutation " << k << ", " << kMutations[k - 1].what << ", must fail the bound");
        CHECK(runs[std::size_t(k)].all.beyond > 0);
    }
    std::filesystem::remove_all(work);
}
#endif
