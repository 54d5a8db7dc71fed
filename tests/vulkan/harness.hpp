// What the Vulkan parity tests (test_vulkan.cpp, test_vulkan_atlas.cpp, test_vulkan_specular.cpp)
// share: the visible skip, or a failure when TPROBE_REQUIRE_VULKAN=1 asks for Vulkan; one device
// for the process; the glslangValidator check; the query the parity shaders read; a run's buffers,
// its grid upload and its dispatches; distances between floats in ulps; counting a string in a text.
#pragma once

#include <tprobe/bake.hpp>
#include <tprobe/runtime/runtime.hpp>
#include <tprobe/runtime/runtime_common.hpp>
#include <tprobe/scene.hpp>

#include <catch2/catch.hpp>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <random>
#include <string>
#include <vector>

#if defined(TPROBE_HAVE_VULKAN)
#include "compute.hpp"
#endif

namespace tprobe_vk_test {

// parity.comp's and atlas_parity.comp's Query (std430), and the lookup it stands for.
struct GpuQuery {
    float p[4], n[4], o[4];
    std::uint32_t f[4];
};
static_assert(sizeof(GpuQuery) == 64, "the parity shaders' Query layout");
struct Query {
    float p[3], n[3];
    tprobe::rt::SampleOptions o; // decode and use_sh1 are set per pass
    const char* kind;
};

inline GpuQuery to_gpu(const Query& q) {
    return GpuQuery{{q.p[0], q.p[1], q.p[2], 0},
                    {q.n[0], q.n[1], q.n[2], 0},
                    {q.o.normal_bias, q.o.backface_floor, q.o.visibility_start, q.o.visibility_end},
                    {q.o.backface_weight ? 1u : 0u, q.o.visibility ? 1u : 0u, 0, 0}};
}

// One pass over the queries: a decode (-1: the file's own) and use_sh1.
struct Pass {
    int decode;
    bool sh1;
    std::vector<float> layer_weights = {}; // SampleOptions::layer_weights; empty: the stored lighting
};
// Every decode, and use_sh1 with two of them: SH L1 ignores the decode, and use_sh1 on a volume
// without SH L1 is the T-vector's decode, which the other passes run.
inline std::vector<Pass> all_passes() {
    std::vector<Pass> ps;
    for (int d = -1; d < tprobe::kDecodeCount; ++d)
        ps.push_back({d, false});
    ps.push_back({-1, true});
    ps.push_back({int(tprobe::Decode::geomerics), true});
    return ps;
}

// A scene, its bake and the lookups a parity test makes in it.
struct Baked {
    tprobe::Scene scene;
    tprobe::ProbeVolume vol;
    std::vector<Query> queries;
};

inline tprobe::Vec3f random_unit(std::mt19937& rng) {
    std::normal_distribution<float> g(0.0f, 1.0f);
    for (;;) {
        const tprobe::Vec3f v{g(rng), g(rng), g(rng)};
        const float l = length(v);
        if (l > 1e-3f) return v / l;
    }
}

inline bool vulkan_required() {
    const char* e = std::getenv("TPROBE_REQUIRE_VULKAN");
    return e && std::string(e) == "1";
}

// Where the test cannot run: a visible skip, or a failure when the environment requires Vulkan.
inline void unavailable(const std::string& why) {
    if (vulkan_required()) FAIL("TPROBE_REQUIRE_VULKAN=1 but " << why);
    WARN("SKIPPED: " << why);
    SUCCEED();
}

// Distance in ulps between two floats of the same sign (-0 counts as +0); INT64_MAX across signs.
inline std::int64_t ulps(float a, float b) {
    a += 0.0f, b += 0.0f;
    std::int32_t ia, ib;
    std::memcpy(&ia, &a, 4);
    std::memcpy(&ib, &b, 4);
    if ((ia < 0) != (ib < 0)) return INT64_MAX;
    return std::llabs(std::int64_t(ia) - std::int64_t(ib));
}

inline std::size_t count_of(const std::string& text, const std::string& what) {
    std::size_t n = 0;
    for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1))
        ++n;
    return n;
}

// A slip planted in a copy of a GLSL include: in `context` (found exactly once there), `right`
// (its first occurrence in it) becomes TPROBE_MUTANT(k, wrong, right).
struct Mutation {
    const char* what;
    const char* context;
    const char* right;
    const char* wrong;
};

// Plants `m` as mutant k in `text`: its context found exactly once there, its first `right` in
// the context replaced by TPROBE_MUTANT(ku, wrong, right). False (text unchanged) where the
// context is missing, repeated, or lacks `right`.
inline bool plant_mutation(std::string& text, const Mutation& m, int k) {
    const std::string context = m.context;
    if (count_of(text, context) != 1) return false;
    const std::size_t at = text.find(context), in = context.find(m.right);
    if (in == std::string::npos) return false;
    text.replace(at + in, std::strlen(m.right),
                 "TPROBE_MUTANT(" + std::to_string(k) + "u, " + std::string(m.wrong) + ", " + std::string(m.right) + ")");
    return true;
}

