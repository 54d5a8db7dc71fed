// The GLSL brick-atlas runtime executed: tests/vulkan/atlas_parity.comp runs
// include/tprobe/runtime/runtime_atlas.glsl on a Vulkan device (Mesa's lavapipe, scripts/setup.sh
// installs it) over atlases of two shipped scenes (two-rooms, one level; the courtyard, several),
// uploaded as 3D images the engine way (RGBA16F irradiance and SH L1 arrays with linear samplers,
// the RGBA32UI probe texels, the indirection and visibility tables as storage buffers, the header
// as a uniform block), and compares every result with rt::Atlas::sample (runtime_atlas.hpp):
// bricks 2, 4 and 8, the T-vector alone and with the zonal scalar and SH L1, every decode (-1 and
// 0 .. kDecodeCount - 1) with use_sh1 both ways, visibility and backface weight on and off, at
// points near probes of every level, on and in front of surfaces, in the air and outside the
// bounds; both image layouts (the atlas as one texture, and the bricks stacked along z).
//
// The exact path's bound, per channel: |gpu - cpu| <= kRel max(|gpu|, |cpu|) + kAbs L, L the mean
// luma of the lit points (4e-6 and 1e-6: a tenth of test_vulkan.cpp's for the .nvdb shader). The
// shader repeats the C++ operations in their order and marks them `precise` (no fused a * b + c),
// so the two differ only where the driver's functions are not correctly rounded: on lavapipe
// (Mesa 22.3, LLVM 15) that is pow alone, in the geomerics and blend decodes (at most 7 ulps,
// 4.4e-7 relative); every other decode and SH L1 agree bit for bit, which the test asserts there.
// The table printed on stdout gives, per decode, the largest difference and the share of channels
// that agree bit for bit; whether each point has an answer must agree everywhere. The last test
// case shows the bound is tight: eleven copies of runtime_atlas.glsl, each with one constant off
// by 1e-5 to 1e-4 relative (arithmetic) or 1% (thresholds, bands), all fail it.
//
// The hardware-filtered variant (tprobe_atlas_sample_filtered: one textureLod per array) is
// compared with its C++ counterpart rt::Atlas::sample_filtered at every query, within kFilterRel
// max(|gpu|, |cpu|) + kFilterAbs L (1e-3 each): the texture unit's weights and texel-space
// coordinate arithmetic set the difference. (tests/test_atlas.cpp ties sample_filtered to
// rt::Atlas::sample where its cell is whole.)
//
// Skips visibly (WARN "SKIPPED") without the Vulkan loader and headers at build time, or a device
// or glslangValidator at run time; with TPROBE_REQUIRE_VULKAN=1 in the environment it fails
// instead.
#include "bake_helpers.hpp"
#include "vulkan/harness.hpp"

#include <tprobe/eval/query.hpp>
#include <tprobe/export.hpp>
#include <tprobe/runtime/runtime_atlas.hpp>
#include <tprobe/scene.hpp>

#include <catch2/catch.hpp>

#include <cstdlib>
#include <string>

using namespace tprobe_vk_test;

#if !defined(TPROBE_HAVE_VULKAN)

TEST_CASE("vulkan atlas: runtime_atlas.glsl on lavapipe matches rt::Atlas::sample", "[vulkan][glsl][atlas]") {
    unavailable("built without Vulkan (Debian packages libvulkan-dev, mesa-vulkan-drivers)");
}
TEST_CASE("vulkan atlas: the hardware-filtered variant matches rt::Atlas::sample_filtered", "[vulkan][glsl][atlas]") {
    unavailable("built without Vulkan (Debian packages libvulkan-dev, mesa-vulkan-drivers)");
}
TEST_CASE("vulkan atlas: runtime_atlas.hlsl through glslang's HLSL front end matches rt::Atlas::sample", "[vulkan][hlsl][atlas]") {
    unavailable("built without Vulkan (Debian packages libvulkan-dev, mesa-vulkan-drivers)");
}
TEST_CASE("vulkan atlas: the hardware-filtered variant in HLSL matches rt::Atlas::sample_filtered", "[vulkan][hlsl][atlas]") {
    unavailable("built without Vulkan (Debian packages libvulkan-dev, mesa-vulkan-drivers)");
}
TEST_CASE("vulkan atlas: parity fails on mutated copies of runtime_atlas.hlsl", "[vulkan][hlsl][atlas]") {
    unavailable("built without Vulkan (Debian packages libvulkan-dev, mesa-vulkan-drivers)");
}
TEST_CASE("vulkan atlas: parity fails on mutated copies of runtime_atlas.glsl", "[vulkan][glsl][atlas]") {
    unavailable("built without Vulkan (Debian packages libvulkan-dev, mesa-vulkan-drivers)");
}
TEST_CASE("vulkan atlas: runtime_atlas.glsl and runtime_atlas.hlsl with light-group weights match rt::Atlas, exact and filtered",
          "[vulkan][glsl][hlsl][atlas][layers]") {
    unavailable("built without Vulkan (Debian packages libvulkan-dev, mesa-vulkan-drivers)");
}

#else

#include "vulkan/compute.hpp"

#include "trace/tracer.hpp"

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

// The exact path: pow's few ulps (7 measured on lavapipe) with room for a driver's sqrt and
// division of an ulp or two; a slip of 1e-5 relative in any constant of the rule exceeds it.
constexpr float kRel = 4e-6f; // of max(|gpu|, |cpu|)
constexpr float kAbs = 1e-6f; // of the mean luma L
// The filtered variant: the texture unit's weights (on lavapipe, at every query: at most 1.7e-4 of L).
constexpr float kFilterRel = 1e-3f;
constexpr float kFilterAbs = 1e-3f;

struct SceneCase {
    const char* path;
    int levels; // -1: the scene's own, 0: automatic
};
const SceneCase kScenes[] = {{"scenes/two-rooms/two-rooms.json", -1}, {"scenes/sky-courtyard/sky-courtyard.json", 0}};
constexpr int kSceneCount = int(sizeof kScenes / sizeof kScenes[0]);
constexpr int kPointsPerScene = 2000;

