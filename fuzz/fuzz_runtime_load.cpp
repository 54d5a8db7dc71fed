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
    for (int i = 0; i < 16; ++i) {
        const float p[3] = {float(i) * 37.0f, float(i % 4) * 91.0f, float(i % 7) * 53.0f};
        float rgb[3];
        vol.sample(p, n, rgb);
    }
    return 0;
}