// The mutation test's verdict: runs[0] is the shader copied as it is, runs[k] the copy with
// mutations[k - 1] (each with a `what`); every run has `all` with values, beyond, max_abs_l,
// worst_excess and worst. Prints a line per copy; the unmutated copy must pass the bound and every
// mutated one fail it.
template <typename Runs, typename Mutation> void check_mutants(const Runs& runs, const Mutation* mutations, int mutation_count) {
    for (std::size_t k = 0; k < runs.size(); ++k)
        std::printf("  %-56s %8llu  max |gpu - cpu| / L %.3g, worst %.3g x the bound\n",
                    k ? mutations[k - 1].what : "(none: the copy as is)", (unsigned long long)runs[k].all.beyond,
                    double(runs[k].all.max_abs_l), double(runs[k].all.worst_excess));
    std::fflush(stdout);
    {
        INFO("the unmutated copy, compiled the same way, agrees; worst: " << runs[0].all.worst);
        CHECK(runs[0].all.beyond == 0);
    }
    for (int k = 1; k <= mutation_count; ++k) {
        INFO("mutation " << k << ", " << mutations[k - 1].what << ", must fail the bound");
        CHECK(runs[std::size_t(k)].all.beyond > 0);
    }
}

#if defined(TPROBE_HAVE_VULKAN)
// One device for the process (creating it loads LLVM into lavapipe). Null, with `why`, when there
// is no Vulkan driver or device.
inline tprobe_vk::Device* device(std::string& why) {
    static std::unique_ptr<tprobe_vk::Device> dev;
    static std::string error;
    static bool tried = false;
    if (!tried) {
        tried = true;
        try {
            dev = std::make_unique<tprobe_vk::Device>();
        } catch (const tprobe_vk::Error& e) {
            error = std::string("no Vulkan device: ") + e.what() + " (install mesa-vulkan-drivers for lavapipe)";
        }
    }
    why = error;
    return dev.get();
}

// The buffers of one parity run (the grid is left empty where the shader reads an atlas),
// destroyed with it.
struct RunBuffers {
    tprobe_vk::Device& d;
    tprobe_vk::Buffer grid{}, queries{}, results{};
    explicit RunBuffers(tprobe_vk::Device& dev) : d(dev) {}
    RunBuffers(const RunBuffers&) = delete;
    RunBuffers& operator=(const RunBuffers&) = delete;
    ~RunBuffers() { d.destroy(grid), d.destroy(queries), d.destroy(results); }
};

// A .nvdb's grid as runtime.glsl reads it: the bytes from FileHeader::grid_offset on, padded to
// whole words.
inline tprobe_vk::Buffer upload_grid(tprobe_vk::Device& dev, const unsigned char* file, const tprobe::rt::FileHeader& fh) {
    REQUIRE(fh.grid_size <= dev.limits().maxStorageBufferRange);
    tprobe_vk::Buffer grid = dev.create_buffer((fh.grid_size + 3) & ~std::uint64_t(3));
    std::memcpy(grid.mapped, file + fh.grid_offset, std::size_t(fh.grid_size));
    return grid;
}

// One dispatch per (mutant m, pass k) over nq queries, 64 a workgroup, results from query
// (m * np + k) * nq on. Push constants: nq, that offset, the pass's own words (pass_words(k)), the
// mutant, the layer weight count, and from word 8 the weights (layer_weights(k), at most 8).
template <typename PassWords, typename LayerWeights>
std::vector<tprobe_vk::Dispatch> parity_dispatches(std::size_t nq, std::size_t np, const std::vector<std::uint32_t>& mutants,
                                                   PassWords pass_words, LayerWeights layer_weights) {
    std::vector<tprobe_vk::Dispatch> ds;
    for (std::size_t m = 0; m < mutants.size(); ++m)
        for (std::size_t k = 0; k < np; ++k) {
            const std::vector<std::uint32_t> words = pass_words(k);
            const std::vector<float>& weights = layer_weights(k);
            REQUIRE(words.size() <= 4);
            REQUIRE(weights.size() <= 8);
            tprobe_vk::Dispatch d{};
            d.groups = std::uint32_t((nq + 63) / 64);
            d.push[0] = std::uint32_t(nq);
            d.push[1] = std::uint32_t((m * np + k) * nq);
            std::size_t w = 2;
            for (const std::uint32_t x : words)
                d.push[w++] = x;
            d.push[w++] = mutants[m];
            d.push[w++] = std::uint32_t(weights.size());
            if (!weights.empty()) std::memcpy(d.push + 8, weights.data(), weights.size() * sizeof(float));
            ds.push_back(d);
        }
    return ds;
}

inline bool have_glslang() {
    return std::system("command -v glslangValidator >/dev/null 2>&1") == 0;
}

// The device, or a visible skip (a failure under TPROBE_REQUIRE_VULKAN=1) when it or the shader
// compiler is missing.
inline bool ready(tprobe_vk::Device*& dev) {
    if (!have_glslang()) {
        unavailable("glslangValidator not installed (Debian package glslang-tools)");
        return false;
    }
    std::string why;
    dev = device(why);
    if (!dev) {
        unavailable(why);
        return false;
    }
    return true;
}
#endif

} // namespace tprobe_vk_test
