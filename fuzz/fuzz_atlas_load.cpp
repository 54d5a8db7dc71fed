// libFuzzer target: the brick-atlas loader and sampler (runtime_atlas.hpp) on arbitrary bytes. Built
// with clang (-fsanitize=fuzzer,address,undefined) by scripts/fuzz.sh; starting corpus in
// fuzz/corpus/atlas. The checksum is skipped (TPROBE_RT_FUZZING) so mutations reach the structural checks.
#include <tprobe/runtime/runtime_atlas.hpp>

#include <cstdint>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    // Any alignment is allowed: copy to a buffer one byte off to exercise it.
    std::vector<std::uint8_t> buf(size + 1);
    for (std::size_t i = 0; i < size; ++i) buf[i + 1] = data[i];
    tprobe::rt::Atlas atlas;
    if (atlas.load(buf.data() + 1, size) != tprobe::rt::AtlasStatus::ok) return 0;
    const float n[3] = {0, 1, 0};
    tprobe::rt::AtlasSampler sampler(atlas);
    for (int i = 0; i < 16; ++i) {
        const float p[3] = {float(i) * 37.0f, float(i % 4) * 91.0f, float(i % 7) * 53.0f};
        float rgb[3];
        atlas.sample(p, n, rgb);
        sampler.sample(p, n, rgb);
    }
    return 0;
}
