// The GLSL runtime executed: tests/vulkan/parity.comp runs include/tprobe/runtime/runtime.glsl on
// a Vulkan device (Mesa's lavapipe, a CPU driver built on LLVM; scripts/setup.sh installs it) over
// exported volumes and 3000 points and normals per scene, and every result is compared with
// tprobe::rt::Volume::sample (runtime.hpp): two shipped scenes (two-rooms, one level; the
// courtyard, three), every combination of ExportOptions' flags (half, zonal, sh1, tl2, sh2), every decode (-1 and 0 .. kDecodeCount - 1)
// with use_sh1 both ways, and each decode written as the file's own.
//
// The bound, per channel: |gpu - cpu| <= kRel max(|gpu|, |cpu|) + kAbs L, L the volume's mean
// luma over the lit points. The two sides differ by float rounding only: the driver may contract
// a * b + c into an FMA, evaluates pow, inversesqrt and division its own way, the shader folds
// constants such as 2 pi / 3 * Y1 into one, and it blends T[k] / w per level where the C++ runtime
// normalises the weights first. On lavapipe (Mesa 22.3, LLVM 15) the largest difference is 0.12
// of the bound (the table printed on stdout gives it per precision, representation and decode).
// The second test case shows the bound is tight: copies of runtime.glsl (kMutations), each with one
// constant off by 1e-4 relative (arithmetic) or 1% (thresholds, fade bands) or one index off, all
// fail it.
//
// Skips visibly (WARN "SKIPPED") without the Vulkan loader and headers at build time, or a device
// or glslangValidator at run time; with TPROBE_REQUIRE_VULKAN=1 in the environment it fails
// instead. Lavapipe runs under ASan + UBSan too (scripts/sanitize.sh, leak detection off there).
#include "bake_helpers.hpp"
#include "vulkan/harness.hpp"

#include <tprobe/error.hpp>
#include <tprobe/export.hpp>
#include <tprobe/runtime/runtime.hpp>
#include <tprobe/scene.hpp>

#include <catch2/catch.hpp>

#include <cstdlib>
#include <string>

using namespace tprobe_vk_test;

#if !defined(TPROBE_HAVE_VULKAN)

TEST_CASE("vulkan: runtime.glsl on lavapipe matches the C++ runtime", "[vulkan][glsl]") {
    unavailable("built without Vulkan (Debian packages libvulkan-dev, mesa-vulkan-drivers)");
}
TEST_CASE("vulkan: runtime.glsl and runtime.hlsl with light-group weights match the C++ runtime", "[vulkan][glsl][hlsl][layers]") {
    unavailable("built without Vulkan (Debian packages libvulkan-dev, mesa-vulkan-drivers)");
}
TEST_CASE("vulkan: parity fails on mutated copies of runtime.glsl", "[vulkan][glsl]") {
    unavailable("built without Vulkan (Debian packages libvulkan-dev, mesa-vulkan-drivers)");
}
TEST_CASE("vulkan: runtime.hlsl through glslang's HLSL front end on lavapipe matches the C++ runtime", "[vulkan][hlsl]") {
    unavailable("built without Vulkan (Debian packages libvulkan-dev, mesa-vulkan-drivers)");
}
TEST_CASE("vulkan: parity fails on mutated copies of runtime.hlsl", "[vulkan][hlsl]") {
    unavailable("built without Vulkan (Debian packages libvulkan-dev, mesa-vulkan-drivers)");
}

#else

#include "vulkan/compute.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <memory>
#include <random>
#include <sstream>
#include <vector>

using namespace tprobe;