// Deterministic points: near probes of every level (random normals), on surfaces the probes see
// and just in front of them (where walls, the backface cut and the visibility fallback matter), a
// camera-like run across each such surface, in the air in the bounds, and outside them; a quarter
// with the backface weight or visibility off (or both), an eighth with other bias, floor and band.
std::vector<Query> make_queries(const Baked& b, std::uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f), u01(0.0f, 1.0f);
    std::vector<const ProbeRecord*> valid;
    for (const auto& p : b.vol.probes)
        if (p.valid) valid.push_back(&p);
    REQUIRE(!valid.empty());
    Vec3d lo, hi;
    b.scene.probe_bounds(lo, hi);
    const Vec3f flo{float(lo.x), float(lo.y), float(lo.z)}, ext = Vec3f{float(hi.x), float(hi.y), float(hi.z)} - flo;
    const float hc = float(b.vol.spacing_at(b.vol.levels - 1));
    const Tracer tracer(b.scene);
    std::vector<Query> qs;
    auto add = [&](const Vec3f& p, const Vec3f& n, const char* kind) {
        Query q{};
        for (int k = 0; k < 3; ++k)
            q.p[k] = (&p.x)[k], q.n[k] = (&n.x)[k];
        q.kind = kind;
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
            break;
        }
        qs.push_back(q);
    };
    while (int(qs.size()) < kPointsPerScene) {
        const float kind = u01(rng);
        if (kind < 0.15f) { // in the air, anywhere in the bounds
            add(flo + Vec3f{ext.x * u01(rng), ext.y * u01(rng), ext.z * u01(rng)}, random_unit(rng), "in bounds");
            continue;
        }
        if (kind < 0.25f) { // outside a face of the bounds, up to 4 coarsest spacings
            Vec3f p = flo + Vec3f{ext.x * u01(rng), ext.y * u01(rng), ext.z * u01(rng)};
            const int axis = int(rng() % 3);
            (&p.x)[axis] = u01(rng) < 0.5f ? (&flo.x)[axis] - 4.0f * hc * u01(rng) : (&flo.x)[axis] + (&ext.x)[axis] + 4.0f * hc * u01(rng);
            add(p, random_unit(rng), "outside");
            continue;
        }
        const ProbeRecord& pr = *valid[rng() % valid.size()];
        const float h = float(b.vol.spacing_of(pr));
        const Vec3f c(b.vol.nominal_position(pr));
        add(c + Vec3f{u(rng), u(rng), u(rng)} * h, random_unit(rng), "near probe");
        const Vec3f o(b.vol.position(pr)), d = random_unit(rng);
        const Hit hit = tracer.intersect(o, d, 0.0f, 2 * h);
        if (!hit.hit || !hit.front) continue;
        const Vec3f at = tracer.hit_point(hit), ng = hit.ng;
        add(at, ng, "on surface");
        add(at + ng * (u01(rng) * 0.3f * h), u01(rng) < 0.8f ? ng : random_unit(rng), "near surface");
        const Vec3f t = normalize(cross(ng, std::fabs(ng.x) < 0.9f ? Vec3f{1, 0, 0} : Vec3f{0, 1, 0}));
        for (int k = 1; k <= 4; ++k)
            add(at + t * (0.05f * h * float(k)), ng, "on surface");
    }
    qs.resize(std::size_t(kPointsPerScene));
    return qs;
}

const Baked& baked(int s) {
    static std::unique_ptr<Baked> cache[kSceneCount];
    if (!cache[s]) {
        auto b = std::make_unique<Baked>();
        b->scene = load_scene(tprobe_test::source_path(kScenes[s].path));
        if (kScenes[s].levels >= 0) b->scene.probes.levels = kScenes[s].levels;
        // With light-group layers (recording them changes no payload bit): two-rooms' point light
        // apart from its panel, the courtyard's sun and sky.
        if (s == 0) b->scene.lights[0].group = "lamp";
        assign_light_groups(b->scene);
        BakeOptions o;
        o.rays = 8;
        o.layers = true;
        b->vol = tprobe_test::bake_resolved(b->scene, o);
        REQUIRE(b->vol.layer_names.size() == 2);
        b->queries = make_queries(*b, 20261217u + std::uint32_t(s));
        cache[s] = std::move(b);
    }
    return *cache[s];
}

// The parity shader's language: atlas_parity.comp over runtime_atlas.glsl, or atlas_parity.hlsl
// over runtime_atlas.hlsl through glslang's HLSL front end, its textures made combined image
// samplers (--auto-sampled-textures) so that both use the same bindings.
enum class Language { glsl, hlsl };

// The parity shader compiled by glslangValidator (TPROBE_ATLAS_STACKED defined if `stacked`; the
// include directory `first` searched before include/ if not empty).
std::vector<std::uint32_t> compile(const std::string& work, bool stacked, const std::string& first = "", Language lang = Language::glsl) {
    const std::string out = work + (stacked ? "/stacked.spv" : "/atlas.spv"), txt = work + "/glslang.txt";
    const std::string cmd =
        std::string(lang == Language::glsl ? "glslangValidator -V" : "glslangValidator -D -V -S comp -e main --auto-sampled-textures") +
        (stacked ? " -DTPROBE_ATLAS_STACKED" : "") + (first.empty() ? "" : " -I" + first) + " -I" + tprobe_test::source_path("include") +
        " " + tprobe_test::source_path(lang == Language::glsl ? "tests/vulkan/atlas_parity.comp" : "tests/vulkan/atlas_parity.hlsl") +
        " -o " + out + " >" + txt + " 2>&1";
    std::filesystem::remove(out);
    const int rc = std::system(cmd.c_str());
    INFO("glslangValidator: " << tprobe_test::read_bytes(txt));
    REQUIRE(rc == 0);
    const std::string bytes = tprobe_test::read_bytes(out);
    std::vector<std::uint32_t> words(bytes.size() / 4);
    std::memcpy(words.data(), bytes.data(), words.size() * 4);
    return words;
}

// The binding types of atlas_parity.comp: runtime_atlas.glsl's eighteen, then queries and results.
std::vector<VkDescriptorType> binding_types() {
    const VkDescriptorType img = VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, sto = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
    return {
        VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER, img, img, img, sto, sto, img, img, img, img, img, img, img, img, img, img, img, img, sto, sto};
}

// The file read through the public structs of runtime_atlas.hpp, as a host uploading it would.
struct AtlasFile {
    const unsigned char* bytes;
    rt::AtlasHeader h;
    std::uint32_t edge;   // B + 1
    std::uint64_t texels; // of the whole atlas
    explicit AtlasFile(const std::string& b) : bytes(reinterpret_cast<const unsigned char*>(b.data())) {
        std::memcpy(&h, bytes, sizeof h);
        edge = h.brick_size + 1;
        texels = std::uint64_t(edge) * edge * edge * h.atlas_bricks[0] * h.atlas_bricks[1] * h.atlas_bricks[2];
    }
    const unsigned char* section(int s) const { return bytes + h.sections[s].offset; }
    std::uint32_t u32(const unsigned char* p) const {
        std::uint32_t v;
        std::memcpy(&v, p, 4);
        return v;
    }
};

