// libFuzzer target: the runtime loader and sampler on arbitrary bytes. Built with clang
// (-fsanitize=fuzzer,address,undefined) by scripts/fuzz.sh; starting corpus in fuzz/corpus/runtime.
#include <tprobe/runtime/runtime.hpp>

#include <cstdint>
#include <cstring>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    // The runtime's contract asks for a 32-byte aligned buffer; give it one.
    const tprobe::rt::AlignedBytes buf(data, size);
    tprobe::rt::Volume vol;
    if (vol.load(buf.data(), buf.size()) != tprobe::rt::Status::ok) return 0;
    const float n[3] = {0, 1, 0};
    // With light-group layers, weighted lookups too (each layer's record read and blended).
    const float weights[tprobe::rt::kMaxLayers] = {0.5f, 2.0f, 0.0f, 1.0f, 3.0f, 0.25f, 1.5f, 0.75f};
    tprobe::rt::SampleOptions weighted;
    weighted.layer_weights = weights;
    weighted.layer_weight_count = vol.layer_count();
    for (int i = 0; i < 16; ++i) {
        const float p[3] = {float(i) * 37.0f, float(i % 4) * 91.0f, float(i % 7) * 53.0f};
        float rgb[3];
        vol.sample(p, n, rgb);
        if (vol.layer_count()) vol.sample(p, n, rgb, weighted);
    }
    return 0;
}