namespace {

// ExportOptions' channel and precision flags: every combination of them is exported.
const std::vector<bool ExportOptions::*> kFlags = {&ExportOptions::half, &ExportOptions::zonal, &ExportOptions::sh1, &ExportOptions::tl2,
                                                   &ExportOptions::sh2};
const std::vector<const char*> kFlagNames = {"half", "zonal", "sh1", "tl2", "sh2"};
const int kFlagCount = int(kFlags.size());

constexpr float kRel = 1e-5f; // of max(|gpu|, |cpu|)
constexpr float kAbs = 1e-5f; // of the volume's mean luma

struct SceneCase {
    const char* path;
    std::uint32_t rays;
    int min_levels;
};
const SceneCase kScenes[] = {{"scenes/two-rooms/two-rooms.json", 16, 1}, {"scenes/sky-courtyard/sky-courtyard.json", 8, 2}};
constexpr int kPointsPerScene = 3000;

// Deterministic points: on or near the scene's surfaces (area-weighted triangles, up to half a
// spacing in front and a little behind, half with the face normal, half with a random one), in the
// air inside the probe bounds, just outside the bounds (within two coarsest spacings), far outside
// (black) and at huge coordinates; half of them with other lookup options (visibility or backface
// weight off, other bias, floor and fade band).
std::vector<Query> make_queries(const Scene& scene, const ProbeVolume& vol, std::uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u01(0.0f, 1.0f);
    Vec3d lo, hi;
    scene.probe_bounds(lo, hi);
    const Vec3f flo{float(lo.x), float(lo.y), float(lo.z)}, fhi{float(hi.x), float(hi.y), float(hi.z)};
    const Vec3f ext = fhi - flo;
    const float h = float(vol.spacing), hc = float(vol.spacing_at(vol.levels - 1));
    auto inside = [&](const Vec3f& p) {
        return p.x >= flo.x && p.y >= flo.y && p.z >= flo.z && p.x <= fhi.x && p.y <= fhi.y && p.z <= fhi.z;
    };
    std::vector<double> area(scene.triangle_count());
    for (std::size_t t = 0; t < area.size(); ++t) {
        const Vec3f a = scene.positions[scene.indices[3 * t]], b = scene.positions[scene.indices[3 * t + 1]],
                    c = scene.positions[scene.indices[3 * t + 2]];
        area[t] = (t ? area[t - 1] : 0.0) + 0.5 * double(length(cross(b - a, c - a)));
    }
    std::vector<Query> qs;
    qs.reserve(kPointsPerScene);
    while (qs.size() < std::size_t(kPointsPerScene)) {
        Query q{};
        Vec3f p, n = random_unit(rng);
        const float kind = u01(rng);
        if (kind < 0.45f) { // on or near a surface
            const double at = double(u01(rng)) * area.back();
            const std::size_t t = std::size_t(std::lower_bound(area.begin(), area.end(), at) - area.begin());
            const Vec3f a = scene.positions[scene.indices[3 * t]], b = scene.positions[scene.indices[3 * t + 1]],
                        c = scene.positions[scene.indices[3 * t + 2]];
            float s = u01(rng), r = u01(rng);
            if (s + r > 1.0f) s = 1.0f - s, r = 1.0f - r;
            const Vec3f fn = normalize(cross(b - a, c - a));
            const float off = u01(rng) < 0.2f ? 0.0f : (u01(rng) * 0.55f - 0.05f) * h;
            p = a + (b - a) * s + (c - a) * r + fn * off;
            if (u01(rng) < 0.5f) n = u01(rng) < 0.9f ? fn : fn * -1.0f;
            q.kind = off == 0.0f ? "on surface" : "near surface";
            if (!inside(p)) continue;
        } else if (kind < 0.85f) { // in the bounds
            p = flo + Vec3f{ext.x * u01(rng), ext.y * u01(rng), ext.z * u01(rng)};
            q.kind = "in bounds";
        } else if (kind < 0.95f) { // just outside a face of the bounds
            p = flo + Vec3f{ext.x * u01(rng), ext.y * u01(rng), ext.z * u01(rng)};
            const int axis = int(u01(rng) * 3.0f) % 3;
            const float d = u01(rng) * 2.0f * hc;
            if (u01(rng) < 0.5f)
                (&p.x)[axis] = (&flo.x)[axis] - d;
            else
                (&p.x)[axis] = (&fhi.x)[axis] + d;
            q.kind = "just outside";
        } else { // far outside
            p = flo + Vec3f{ext.x * u01(rng), ext.y * u01(rng), ext.z * u01(rng)};
            const int axis = int(u01(rng) * 3.0f) % 3; // beyond the reach of the coarsest level's outermost probes
            const float d = 3.0f * hc + (&ext.x)[axis] * (0.5f + u01(rng));
            if (u01(rng) < 0.5f)
                (&p.x)[axis] = (&flo.x)[axis] - d;
            else
                (&p.x)[axis] = (&fhi.x)[axis] + d;
            q.kind = "far outside";
        }
        for (int k = 0; k < 3; ++k)
            q.p[k] = (&p.x)[k], q.n[k] = (&n.x)[k];
        switch (rng() % 8) {
        case 4:
            q.o.visibility = false;
            break;
        case 5:
            q.o.backface_weight = false;
            break;
        case 6:
            q.o.visibility = false, q.o.backface_weight = false;
            break;
        case 7:
            q.o.normal_bias = 0.1f, q.o.backface_floor = 0.5f, q.o.visibility_start = 0.01f, q.o.visibility_end = 0.1f;
            break;
        default:
            break; // the defaults
        }
        qs.push_back(q);
    }
    // The last six at huge coordinates: the C++ runtime refuses lattice coordinates beyond 2^29
    // (black); runtime.glsl has no such guard and relies on the driver's float to int conversion.
    const float huge[6] = {1e9f, -3e9f, 1e12f, -1e20f, 3e38f, -3e38f};
    for (int k = 0; k < 6; ++k) {
        Query& q = qs[qs.size() - 6 + std::size_t(k)];
        q.p[k % 3] = huge[k];
        q.kind = "far outside";
    }
    return qs;
}

const Baked& baked(int s) {
    static std::unique_ptr<Baked> cache[sizeof kScenes / sizeof kScenes[0]];
    if (!cache[s]) {
        auto b = std::make_unique<Baked>();
        b->scene = load_scene(tprobe_test::source_path(kScenes[s].path));
        // With light-group layers (recording them changes no payload bit): two-rooms' point light
        // apart from its panel, the courtyard's sun and sky.
        if (s == 0) b->scene.lights[0].group = "lamp";
        assign_light_groups(b->scene);
        BakeOptions o;
        o.rays = kScenes[s].rays;
        o.layers = true;
        b->vol = tprobe_test::bake_resolved(b->scene, o);
        REQUIRE(b->vol.layer_names.size() == 2);
        b->queries = make_queries(b->scene, b->vol, 20240611u + std::uint32_t(s));
        cache[s] = std::move(b);
    }
    return *cache[s];
}

// The parity shader's language: parity.comp over runtime.glsl, or parity.hlsl over runtime.hlsl
// through glslang's HLSL front end.
enum class Language { glsl, hlsl };
// The file a mutated copy replaces: runtime.glsl, or for HLSL the GLSL names runtime.hlsl maps.
const char* runtime_file(Language lang) {
    return lang == Language::glsl ? "runtime.glsl" : "runtime_glsl_names.hlsl";
}

// The runtime folder copied to `dir` with runtime_file(lang)'s text replaced by `text`, as the
// include the parity shader finds first.
void shadow_runtime(const std::string& dir, Language lang, const std::string& text) {
    namespace fs = std::filesystem;
    const fs::path to = fs::path(dir) / "tprobe" / "runtime";
    fs::create_directories(to);
    fs::copy(tprobe_test::source_path("include/tprobe/runtime"), to, fs::copy_options::overwrite_existing | fs::copy_options::recursive);
    tprobe_test::write_text((to / runtime_file(lang)).string(), text);
}

// Compiles the parity shader with glslangValidator (include paths: `first` if not empty, then
// include/, then NanoVDB's). Empty result with the compiler's output in `log` on failure.
std::vector<std::uint32_t> compile_parity(const std::string& work, const std::string& first, std::string& log, Language lang) {
    const std::string out = work + "/parity.spv", txt = work + "/glslang.txt";
    std::string cmd = lang == Language::glsl ? "glslangValidator -V" : "glslangValidator -D -V -S comp -e main";
    if (!first.empty()) cmd += " -I" + first;
    cmd += " -I" + tprobe_test::source_path("include") + " -I" +
           (lang == Language::glsl ? "/usr/include/nanovdb" : tprobe_test::hlsl_pnanovdb_dir(work)) + " " +
           tprobe_test::source_path(lang == Language::glsl ? "tests/vulkan/parity.comp" : "tests/vulkan/parity.hlsl") + " -o " + out +
           " >" + txt + " 2>&1";
    std::filesystem::remove(out);
    const int rc = std::system(cmd.c_str());
    log = tprobe_test::read_bytes(txt);
    if (rc != 0) return {};
    const std::string bytes = tprobe_test::read_bytes(out);
    std::vector<std::uint32_t> words(bytes.size() / 4);
    std::memcpy(words.data(), bytes.data(), words.size() * 4);
    return words;
}

std::string decode_label(int d) {
    return d < 0 ? "own" : decode_name(Decode(d));
}

std::string flags_label(const ExportOptions& eo) {
    std::string s;
    for (int f = 0; f < kFlagCount; ++f)
        if (eo.*kFlags[f]) s += (s.empty() ? "" : "+") + std::string(kFlagNames[f]);
    return s.empty() ? "none" : s;
}

// Float ulps between two non-negative floats (the runtime clamps every channel at 0).

struct Agreement {
    std::uint64_t values = 0, lit = 0, beyond = 0; // channels compared, non-zero on either side, beyond the bound
    float max_abs_l = 0;                           // max |gpu - cpu| / L
    float max_rel = 0;                             // max |gpu - cpu| / max(|gpu|, |cpu|) over channels of at least 1% of L
    std::int64_t max_ulps = 0;                     // over the same channels
    float worst_excess = 0;                        // max |gpu - cpu| / bound
    std::string worst;                             // that channel
    void merge(const Agreement& o) {
        values += o.values, lit += o.lit, beyond += o.beyond;
        max_abs_l = std::max(max_abs_l, o.max_abs_l), max_rel = std::max(max_rel, o.max_rel), max_ulps = std::max(max_ulps, o.max_ulps);
        if (o.worst_excess > worst_excess || (o.worst_excess == worst_excess && worst.empty()))
            worst_excess = o.worst_excess, worst = o.worst;
    }
};

struct Run {
    std::map<std::string, Agreement> rows; // "precision representation decode"
    Agreement all;
    std::uint64_t outside_lit = 0; // far-outside points lit on either side
};

// Every combination of ExportOptions' flags (kFlags); under the sanitizers (scripts/sanitize.sh sets TPROBE_SANITIZED,
// where a lookup costs several times as much) every fourth, none and all among them: the plain run
// has compared them all, and the sanitizers look for memory and UB errors, which the same code
// paths show on fewer combinations.
std::vector<ExportOptions> all_exports() {
    const bool sanitized = std::getenv("TPROBE_SANITIZED") != nullptr;
    std::vector<ExportOptions> v;
    for (unsigned m = 0; m < (1u << kFlagCount); ++m) {
        if (sanitized && m % 4 != 0 && m != (1u << kFlagCount) - 1) continue;
        ExportOptions eo;
        for (int f = 0; f < kFlagCount; ++f)
            eo.*kFlags[f] = (m >> f) & 1u;
        v.push_back(eo);
    }
    return v;
}

struct Timing {
    double pipeline = 0, dispatch = 0, cpu = 0;
};

// Runs `program` over scene s exported with `eo`, for every pass and each of `mutants` (0: the
// shader as included), and compares every result with rt::Volume::sample; runs[m] gets mutant m's.
// `query_limit` takes the first queries only (a random subset of the kinds, without the huge
// coordinates at the end).
void compare_volume(tprobe_vk::Device& dev, tprobe_vk::Program& program, int s, const ExportOptions& eo, const std::vector<Pass>& passes,
                    const std::vector<std::uint32_t>& mutants, std::vector<Run>& runs, Timing& time,
                    std::size_t query_limit = std::size_t(-1)) {
    const Baked& b = baked(s);
    ExportStats es;
    const std::string bytes = export_nanovdb_bytes(b.vol, eo, es);
    rt::AlignedBytes file(bytes.data(), bytes.size()); // 32-byte aligned, as rt::Volume requires
    rt::Volume rv;
    REQUIRE(rv.load(file.data(), file.size()) == rt::Status::ok);
    REQUIRE(rv.levels() >= kScenes[s].min_levels);
    rt::FileHeader fh;
    std::memcpy(&fh, file.data(), sizeof fh);
    const std::size_t nq = std::min(b.queries.size(), query_limit), np = passes.size();

    RunBuffers buf(dev);
    buf.grid = upload_grid(dev, file.data(), fh);
    buf.queries = dev.create_buffer(nq * sizeof(GpuQuery));
    auto* gq = static_cast<GpuQuery*>(buf.queries.mapped);
    for (std::size_t i = 0; i < nq; ++i) {
        const Query& q = b.queries[i];
        gq[i] = to_gpu(q);
    }
    buf.results = dev.create_buffer(nq * np * mutants.size() * 16);
    const std::vector<tprobe_vk::Dispatch> ds = parity_dispatches(
        nq, np, mutants,
        [&](std::size_t k) {
            return std::vector<std::uint32_t>{std::uint32_t(passes[k].decode), passes[k].sh1 ? 1u : 0u};
        },
        [&](std::size_t k) -> const std::vector<float>& { return passes[k].layer_weights; });
    auto t0 = std::chrono::steady_clock::now();
    program.run(buf.grid, buf.queries, buf.results, ds);
    time.dispatch += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const float* gpu = static_cast<const float*>(buf.results.mapped);

    // L: the mean luma of the C++ results of the first pass over the lit points.
    t0 = std::chrono::steady_clock::now();
    double lsum = 0;
    std::size_t lcount = 0;
    std::vector<std::array<float, 3>> cpu(nq * np);
    for (std::size_t k = 0; k < np; ++k)
        for (std::size_t i = 0; i < nq; ++i) {
            rt::SampleOptions o = b.queries[i].o;
            o.decode = passes[k].decode;
            o.use_sh1 = passes[k].sh1;
            o.layer_weights = passes[k].layer_weights.data();
            o.layer_weight_count = int(passes[k].layer_weights.size());
            rv.sample(b.queries[i].p, b.queries[i].n, cpu[k * nq + i].data(), o);
            const auto& c = cpu[k * nq + i];
            if (k == 0 && c[0] + c[1] + c[2] > 0) lsum += (c[0] + c[1] + c[2]) / 3.0, ++lcount;
        }
    time.cpu += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    REQUIRE(lcount > nq / 4);
    const float L = float(lsum / double(lcount));

    // TPROBE_VK_DUMP=file appends every comparison as CSV (for studying the differences).
    std::FILE* dump = std::getenv("TPROBE_VK_DUMP") ? std::fopen(std::getenv("TPROBE_VK_DUMP"), "a") : nullptr;
    const std::string precision = eo.half ? "half" : "f32", own = eo.decode;
    for (std::size_t m = 0; m < mutants.size(); ++m)
        for (std::size_t k = 0; k < np; ++k) {
            const Pass& pass = passes[k];
            // The representation the runtime evaluates: SH L1 when asked and stored, else the
            // T-vector; with any other stored channel (e.g. zonal) named.
            const bool sh = pass.sh1 && rv.has_sh1();
            std::string rep = sh ? "sh1" : "tvector";
            for (int f = 0; f < kFlagCount; ++f)
                if (eo.*kFlags[f] && std::string(kFlagNames[f]) != "half" && std::string(kFlagNames[f]) != "sh1")
                    rep += std::string("+") + kFlagNames[f];
            // Rows: SH L1 ignores the decode; use_sh1 on a volume without SH L1 is the T-vector's row.
            const std::string dec = sh ? "(any decode)" : pass.decode < 0 && !own.empty() ? "own=" + own : decode_label(pass.decode);
            Agreement& row = runs[m].rows[precision + " " + rep + " " + dec];
            Agreement a;
            for (std::size_t i = 0; i < nq; ++i) {
                const float* g = gpu + 4 * ((m * np + k) * nq + i);
                const auto& c = cpu[k * nq + i];
                const Query& q = b.queries[i];
                if (std::string(q.kind) == "far outside" && (c[0] + c[1] + c[2] > 0 || g[0] + g[1] + g[2] > 0)) ++runs[m].outside_lit;
                if (dump)
                    std::fprintf(dump, "%u,%d,%s,%d,%d,%zu,%s,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%d,%d,%g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g\n",
                                 mutants[m], s, flags_label(eo).c_str(), pass.decode, int(pass.sh1), i, q.kind, q.p[0], q.p[1], q.p[2],
                                 q.n[0], q.n[1], q.n[2], int(q.o.visibility), int(q.o.backface_weight), q.o.normal_bias, g[0], g[1], g[2],
                                 c[0], c[1], c[2], L);
                for (int ch = 0; ch < 3; ++ch) {
                    const float x = g[ch], y = c[ch], big = std::max(std::fabs(x), std::fabs(y));
                    const float diff = std::fabs(x - y);
                    ++a.values;
                    if (big > 0) ++a.lit;
                    a.max_abs_l = std::max(a.max_abs_l, diff / L);
                    if (big >= 0.01f * L) {
                        a.max_rel = std::max(a.max_rel, diff / big);
                        a.max_ulps = std::max(a.max_ulps, ulps(x, y));
                    }
                    const float bound = kRel * big + kAbs * L;
                    float excess = diff / bound;
                    if (!(diff <= bound)) ++a.beyond, excess = std::isnan(excess) ? INFINITY : excess; // NaN counts as beyond
                    if (excess > a.worst_excess) {
                        a.worst_excess = excess;
                        std::ostringstream w;
                        w.precision(9);
                        w << kScenes[s].path << " [" << flags_label(eo) << (own.empty() ? "" : ", file decode " + own) << "] decode "
                          << decode_label(pass.decode) << " use_sh1 " << pass.sh1 << ", query " << i << " (" << q.kind << ") p (" << q.p[0]
                          << ", " << q.p[1] << ", " << q.p[2] << ") n (" << q.n[0] << ", " << q.n[1] << ", " << q.n[2] << ") visibility "
                          << q.o.visibility << " backface " << q.o.backface_weight << " bias " << q.o.normal_bias << ": channel " << ch
                          << " gpu " << x << " cpu " << y << " (" << excess << " x the bound; L " << L << ")";
                        a.worst = w.str();
                    }
                }
            }
            row.merge(a);
            runs[m].all.merge(a);
        }
    if (dump) std::fclose(dump);
}

// The parity shader compiled (with runtime_file(lang) replaced by `text` when it is not empty)
// into a pipeline. A compile failure fails the test with glslangValidator's output.
std::unique_ptr<tprobe_vk::Program> parity_program(tprobe_vk::Device& dev, const std::string& work, const std::string& text, Timing& time,
                                                   Language lang = Language::glsl) {
    std::string first;
    if (!text.empty()) {
        first = work + "/shadow";
        shadow_runtime(first, lang, text);
    }
    std::string log;
    const std::vector<std::uint32_t> spirv = compile_parity(work, first, log, lang);
    INFO("glslangValidator: " << log);
    REQUIRE(!spirv.empty());
    const auto t0 = std::chrono::steady_clock::now();
    auto program = std::make_unique<tprobe_vk::Program>(dev, spirv);
    time.pipeline += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return program;
}

std::string device_label(const tprobe_vk::Device& dev) {
    return dev.name() + " (driver " + dev.driver() + ")";
}

void print_report(const std::string& device, const Run& run, const Timing& t, double seconds) {
    std::printf(
        "vulkan parity on %s: %llu channels (%llu lit), %llu beyond the bound (|gpu - cpu| <= %g max(|gpu|, |cpu|) + %g L); "
        "max |gpu - cpu| / L %.3g, max relative %.3g (%lld ulps) over channels >= 1%% of L, worst %.3g of the bound; pipeline %.2f s, "
        "dispatches %.2f s, C++ samples %.2f s, total %.1f s\n",
        device.c_str(), (unsigned long long)run.all.values, (unsigned long long)run.all.lit, (unsigned long long)run.all.beyond,
        double(kRel), double(kAbs), double(run.all.max_abs_l), double(run.all.max_rel), (long long)run.all.max_ulps,
        double(run.all.worst_excess), t.pipeline, t.dispatch, t.cpu, seconds);
    std::printf("  %-44s %8s %8s %9s %9s %5s %8s %6s\n", "precision representation decode", "channels", "lit", "max d/L", "max rel", "ulps",
                "of bound", "beyond");
    for (const auto& [key, a] : run.rows)
        std::printf("  %-44s %8llu %8llu %9.3g %9.3g %5lld %8.3g %6llu\n", key.c_str(), (unsigned long long)a.values,
                    (unsigned long long)a.lit, double(a.max_abs_l), double(a.max_rel), (long long)a.max_ulps, double(a.worst_excess),
                    (unsigned long long)a.beyond);
    std::fflush(stdout);
}

// Mutations of runtime.glsl for the second test case: in `context` (found exactly once in
// runtime.glsl), `right` (its first occurrence there) becomes TPROBE_MUTANT(k, wrong, right), so
// mutant k's dispatches compute `wrong`. Each is a plausible slip of 1e-4 relative (arithmetic
// constants), 1% (thresholds and blend bands, whose effect reaches only some of the points) or one
// slot (the sh2 scalars' index).
const Mutation kMutations[] = {
    {"YCoCg to RGB: Cg * 0.5 as 0.5001", "float t = Y - Cg * 0.5;", "0.5", "0.5001"},
    {"geomerics: exponent 1 + 2r as 1 + 2.0002r", "float p = 1.0 + 2.0 * r;", "2.0", "2.0002"},
    {"zonal: A = 15/32 z as 15.0015/32 z", "float A = (15.0 / 32.0) * z", "15.0", "15.0015"},
    {"SH L1: Y1 times 1.0001", "#define TPROBE_SH_Y1 0.48860251190291992159", "0.48860251190291992159", "0.48865137215411"},
    {"half: 1 / exposure times 1.0001", "return ((a.byte_offset & 2u) != 0u ? h.y : h.x) * inv_exposure;", "inv_exposure",
     "(inv_exposure * 1.0001)"},
    {"backface weight: (cos + 1) * 0.5 as 0.50005", "(dot(to, n) * inversesqrt(d2) + 1.0) * 0.5", "0.5", "0.50005"},
    {"probe offsets: spacing / 4096 as / 4095.6", "off * (h * (1.0 / 4096.0))", "4096.0", "4095.6"},
    {"visibility: fade band 0.05 as 0.0505 of the offset", "float band = 0.05 * a[o0];", "0.05", "0.0505"},
    {"visibility: fallback below 5% visible as 5.05%", "#define TPROBE_VISIBLE_SHARE_FALLBACK 0.05", "0.05", "0.0505"},
    {"levels: handover from presence 3/4 as 0.7575", "presence >= 0.75 ? 1.0 : presence * (1.0 / 0.75)", "presence * (1.0 / 0.75)",
     "presence * (1.0 / 0.7575)"},
    {"tl2: luma L2 step 1/127 as 1/127.013",
     "float luma_step = ldexp(c_y0, TPROBE_TL2_LUMA_SCALE_BASE + int(scales & 7u)) * (1.0 / 127.0);", "127.0", "127.013"},
    {"tl2: Co step 1/127 as 1.0001/127",
     "float co_step = ldexp(c_y0, TPROBE_TL2_CO_SCALE_BASE + 2 * int((scales >> 3u) & 7u)) * (1.0 / 127.0);", "(1.0 / 127.0)",
     "(1.0001 / 127.0)"},
    {"tl2: Cg read with Co's scale",
     "float step = k >= 6u && k <= 10u ? luma_step : (k < 3u || (k >= 11u && k <= 15u) ? co_step : cg_step);", "cg_step", "co_step"},
    {"tl2: the dominant light's a_4 = ratio^5 as 1.001 ratio^5", "float missing = power * (r2 * r2 * ratio);", "(r2 * r2 * ratio)",
     "(r2 * r2 * ratio * 1.001)"},
    {"tl2: the truncated cosine's 5/32 as 0.15627", "float truncated = 0.25 + 0.5 * mu + 0.15625 * (3.0 * mu * mu - 1.0);", "0.15625",
     "0.15627"},
    {"SH L2: Y2b times 1.0001", "0.31539156525252000603", "0.31539156525252000603", "0.31542310440904"},
    {"sh2: each band's term times 1.0001", "e += tprobe_ycocg_to_rgb(ycc[i], ycc[9 + i], ycc[18 + i]) * a[i];", "a[i]", "(a[i] * 1.0001)"},
    {"sh2: scalar k read from slot k + 1", "sh2_offset + size * (k - uint(TPROBE_TL2_FIRST))", "(k - uint(TPROBE_TL2_FIRST))",
     "(k + 1u - uint(TPROBE_TL2_FIRST))"},
    {"surface presence: its ramp ends at 0.303 spacings, not 0.3", "#define TPROBE_SURFACE_FAR 0.3", "0.3", "0.303"},
};
constexpr int kMutationCount = int(sizeof kMutations / sizeof kMutations[0]);

} // namespace