// The GPU copy of one atlas: its images (the atlas as one texture, or the bricks stacked along z)
// and buffers, released with it.
struct GpuAtlas {
    tprobe_vk::Device& dev;
    tprobe_vk::Buffer header, indirection, visibility;
    tprobe_vk::Image irr[2], probes, sh[3], tl2[2];
    tprobe_vk::Image layer_irr[2], layer_sh[3], layer_tl2[2]; // every layer's array in one image, layer g at z + g depth
    VkSampler linear = VK_NULL_HANDLE, nearest = VK_NULL_HANDLE;
    GpuAtlas(tprobe_vk::Device& d, const AtlasFile& f, bool stacked) : dev(d) {
        try {
            upload(f, stacked);
        } catch (...) {
            release();
            throw;
        }
    }
    ~GpuAtlas() { release(); }
    GpuAtlas(const GpuAtlas&) = delete;
    GpuAtlas& operator=(const GpuAtlas&) = delete;

    // The extent of the images in this layout.
    static VkExtent3D extent(const AtlasFile& f, bool stacked) {
        if (stacked) return {f.edge, f.edge, f.edge * f.h.brick_count};
        return {f.edge * f.h.atlas_bricks[0], f.edge * f.h.atlas_bricks[1], f.edge * f.h.atlas_bricks[2]};
    }
    // One texel array (texel_bytes per texel, brick after brick) as an image.
    tprobe_vk::Image image(const AtlasFile& f, bool stacked, VkFormat format, std::uint32_t texel_bytes, const unsigned char* data) {
        const std::uint64_t brick = std::uint64_t(f.edge) * f.edge * f.edge;
        std::vector<VkBufferImageCopy> regions;
        VkBufferImageCopy r{};
        r.imageSubresource = VkImageSubresourceLayers{VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
        if (stacked) { // the used bricks as they are: one copy
            r.imageExtent = extent(f, true);
            regions.push_back(r);
        } else { // brick s to its box (B+1)(bx,by,bz) + [0,B]^3
            for (std::uint32_t s = 0; s < f.h.brick_count; ++s) {
                const std::uint32_t ax = f.h.atlas_bricks[0], ay = f.h.atlas_bricks[1];
                r.bufferOffset = s * brick * texel_bytes;
                r.imageOffset =
                    VkOffset3D{std::int32_t(f.edge * (s % ax)), std::int32_t(f.edge * (s / ax % ay)), std::int32_t(f.edge * (s / ax / ay))};
                r.imageExtent = VkExtent3D{f.edge, f.edge, f.edge};
                regions.push_back(r);
            }
        }
        return dev.create_image(format, extent(f, stacked), data, std::size_t(f.h.brick_count * brick * texel_bytes), regions);
    }
    // One array of every layer (layer g's at data + g stride) as one image, layer g's texels at z
    // offset g times the atlas image's depth; a zero texel where the file has no layers or no such array.
    tprobe_vk::Image layer_image(const AtlasFile& f, bool stacked, VkFormat format, std::uint32_t texel_bytes, const unsigned char* data,
                                 std::uint64_t stride) {
        const std::uint32_t layers = f.h.layer_count;
        if (!layers || !data) {
            VkBufferImageCopy r{};
            r.imageSubresource = VkImageSubresourceLayers{VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
            r.imageExtent = VkExtent3D{1, 1, 1};
            const std::uint32_t zero[4] = {0, 0, 0, 0};
            return dev.create_image(format, VkExtent3D{1, 1, 1}, zero, texel_bytes, {r});
        }
        const std::uint64_t brick = std::uint64_t(f.edge) * f.edge * f.edge;
        const VkExtent3D one = extent(f, stacked);
        std::vector<VkBufferImageCopy> regions;
        for (std::uint32_t g = 0; g < layers; ++g) {
            VkBufferImageCopy r{};
            r.imageSubresource = VkImageSubresourceLayers{VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
            const std::int32_t z0 = std::int32_t(g * one.depth);
            if (stacked) {
                r.bufferOffset = g * stride;
                r.imageOffset = VkOffset3D{0, 0, z0};
                r.imageExtent = one;
                regions.push_back(r);
                continue;
            }
            for (std::uint32_t s = 0; s < f.h.brick_count; ++s) {
                const std::uint32_t ax = f.h.atlas_bricks[0], ay = f.h.atlas_bricks[1];
                r.bufferOffset = g * stride + s * brick * texel_bytes;
                r.imageOffset = VkOffset3D{std::int32_t(f.edge * (s % ax)), std::int32_t(f.edge * (s / ax % ay)),
                                           z0 + std::int32_t(f.edge * (s / ax / ay))};
                r.imageExtent = VkExtent3D{f.edge, f.edge, f.edge};
                regions.push_back(r);
            }
        }
        return dev.create_image(format, VkExtent3D{one.width, one.height, one.depth * layers}, data,
                                std::size_t((layers - 1) * stride + f.h.brick_count * brick * texel_bytes), regions);
    }
    void upload(const AtlasFile& f, bool stacked) {
        linear = dev.create_sampler(true);
        nearest = dev.create_sampler(false);
        header = dev.create_buffer(sizeof(rt::AtlasHeader), VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT);
        std::memcpy(header.mapped, f.bytes, sizeof(rt::AtlasHeader));
        indirection = dev.create_buffer(f.h.sections[rt::kIndirection].size);
        std::memcpy(indirection.mapped, f.section(rt::kIndirection), std::size_t(f.h.sections[rt::kIndirection].size));
        visibility = dev.create_buffer(f.h.sections[rt::kVisibilityTable].size);
        std::memcpy(visibility.mapped, f.section(rt::kVisibilityTable), std::size_t(f.h.sections[rt::kVisibilityTable].size));
        const VkFormat half4 = VK_FORMAT_R16G16B16A16_SFLOAT;
        for (int k = 0; k < 2; ++k)
            irr[k] = image(f, stacked, half4, 8, f.section(rt::kIrradiance) + 8 * f.texels * std::uint64_t(k));
        probes = image(f, stacked, VK_FORMAT_R32G32B32A32_UINT, 16, f.section(rt::kProbes));
        for (int k = 0; k < 3; ++k) {
            if (f.h.channels & rt::kAtlasSH1) {
                sh[k] = image(f, stacked, half4, 8, f.section(rt::kSH1Textures) + 8 * f.texels * std::uint64_t(k));
            } else { // the shader declares them: a texel of zeros, never read
                VkBufferImageCopy r{};
                r.imageSubresource = VkImageSubresourceLayers{VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
                r.imageExtent = VkExtent3D{1, 1, 1};
                const std::uint16_t zero[4] = {0, 0, 0, 0};
                sh[k] = dev.create_image(half4, VkExtent3D{1, 1, 1}, zero, sizeof zero, {r});
            }
        }
        // tl2: RGBA32UI (bytes 0-15) and RG32UI (16-23), read with texelFetch.
        const VkFormat tl2_formats[2] = {VK_FORMAT_R32G32B32A32_UINT, VK_FORMAT_R32G32_UINT};
        const std::uint32_t tl2_bytes[2] = {16, 8};
        for (int k = 0; k < 2; ++k) {
            if (f.h.channels & rt::kAtlasTl2) {
                tl2[k] = image(f, stacked, tl2_formats[k], tl2_bytes[k], f.bytes + f.h.tl2.offset + 16 * f.texels * std::uint64_t(k));
            } else {
                VkBufferImageCopy r{};
                r.imageSubresource = VkImageSubresourceLayers{VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
                r.imageExtent = VkExtent3D{1, 1, 1};
                const std::uint32_t zero[4] = {0, 0, 0, 0};
                tl2[k] = dev.create_image(tl2_formats[k], VkExtent3D{1, 1, 1}, zero, tl2_bytes[k], {r});
            }
        }
        // The layers' arrays (runtime_atlas.hpp's layer section).
        const rt::AtlasLayerArrays la = rt::atlas_layer_arrays(f.texels, f.h.channels);
        const unsigned char* lb = f.h.layer_count ? f.bytes + f.h.layers.offset + rt::kAtlasLayerTableBytes : nullptr;
        auto at = [&](std::uint64_t offset) { return lb ? lb + offset : nullptr; };
        for (int k = 0; k < 2; ++k)
            layer_irr[k] = layer_image(f, stacked, half4, 8, at(la.irradiance + 8 * f.texels * std::uint64_t(k)), la.stride);
        for (int k = 0; k < 3; ++k)
            layer_sh[k] = layer_image(f, stacked, half4, 8,
                                      (f.h.channels & rt::kAtlasSH1) ? at(la.sh1 + 8 * f.texels * std::uint64_t(k)) : nullptr, la.stride);
        for (int k = 0; k < 2; ++k)
            layer_tl2[k] = layer_image(f, stacked, tl2_formats[k], tl2_bytes[k],
                                       (f.h.channels & rt::kAtlasTl2) ? at(la.tl2 + 16 * f.texels * std::uint64_t(k)) : nullptr, la.stride);
    }
    void release() {
        dev.destroy(header), dev.destroy(indirection), dev.destroy(visibility);
        for (auto& im : irr)
            dev.destroy(im);
        dev.destroy(probes);
        for (auto& im : sh)
            dev.destroy(im);
        for (auto& im : tl2)
            dev.destroy(im);
        for (auto* set : {&layer_irr[0], &layer_irr[1], &layer_sh[0], &layer_sh[1], &layer_sh[2], &layer_tl2[0], &layer_tl2[1]})
            dev.destroy(*set);
        dev.destroy(linear), dev.destroy(nearest);
    }
    std::vector<tprobe_vk::Resource> resources(const tprobe_vk::Buffer& queries, const tprobe_vk::Buffer& results) const {
        std::vector<tprobe_vk::Resource> r(20);
        r[0].buffer = &header;
        r[1].image = &irr[0], r[1].sampler = linear;
        r[2].image = &irr[1], r[2].sampler = linear;
        r[3].image = &probes, r[3].sampler = nearest;
        r[4].buffer = &indirection;
        r[5].buffer = &visibility;
        for (int k = 0; k < 3; ++k)
            r[std::size_t(6 + k)].image = &sh[k], r[std::size_t(6 + k)].sampler = linear;
        for (int k = 0; k < 2; ++k)
            r[std::size_t(9 + k)].image = &tl2[k], r[std::size_t(9 + k)].sampler = nearest;
        for (int k = 0; k < 2; ++k)
            r[std::size_t(11 + k)].image = &layer_irr[k], r[std::size_t(11 + k)].sampler = linear;
        for (int k = 0; k < 3; ++k)
            r[std::size_t(13 + k)].image = &layer_sh[k], r[std::size_t(13 + k)].sampler = linear;
        for (int k = 0; k < 2; ++k)
            r[std::size_t(16 + k)].image = &layer_tl2[k], r[std::size_t(16 + k)].sampler = nearest;
        r[18].buffer = &queries;
        r[19].buffer = &results;
        return r;
    }
};

// Float ulps between two non-negative floats (every channel is clamped at 0).

struct Agreement {
    std::uint64_t values = 0, lit = 0, exact = 0, beyond = 0, answer_mismatch = 0; // channels; bit-equal; beyond the bound
    float max_abs_l = 0, max_rel = 0; // max |gpu - cpu| / L; max relative over channels >= 1% of L
    std::int64_t max_ulps = 0;
    float worst_excess = 0;
    std::string worst;
    void merge(const Agreement& o) {
        values += o.values, lit += o.lit, exact += o.exact, beyond += o.beyond, answer_mismatch += o.answer_mismatch;
        max_abs_l = std::max(max_abs_l, o.max_abs_l), max_rel = std::max(max_rel, o.max_rel), max_ulps = std::max(max_ulps, o.max_ulps);
        if (o.worst_excess > worst_excess || worst.empty()) worst_excess = o.worst_excess, worst = o.worst;
    }
};

struct Report {
    std::map<std::string, Agreement> rows;
    Agreement all;
    std::uint64_t configurations = 0, lit_points = 0;
    std::map<std::string, std::uint64_t> kinds; // points compared, by kind
};

std::string decode_label(int d) {
    return d < 0 ? "own" : decode_name(Decode(d));
}

// The export options of the configurations: bricks 2, 4, 8 with the zonal scalar and SH L1, and
// the 6-scalar T-vector alone (brick 4).
struct Config {
    ExportOptions eo;
    std::string label;
};
std::vector<Config> configs() {
    std::vector<Config> cs;
    for (int brick : {2, 4, 8}) {
        ExportOptions eo;
        eo.zonal = true, eo.sh1 = true, eo.tl2 = true, eo.brick = brick;
        cs.push_back({eo, "zonal+sh1+tl2 brick " + std::to_string(brick)});
    }
    ExportOptions tv;
    tv.zonal = false, tv.sh1 = false, tv.brick = 4;
    cs.push_back({tv, "tvector brick 4"});
    return cs;
}

// Runs `program` over scene s's atlas exported with `eo` in one layout (exact path, or the filtered
// one), for every pass, and compares each result with rt::Atlas::sample (or sample_filtered) into
// `rep`. Returns false (with a warning) when the layout exceeds the device's 3D limit.
bool compare(tprobe_vk::Device& dev, tprobe_vk::Program& program, int s, const Config& cfg, bool stacked, bool filtered, Report& rep0,
             const std::vector<std::uint32_t>& mutants = {0}, std::vector<Report>* mutant_reports = nullptr,
             const std::vector<Pass>& passes = all_passes()) {
    const Baked& b = baked(s);
    AtlasStats as;
    const std::string bytes = export_atlas_bytes(b.vol, cfg.eo, as);
    rt::Atlas atlas;
    REQUIRE(atlas.load(bytes.data(), bytes.size()) == rt::AtlasStatus::ok);
    REQUIRE(atlas.brick_size() == cfg.eo.brick);
    const AtlasFile f(bytes);
    const VkExtent3D ext = GpuAtlas::extent(f, stacked);
    const std::uint32_t limit = dev.limits().maxImageDimension3D;
    if (ext.width > limit || ext.height > limit || ext.depth > limit) {
        WARN(kScenes[s].path << " " << cfg.label << (stacked ? " stacked" : "") << ": " << ext.width << "x" << ext.height << "x"
                             << ext.depth << " texels exceed maxImageDimension3D " << limit << " (not run)");
        return false;
    }
    const GpuAtlas gpu_atlas(dev, f, stacked);

    // The queries this run compares: all of them (the filtered variant ignores the backface
    // weight and visibility options).
    const std::vector<Query>& qs = b.queries;
    const std::size_t nq = qs.size(), np = passes.size();
    RunBuffers buf(dev); // no grid: the shader reads the atlas's textures
    buf.queries = dev.create_buffer(nq * sizeof(GpuQuery));
    auto* gq = static_cast<GpuQuery*>(buf.queries.mapped);
    for (std::size_t i = 0; i < nq; ++i) {
        const Query& q = qs[i];
        gq[i] = to_gpu(q);
    }
    const std::size_t nm = mutants.size();
    buf.results = dev.create_buffer(nq * np * nm * 16);
    const std::vector<tprobe_vk::Dispatch> ds = parity_dispatches(
        nq, np, mutants,
        [&](std::size_t k) {
            return std::vector<std::uint32_t>{std::uint32_t(passes[k].decode), passes[k].sh1 ? 1u : 0u, filtered ? 1u : 0u};
        },
        [&](std::size_t k) -> const std::vector<float>& { return passes[k].layer_weights; });
    program.run(gpu_atlas.resources(buf.queries, buf.results), ds);
    const float* gpu = static_cast<const float*>(buf.results.mapped);

    // The C++ answers; L from the first pass's lit points.
    std::vector<std::array<float, 4>> cpu(nq * np);
    double lsum = 0;
    std::size_t lcount = 0;
    for (std::size_t k = 0; k < np; ++k)
        for (std::size_t i = 0; i < nq; ++i) {
            rt::SampleOptions o = qs[i].o;
            o.decode = passes[k].decode;
            o.use_sh1 = passes[k].sh1;
            o.layer_weights = passes[k].layer_weights.data();
            o.layer_weight_count = int(passes[k].layer_weights.size());
            auto& c = cpu[k * nq + i];
            const bool lit = filtered ? atlas.sample_filtered(qs[i].p, qs[i].n, c.data(), o) : atlas.sample(qs[i].p, qs[i].n, c.data(), o);
            c[3] = lit ? 1.0f : 0.0f;
            if (k == 0 && c[0] + c[1] + c[2] > 0) lsum += (c[0] + c[1] + c[2]) / 3.0, ++lcount;
        }
    REQUIRE(lcount > nq / 4);
    const float L = float(lsum / double(lcount));
    const float rel = filtered ? kFilterRel : kRel, abs_l = filtered ? kFilterAbs : kAbs;
    for (std::size_t m = 0; m < nm; ++m) {
        Report& rep = mutant_reports ? (*mutant_reports)[m] : rep0;
        ++rep.configurations;
        rep.lit_points += lcount;
        for (const Query& q : qs)
            ++rep.kinds[q.kind];
        for (std::size_t k = 0; k < np; ++k) {
            const Pass& pass = passes[k];
            const bool sh = pass.sh1 && atlas.has_sh1();
            std::string key = sh ? "sh1 (any decode)"
                                 : (pass.decode < 0 ? "own=" + std::string(decode_name(Decode(f.h.decode))) : decode_label(pass.decode));
            if (!pass.layer_weights.empty()) key += ", weighted";
            Agreement a;
            for (std::size_t i = 0; i < nq; ++i) {
                const float* g = gpu + 4 * ((m * np + k) * nq + i);
                const auto& c = cpu[k * nq + i];
                const Query& q = qs[i];
                if ((g[3] != 0.0f) != (c[3] != 0.0f)) ++a.answer_mismatch;
                for (int ch = 0; ch < 3; ++ch) {
                    const float x = g[ch], y = c[ch], big = std::max(std::fabs(x), std::fabs(y)), diff = std::fabs(x - y);
                    ++a.values;
                    a.lit += big > 0;
                    a.exact += x == y;
                    a.max_abs_l = std::max(a.max_abs_l, diff / L);
                    if (big >= 0.01f * L) a.max_rel = std::max(a.max_rel, diff / big), a.max_ulps = std::max(a.max_ulps, ulps(x, y));
                    const float bound = rel * big + abs_l * L;
                    float excess = diff / bound;
                    if (!(diff <= bound)) ++a.beyond, excess = std::isnan(excess) ? INFINITY : excess;
                    if (excess > a.worst_excess || a.worst.empty()) {
                        a.worst_excess = excess;
                        std::ostringstream w;
                        w.precision(9);
                        w << kScenes[s].path << " [" << cfg.label << (stacked ? ", stacked" : "") << "] decode "
                          << decode_label(pass.decode) << " use_sh1 " << pass.sh1 << ", query " << i << " (" << q.kind << ") p (" << q.p[0]
                          << ", " << q.p[1] << ", " << q.p[2] << ") n (" << q.n[0] << ", " << q.n[1] << ", " << q.n[2] << ") visibility "
                          << q.o.visibility << " backface " << q.o.backface_weight << ": channel " << ch << " gpu " << x << " cpu " << y
                          << " (" << excess << " x the bound; L " << L << ")";
                        a.worst = w.str();
                    }
                }
            }
            rep.rows[key].merge(a);
            rep.all.merge(a);
        }
    }
    return true;
}

void print_report(const std::string& what, const tprobe_vk::Device& dev, const Report& r, float rel, float abs_l, double seconds) {
    std::printf("%s on %s (driver %s): %llu configurations, %llu channels (%llu lit, %.1f%% bit for bit), %llu beyond the bound "
                "(|gpu - cpu| <= %g max(|gpu|, |cpu|) + %g L), %llu answers (lit or not) differing; max |gpu - cpu| / L %.3g, max relative "
                "%.3g (%lld ulps) over channels >= 1%% of L, worst %.3g of the bound; %.1f s\n",
                what.c_str(), dev.name().c_str(), dev.driver().c_str(), (unsigned long long)r.configurations,
                (unsigned long long)r.all.values, (unsigned long long)r.all.lit,
                100.0 * double(r.all.exact) / double(std::max<std::uint64_t>(r.all.values, 1)), (unsigned long long)r.all.beyond,
                double(rel), double(abs_l), (unsigned long long)r.all.answer_mismatch, double(r.all.max_abs_l), double(r.all.max_rel),
                (long long)r.all.max_ulps, double(r.all.worst_excess), seconds);
    std::printf("  points per configuration, by kind:");
    for (const auto& [kind, n] : r.kinds)
        std::printf(" %s %.0f", kind.c_str(), double(n) / double(std::max<std::uint64_t>(r.configurations, 1)));
    std::printf("\n  %-22s %9s %9s %8s %9s %9s %6s %8s %6s\n", "decode", "channels", "lit", "bitexact", "max d/L", "max rel", "ulps",
                "of bound", "beyond");
    for (const auto& [key, a] : r.rows)
        std::printf("  %-22s %9llu %9llu %7.1f%% %9.3g %9.3g %6lld %8.3g %6llu\n", key.c_str(), (unsigned long long)a.values,
                    (unsigned long long)a.lit, 100.0 * double(a.exact) / double(std::max<std::uint64_t>(a.values, 1)), double(a.max_abs_l),
                    double(a.max_rel), (long long)a.max_ulps, double(a.worst_excess), (unsigned long long)a.beyond);
    std::fflush(stdout);
}

// The paths of the rule the queries take (query's blend_at: the same rule on the baked volume), so
// that the comparison is known to cover them.
struct Paths {
    int fallback = 0, hidden = 0, handover = 0, coarse = 0, renormalised = 0;
    void add(const Paths& o) {
        fallback += o.fallback, hidden += o.hidden, handover += o.handover, coarse += o.coarse, renormalised += o.renormalised;
    }
};
Paths paths_of(const Baked& b) {
    Paths n;
    for (const Query& q : b.queries) {
        try {
            const Blend bl = blend_at(b.vol, Vec3d{q.p[0], q.p[1], q.p[2]}, Vec3d{q.n[0], q.n[1], q.n[2]}, q.o);
            n.fallback += bl.fallback, n.hidden += bl.hidden, n.coarse += (bl.levels & ~1u) != 0;
            n.handover += (bl.levels & (bl.levels - 1u)) != 0; // two levels or more blended
            n.renormalised += bl.levels != 0 && bl.coverage < 1.0f;
        } catch (const std::exception&) { // no probe around the point
        }
    }
    return n;
}

// Both layouts' programs; every configuration of every scene through one of them.
void run_all(bool filtered, Language lang = Language::glsl) {
    tprobe_vk::Device* dev = nullptr;
    if (!ready(dev)) return;
    REQUIRE(dev->can_sample(VK_FORMAT_R16G16B16A16_SFLOAT, true));
    REQUIRE(dev->can_sample(VK_FORMAT_R32G32B32A32_UINT, false));
    const auto t0 = std::chrono::steady_clock::now();
    const std::string work =
        tprobe_test::temp_dir(std::string(filtered ? "vulkan-atlas-filtered" : "vulkan-atlas") + (lang == Language::hlsl ? "-hlsl" : ""));
    Report rep;
    Paths paths;
    int stacked_runs = 0, multi_level = 0;
    try {
        tprobe_vk::Program atlas_layout(*dev, compile(work, false, "", lang), binding_types());
        tprobe_vk::Program stacked_layout(*dev, compile(work, true, "", lang), binding_types());
        for (int s = 0; s < kSceneCount; ++s) {
            multi_level += baked(s).vol.levels > 1;
            paths.add(paths_of(baked(s)));
            const std::vector<Config> cs = configs();
            for (std::size_t c = 0; c < cs.size(); ++c) {
                // The stacked layout for every other configuration (the bricks of 2 and 8 of the
                // first scene, 4 of the second, ...), the atlas texture for the rest.
                const bool stacked = (c + std::size_t(s)) % 2 == 1;
                const bool ran = compare(*dev, stacked ? stacked_layout : atlas_layout, s, cs[c], stacked, filtered, rep);
                if (!ran) REQUIRE(compare(*dev, atlas_layout, s, cs[c], false, filtered, rep));
                stacked_runs += ran && stacked;
            }
        }
    } catch (const tprobe_vk::Error& e) {
        FAIL("Vulkan: " << e.what());
    }
    const float rel = filtered ? kFilterRel : kRel, abs_l = filtered ? kFilterAbs : kAbs;
    print_report(std::string(filtered ? "vulkan atlas, hardware-filtered variant" : "vulkan atlas, exact path") +
                     (lang == Language::hlsl ? ", HLSL" : ""),
                 *dev, rep, rel, abs_l, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    if (!filtered)
        std::printf("  the rule's paths among the %d points: visibility fallback %d, nothing sees the point %d, a coarser level %d, "
                    "two levels or more %d, renormalised outside the bounds %d\n",
                    kSceneCount * kPointsPerScene, paths.fallback, paths.hidden, paths.coarse, paths.handover, paths.renormalised);
    std::fflush(stdout);
    INFO("worst: " << rep.all.worst);
    CHECK(multi_level >= 1);
    CHECK(paths.fallback > 0);
    CHECK(paths.coarse > 0);
    CHECK(paths.handover > 0);
    CHECK(stacked_runs >= 2);
    CHECK(rep.all.lit > rep.all.values / 2);
    CHECK(rep.all.answer_mismatch == 0);
    CHECK(rep.all.beyond == 0);
    // On lavapipe (LLVM's IEEE sqrt and division) only pow, in the geomerics and blend decodes,
    // rounds differently: every other decode and SH L1 agree bit for bit.
    if (!filtered && dev->name().find("llvmpipe") != std::string::npos)
        for (const auto& [key, a] : rep.rows) {
            if (key.find("geomerics") != std::string::npos || key.find("blend") != std::string::npos) continue;
            INFO("decode " << key << " on llvmpipe: " << a.values - a.exact << " channels differ from the C++ bits");
            CHECK(a.exact == a.values);
        }
    std::filesystem::remove_all(work);
}

// Mutations of runtime_atlas.glsl for the last test case: in `context` (found exactly once there),
// `right` (its first occurrence in it) becomes TPROBE_MUTANT(k, wrong, right). Each is a slip of
// 1e-5 to 1e-4 relative (arithmetic constants: 1e-5 where the constant scales the answer, more
// where it enters through a sum or an exponent) or 1% (thresholds, bands and the fallback's share,
// whose effect reaches only some points).
const Mutation kMutations[] = {
    {"YCoCg to RGB: Cg * 0.5 as 0.5001", "precise float t = Y - Cg * 0.5;", "0.5", "0.5001"},
    {"geomerics: exponent 1 + 2r as 1 + 2.0001r", "precise float p = 1.0 + 2.0 * r;", "2.0", "2.0001"},
    {"zonal: A = 15/32 z times 1.00001", "precise float A = 0.46875 * z", "0.46875", "0.4687547"},
    {"SH L1: Y1 times 1.00001", "2.09439516 * (0.488602519 * n.y)", "0.488602519", "0.488607405"},
    {"1 / exposure times 1.00001", "precise float inv_exposure = 1.0 / uintBitsToFloat", "1.0", "1.00001"},
    {"backface weight: (cos + 1) * 0.5 as 0.50005", "(on / sqrt(d2) + 1.0) * 0.5", "0.5", "0.50005"},
    {"octahedral normals: 2/255 times 1.00001", "float(lo) * 0.00784313772 - 1.0", "0.00784313772", "0.00784321615"},
    {"visibility: fade band 0.05 as 0.0505", "1.0 / (0.0500000007 * c1)", "0.0500000007", "0.0505"},
    {"fallback: its share alpha = visible / 5% as / 5.05%", "precise float alpha = share_visible / 0.05;", "0.05", "0.0505"},
    {"fallback: radius^2 2.25 as 2.2725", "precise float fall = (1.0 - r2 / 2.25)", "2.25", "2.2725"},
    {"levels: hand-over slope 4/3 times 1.01", "presence * 1.33333337", "1.33333337", "1.34666667"},
    {"tl2: luma L2 step 1/127 times 1.0001", "TPROBE_ATLAS_TL2_LUMA_SCALE_BASE + int(scales & 7u)) * 0.00787401572", "0.00787401572",
     "0.00787480312"},
    {"tl2: Cg step 1/127 times 1.0001", "4 * int(scales >> 6u)) * 0.00787401572", "0.00787401572", "0.00787480312"},
    {"tl2: the dominant light's a_4 = ratio^5 times 1.0001", "precise float missing = power * ((r2 * r2) * ratio);", "((r2 * r2) * ratio)",
     "((r2 * r2) * ratio * 1.0001)"},
    {"tl2: the truncated cosine's 5/32 as 0.156252", "0.5 * mu + 0.15625 * ((3.0 * mu) * mu - 1.0)", "0.15625", "0.156252"},
    {"SH L2: Y2b times 1.0001", "0.31539157 * ((3.0 * n.z)", "0.31539157", "0.315423109"},
    {"surface presence: ramp slope times 1.001", "precise float e = (0.300000012 - gap) * 4.99999952;", "4.99999952", "5.00499952"},
};
constexpr int kMutationCount = int(sizeof kMutations / sizeof kMutations[0]);

} // namespace

TEST_CASE("vulkan atlas: runtime_atlas.glsl on lavapipe matches rt::Atlas::sample", "[vulkan][glsl][atlas]") {
    run_all(false);
}

// The bound is tight: every mutated copy of runtime_atlas.glsl exceeds it on the courtyard's atlas.
TEST_CASE("vulkan atlas: parity fails on mutated copies of runtime_atlas.glsl", "[vulkan][glsl][atlas]") {
    tprobe_vk::Device* dev = nullptr;
    if (!ready(dev)) return;
    const auto t0 = std::chrono::steady_clock::now();
    std::string glsl = tprobe_test::read_bytes(tprobe_test::source_path("include/tprobe/runtime/runtime_atlas.glsl"));
    for (int k = 0; k < kMutationCount; ++k) {
        const Mutation& m = kMutations[k];
        INFO("mutation " << k + 1 << ", " << m.what << ": its context `" << m.context << "` must occur exactly once in runtime_atlas.glsl");
        REQUIRE(count_of(glsl, m.context) == 1);
        const std::size_t at = glsl.find(m.context), in = std::string(m.context).find(m.right);
        REQUIRE(in != std::string::npos);
        glsl.replace(at + in, std::strlen(m.right), "TPROBE_MUTANT(" + std::to_string(k + 1) + "u, " + m.wrong + ", " + m.right + ")");
    }
    const std::string work = tprobe_test::temp_dir("vulkan-atlas-mutants");
    const std::string shadow = work + "/shadow";
    std::filesystem::create_directories(shadow + "/tprobe/runtime");
    tprobe_test::write_text(shadow + "/tprobe/runtime/runtime_atlas.glsl", glsl);
    std::vector<std::uint32_t> mutants;
    for (int k = 0; k <= kMutationCount; ++k)
        mutants.push_back(std::uint32_t(k));
    std::vector<Report> reps(mutants.size());
    Report unused;
    try {
        tprobe_vk::Program program(*dev, compile(work, false, shadow), binding_types());
        // The courtyard (several levels), with every channel.
        REQUIRE(compare(*dev, program, 1, configs()[1], false, false, unused, mutants, &reps));
    } catch (const tprobe_vk::Error& e) {
        FAIL("Vulkan: " << e.what());
    }
    std::printf("vulkan atlas mutants on %s (%.1f s): channels beyond the bound, of %llu\n", dev->name().c_str(),
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), (unsigned long long)reps[0].all.values);
    check_mutants(reps, kMutations, kMutationCount);
    std::filesystem::remove_all(work);
}

TEST_CASE("vulkan atlas: the hardware-filtered variant matches rt::Atlas::sample_filtered", "[vulkan][glsl][atlas]") {
    run_all(true);
}

TEST_CASE("vulkan atlas: runtime_atlas.hlsl through glslang's HLSL front end matches rt::Atlas::sample", "[vulkan][hlsl][atlas]") {
    run_all(false, Language::hlsl);
}

TEST_CASE("vulkan atlas: the hardware-filtered variant in HLSL matches rt::Atlas::sample_filtered", "[vulkan][hlsl][atlas]") {
    run_all(true, Language::hlsl);
}

TEST_CASE("vulkan atlas: runtime_atlas.glsl and runtime_atlas.hlsl with light-group weights match rt::Atlas, exact and filtered",
          "[vulkan][glsl][hlsl][atlas][layers]") {
    tprobe_vk::Device* dev = nullptr;
    if (!ready(dev)) return;
    const auto t0 = std::chrono::steady_clock::now();
    // Both layers weighted, one off, both off; the file's decode, three others, and SH L1.
    std::vector<Pass> passes;
    for (const std::vector<float>& w :
         {std::vector<float>{1, 1}, std::vector<float>{0.3f, 1.5f}, std::vector<float>{0, 2}, std::vector<float>{0, 0}})
        for (int d : {-1, int(Decode::geomerics), int(Decode::tz), int(Decode::hallucinated)})
            passes.push_back({d, false, w});
    passes.push_back({-1, true, {0.5f, 2}});
    std::vector<Pass> one; // a stored subset: the second group's layer alone, the first's light in the rest
    for (const float w : {0.0f, 0.4f, 3.0f})
        one.push_back({-1, false, {w}});
    std::uint64_t values = 0;
    int runs = 0;
    for (const Language lang : {Language::glsl, Language::hlsl})
        for (const bool filtered : {false, true}) {
            // HLSL's filtered variant is the GLSL code with textureLod mapped, which the unweighted
            // HLSL test runs.
            if (lang == Language::hlsl && filtered) continue;
            ++runs;
            const std::string work = tprobe_test::temp_dir("vulkan-atlas-layers");
            Report rep;
            try {
                tprobe_vk::Program atlas_layout(*dev, compile(work, false, "", lang), binding_types());
                tprobe_vk::Program stacked_layout(*dev, compile(work, true, "", lang), binding_types());
                for (int s = 0; s < kSceneCount; ++s) {
                    const Config all = configs()[1], plain = configs()[3]; // every channel (brick 4), the T-vector alone
                    REQUIRE(compare(*dev, atlas_layout, s, all, false, filtered, rep, {0}, nullptr, passes));
                    REQUIRE(compare(*dev, stacked_layout, s, plain, true, filtered, rep, {0}, nullptr, passes));
                    Config subset = all;
                    subset.eo.layers = {baked(s).vol.layer_names[1]};
                    subset.label += ", one layer";
                    REQUIRE(compare(*dev, atlas_layout, s, subset, false, filtered, rep, {0}, nullptr, one));
                }
            } catch (const tprobe_vk::Error& e) {
                FAIL("Vulkan: " << e.what());
            }
            const float rel = filtered ? kFilterRel : kRel, abs_l = filtered ? kFilterAbs : kAbs;
            print_report(std::string("vulkan atlas with light-group weights, ") + (filtered ? "hardware-filtered variant" : "exact path") +
                             (lang == Language::hlsl ? ", HLSL" : ""),
                         *dev, rep, rel, abs_l, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
            INFO("worst: " << rep.all.worst);
            CHECK(rep.all.lit > rep.all.values / 3);
            CHECK(rep.all.answer_mismatch == 0);
            CHECK(rep.all.beyond == 0);
            values += rep.all.values;
            std::filesystem::remove_all(work);
        }
    CHECK(values >= std::uint64_t(3 * kPointsPerScene) * std::uint64_t(runs) * kSceneCount * (2 * passes.size() + one.size()));
}

// runtime_atlas.hlsl's own lines (its resources and the GLSL texture calls it maps): copies with
// one of them wrong fail the parity (the shared GLSL names are runtime.hlsl's mutants').
TEST_CASE("vulkan atlas: parity fails on mutated copies of runtime_atlas.hlsl", "[vulkan][hlsl][atlas]") {
    tprobe_vk::Device* dev = nullptr;
    if (!ready(dev)) return;
    const std::string hlsl = tprobe_test::read_bytes(tprobe_test::source_path("include/tprobe/runtime/runtime_atlas.hlsl"));
    const std::pair<const char*, const char*> mutations[] = {
        {"#define texelFetch(tex, texel, lod) (tex).Load(int4((texel), (lod)))",
         "#define texelFetch(tex, texel, lod) (tex).Load(int4((texel).yxz, (lod)))"},
        {"[[vk::binding(TPROBE_ATLAS_BINDING + 1, TPROBE_ATLAS_SET)]] Texture3D<float4> tprobe_atlas_irradiance0;",
         "[[vk::binding(TPROBE_ATLAS_BINDING + 2, TPROBE_ATLAS_SET)]] Texture3D<float4> tprobe_atlas_irradiance0;"}};
    for (const auto& [right, wrong] : mutations) {
        INFO("mutation: `" << right << "` as `" << wrong << "`");
        REQUIRE(count_of(hlsl, right) == 1);
        std::string text = hlsl;
        text.replace(text.find(right), std::strlen(right), wrong);
        const std::string work = tprobe_test::temp_dir("vulkan-atlas-hlsl-mutant"), shadow = work + "/shadow";
        std::filesystem::create_directories(shadow + "/tprobe/runtime");
        std::filesystem::copy(tprobe_test::source_path("include/tprobe/runtime"), shadow + "/tprobe/runtime",
                              std::filesystem::copy_options::overwrite_existing | std::filesystem::copy_options::recursive);
        tprobe_test::write_text(shadow + "/tprobe/runtime/runtime_atlas.hlsl", text);
        Report rep;
        try {
            tprobe_vk::Program program(*dev, compile(work, false, shadow, Language::hlsl), binding_types());
            REQUIRE(compare(*dev, program, 1, configs()[1], false, false, rep));
        } catch (const tprobe_vk::Error& e) {
            FAIL("Vulkan: " << e.what());
        }
        CHECK(rep.all.beyond > rep.all.values / 100);
        std::filesystem::remove_all(work);
    }
}

#endif
