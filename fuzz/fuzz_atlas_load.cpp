// libFuzzer target: the brick-atlas loader and sampler (runtime_atlas.hpp) on arbitrary bytes. Built
// with clang (-fsanitize=fuzzer,address,undefined) by scripts/fuzz.sh; starting corpus in
// fuzz/corpus/atlas. The checksum is skipped (TPROBE_RT_FUZZING) so mutations reach the structural checks.
#include <tprobe/runtime/runtime_atlas.hpp>

#include <cstdint>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    // Any alignment is allowed: copy to a buffer one byte off to exercise it.
    std::vector<std::uint8_t> buf(size + 1);
    for (std::size_t i = 0; i < size; ++i)
        buf[i + 1] = data[i];
    tprobe::rt::Atlas atlas;
    if (atlas.load(buf.data() + 1, size) != tprobe::rt::AtlasStatus::ok) return 0;
    const float n[3] = {0, 1, 0};
    tprobe::rt::AtlasSampler sampler(atlas);
    // Spread points, then a run of close ones (which sample_many takes in its lanes).
    float ps[32][3], ns[32][3], many[32][3];
    const float h = atlas.level_spacing(0);
    for (int i = 0; i < 32; ++i) {
        const float spread[3] = {float(i) * 37.0f, float(i % 4) * 91.0f, float(i % 7) * 53.0f};
        const float close[3] = {h * (0.5f + 0.07f * float(i - 16)), h * 0.5f, h * 0.25f};
        for (int a = 0; a < 3; ++a)
            ps[i][a] = i < 16 ? spread[a] : close[a], ns[i][a] = n[a];
    }
    // Without weights, and with light-group weights where the atlas has layers (one negative).
    const float weights[tprobe::rt::kMaxLayers] = {0.5f, 2.0f, -0.25f, 1.0f, 0.0f, 3.0f, 1.5f, 0.75f};
    for (int weighted = 0; weighted < (atlas.layer_count() > 0 ? 2 : 1); ++weighted) {
        tprobe::rt::SampleOptions o;
        if (weighted) o.layer_weights = weights, o.layer_weight_count = atlas.layer_count();
        sampler.reset();
        atlas.sample_many(&ps[0][0], &ns[0][0], 32, &many[0][0], o);
        for (int i = 0; i < 32; ++i) {
            float rgb[3], rgb2[3];
            atlas.sample(ps[i], n, rgb, o);
            sampler.sample(ps[i], n, rgb2, o);
            // The glossy lookup, every method in turn.
            const float view[3] = {0.3f, 1.0f, -0.2f}, f0[3] = {1.0f, 0.8f, 0.5f};
            tprobe::rt::SampleOptions glossy = o;
            glossy.specular = i % (tprobe::specular::kMethodCount + 1) - 1;
            float spec[3];
            atlas.sample_specular(ps[i], n, view, float(i) / 31.0f, f0, spec, glossy);
            for (int a = 0; a < 3; ++a)
                if (!(rgb[a] == many[i][a]) && !(rgb[a] != rgb[a] && many[i][a] != many[i][a]))
                    __builtin_trap(); // the lanes' bits are sample()'s
        }
        // The filtered lookup: its batches (the AVX2 lanes where the CPU has them) answer the same
        // points as one-at-a-time lookups, with no out-of-bounds read on any file load() accepts.
        float filtered[32][3];
        const std::size_t answered = atlas.sample_many_filtered(&ps[0][0], &ns[0][0], 32, &filtered[0][0], o);
        std::size_t one_by_one = 0;
        for (int i = 0; i < 32; ++i) {
            float rgb[3];
            one_by_one += atlas.sample_filtered(ps[i], ns[i], rgb, o);
        }
        if (answered != one_by_one) __builtin_trap();
    }
    return 0;
}