TEST_CASE("vulkan: runtime.glsl on lavapipe matches the C++ runtime", "[vulkan][glsl]") {
    tprobe_vk::Device* dev = nullptr;
    if (!ready(dev)) return;
    REQUIRE(kFlagCount == 5);
    const auto t0 = std::chrono::steady_clock::now();
    const std::string work = tprobe_test::temp_dir("vulkan");
    Timing time;
    std::vector<Run> runs(1);
    try {
        const auto program = parity_program(*dev, work, "", time);
        // Every combination of the bool export options, every decode both ways, on both scenes: no
        // option and all of them at every point, the other combinations (whose records differ in
        // which channels sit where) at a quarter of them.
        const std::vector<ExportOptions> exports = all_exports();
        for (int s : {0, 1})
            for (std::size_t e = 0; e < exports.size(); ++e)
                compare_volume(*dev, *program, s, exports[e], all_passes(), {0}, runs, time,
                               e == 0 || e + 1 == exports.size() ? std::size_t(-1) : std::size_t(kPointsPerScene / 4));
        // The decode the file names, read by decode -1: each one written in turn, on the default
        // export options.
        for (int s : {0, 1})
            for (int d = 0; d < kDecodeCount; ++d) {
                ExportOptions eo;
                eo.decode = decode_name(Decode(d));
                eo.sh2 = Decode(d) == Decode::sh2; // the default options hold no sh2 scalars
                try {
                    compare_volume(*dev, *program, s, eo, {{-1, false}}, {0}, runs, time);
                } catch (const tprobe::Error& e) { // a decode these options cannot write (e.g. tz without its scalar)
                    WARN("export with decode " << decode_name(Decode(d)) << ": " << e.what());
                }
            }
    } catch (const tprobe_vk::Error& e) {
        FAIL("Vulkan: " << e.what());
    }
    const Run& run = runs[0];
    print_report(device_label(*dev), run, time, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    INFO("device " << device_label(*dev) << "; worst: " << run.all.worst);
    CHECK(run.all.values >=
          std::uint64_t(3 * (2 * kPointsPerScene + (all_exports().size() - 2) * (kPointsPerScene / 4))) * 2 * all_passes().size());
    CHECK(run.all.lit > run.all.values / 2);
    CHECK(run.outside_lit == 0); // far outside the bounds both are black
    CHECK(run.all.beyond == 0);
    std::filesystem::remove_all(work);
}

TEST_CASE("vulkan: runtime.glsl and runtime.hlsl with light-group weights match the C++ runtime", "[vulkan][glsl][hlsl][layers]") {
    tprobe_vk::Device* dev = nullptr;
    if (!ready(dev)) return;
    const auto t0 = std::chrono::steady_clock::now();
    const std::string work = tprobe_test::temp_dir("vulkan-layers");
    Timing time;
    // Both layers weighted, one off, both off; each decode the files hold, and SH L1.
    std::vector<Pass> passes;
    for (const std::vector<float>& w :
         {std::vector<float>{1, 1}, std::vector<float>{0.3f, 1.5f}, std::vector<float>{0, 2}, std::vector<float>{0, 0}})
        for (int d : {-1, int(Decode::geomerics), int(Decode::tz), int(Decode::tl2), int(Decode::sh2)})
            passes.push_back({d, false, w});
    passes.push_back({-1, true, {0.5f, 2}});
    ExportOptions all, half_default;
    for (int f = 0; f < kFlagCount; ++f)
        all.*kFlags[f] = true;
    std::uint64_t values = 0;
    for (const Language lang : {Language::glsl, Language::hlsl}) {
        std::vector<Run> runs(1);
        try {
            const auto program = parity_program(*dev, work, "", time, lang);
            for (int s : {0, 1}) {
                for (const ExportOptions& eo : {all, half_default})
                    compare_volume(*dev, *program, s, eo, passes, {0}, runs, time);
                // A stored subset: the second group's layer alone, the first's light in the rest.
                ExportOptions subset = half_default;
                subset.layers = {baked(s).vol.layer_names[1]};
                std::vector<Pass> one;
                for (const float w : {0.0f, 0.4f, 3.0f})
                    one.push_back({-1, false, {w}});
                compare_volume(*dev, *program, s, subset, one, {0}, runs, time);
            }
        } catch (const tprobe_vk::Error& e) {
            FAIL("Vulkan: " << e.what());
        }
        const Run& run = runs[0];
        print_report(device_label(*dev) + (lang == Language::hlsl ? ", HLSL" : "") + ", light-group weights", run, time,
                     std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
        INFO("device " << device_label(*dev) << "; worst: " << run.all.worst);
        CHECK(run.all.lit > run.all.values / 3);
        CHECK(run.outside_lit == 0);
        CHECK(run.all.beyond == 0);
        values += run.all.values;
    }
    CHECK(values >= std::uint64_t(3 * kPointsPerScene) * 2 * 2 * (2 * passes.size() + 3));
    std::filesystem::remove_all(work);
}

TEST_CASE("vulkan: parity fails on mutated copies of runtime.glsl", "[vulkan][glsl]") {
    tprobe_vk::Device* dev = nullptr;
    if (!ready(dev)) return;
    const auto t0 = std::chrono::steady_clock::now();
    std::string glsl = tprobe_test::read_bytes(tprobe_test::source_path("include/tprobe/runtime/runtime.glsl"));
    for (int k = 0; k < kMutationCount; ++k) {
        const Mutation& m = kMutations[k];
        const std::string context = m.context;
        INFO("mutation " << k + 1 << ", " << m.what << ": its context `" << context
                         << "` must occur exactly once in runtime.glsl (update kMutations)");
        REQUIRE(count_of(glsl, context) == 1);
        const std::size_t at = glsl.find(context), in = context.find(m.right);
        REQUIRE(in != std::string::npos);
        glsl.replace(at + in, std::strlen(m.right),
                     "TPROBE_MUTANT(" + std::to_string(k + 1) + "u, " + std::string(m.wrong) + ", " + std::string(m.right) + ")");
    }
    const std::string work = tprobe_test::temp_dir("vulkan-mutants");
    Timing time;
    std::vector<std::uint32_t> mutants;
    for (int k = 0; k <= kMutationCount; ++k)
        mutants.push_back(std::uint32_t(k));
    std::vector<Run> runs(mutants.size());
    try {
        const auto program = parity_program(*dev, work, glsl, time);
        // No options, and all of them (half, zonal, SH L1, ...).
        ExportOptions none, all;
        for (int f = 0; f < kFlagCount; ++f)
            none.*kFlags[f] = false, all.*kFlags[f] = true;
        for (int s : {0, 1})
            for (const ExportOptions& eo : {all})
                compare_volume(*dev, *program, s, eo, all_passes(), mutants, runs, time);
    } catch (const tprobe_vk::Error& e) {
        FAIL("Vulkan: " << e.what());
    }
    std::printf("vulkan mutants on %s (pipeline %.2f s, dispatches %.2f s, total %.1f s): channels beyond the bound, of %llu\n",
                device_label(*dev).c_str(), time.pipeline, time.dispatch,
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), (unsigned long long)runs[0].all.values);
    check_mutants(runs, kMutations, kMutationCount);
    std::filesystem::remove_all(work);
}

namespace {
// Export options for the HLSL runs: no channel, every channel, and the default (tl2 in half).
std::vector<ExportOptions> hlsl_exports() {
    ExportOptions none, all;
    for (int f = 0; f < kFlagCount; ++f)
        none.*kFlags[f] = false, all.*kFlags[f] = true;
    return {none, all, ExportOptions{}};
}
} // namespace

TEST_CASE("vulkan: runtime.hlsl through glslang's HLSL front end on lavapipe matches the C++ runtime", "[vulkan][hlsl]") {
    tprobe_vk::Device* dev = nullptr;
    if (!ready(dev)) return;
    const auto t0 = std::chrono::steady_clock::now();
    const std::string work = tprobe_test::temp_dir("vulkan-hlsl");
    Timing time;
    std::vector<Run> runs(1);
    try {
        const auto program = parity_program(*dev, work, "", time, Language::hlsl);
        for (int s : {0, 1})
            for (const ExportOptions& eo : hlsl_exports())
                compare_volume(*dev, *program, s, eo, all_passes(), {0}, runs, time);
    } catch (const tprobe_vk::Error& e) {
        FAIL("Vulkan: " << e.what());
    }
    const Run& run = runs[0];
    print_report(device_label(*dev) + ", HLSL", run, time, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    INFO("device " << device_label(*dev) << "; worst: " << run.all.worst);
    CHECK(run.all.values >= std::uint64_t(3 * kPointsPerScene) * 2 * hlsl_exports().size() * all_passes().size());
    CHECK(run.all.lit > run.all.values / 2);
    CHECK(run.outside_lit == 0);
    CHECK(run.all.beyond == 0);
    std::filesystem::remove_all(work);
}

TEST_CASE("vulkan: parity fails on mutated copies of runtime.hlsl", "[vulkan][hlsl]") {
    // runtime.hlsl is runtime.glsl through runtime_glsl_names.hlsl: the mappings are what may be wrong.
    tprobe_vk::Device* dev = nullptr;
    if (!ready(dev)) return;
    const std::string hlsl = tprobe_test::read_bytes(tprobe_test::source_path("include/tprobe/runtime/runtime_glsl_names.hlsl"));
    // Each mapping a port could get wrong: the halves of a packed pair swapped, mix's ends, and
    // ldexp's exponent bias.
    const std::pair<const char*, const char*> mutations[] = {
        {"return float2(f16tof32(packed & 0xffffu), f16tof32(packed >> 16));",
         "return float2(f16tof32(packed >> 16), f16tof32(packed & 0xffffu));"},
        {"#define mix lerp", "#define mix(a, b, t) lerp(b, a, t)"},
        {"return x * asfloat(uint(e + 127) << 23);", "return x * asfloat(uint(e + 126) << 23);"}};
    ExportOptions all;
    for (int f = 0; f < kFlagCount; ++f)
        all.*kFlags[f] = true;
    for (const auto& [right, wrong] : mutations) {
        INFO("mutation: `" << right << "` as `" << wrong << "`");
        REQUIRE(count_of(hlsl, right) == 1);
        std::string text = hlsl;
        text.replace(text.find(right), std::strlen(right), wrong);
        const std::string work = tprobe_test::temp_dir("vulkan-hlsl-mutant");
        Timing time;
        std::vector<Run> runs(1);
        try {
            const auto program = parity_program(*dev, work, text, time, Language::hlsl);
            compare_volume(*dev, *program, 0, all, all_passes(), {0}, runs, time);
        } catch (const tprobe_vk::Error& e) {
            FAIL("Vulkan: " << e.what());
        }
        CHECK(runs[0].all.beyond > runs[0].all.values / 100);
        std::filesystem::remove_all(work);
    }
}
#endif
