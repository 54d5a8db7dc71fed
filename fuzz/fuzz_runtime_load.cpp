// libFuzzer target: the runtime loader and sampler on arbitrary bytes. Built with clang
// (-fsanitize=fuzzer,address,undefined) by scripts/fuzz.sh; starting corpus in fuzz/corpus/runtime.
#include <tprobe/runtime/runtime.hpp>
#include <tprobe/runtime/runtime_sky.hpp>

#include <cstdint>
#include <cstring>
#include <memory>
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
        // The glossy lookup, every method (each reads its own part of the record).
        const float view[3] = {0.3f, 1.0f, -0.2f}, f0[3] = {1.0f, 0.8f, 0.5f};
        tprobe::rt::SampleOptions glossy = i % 2 ? weighted : tprobe::rt::SampleOptions{};
        glossy.specular = i % (tprobe::specular::kMethodCount + 1) - 1;
        vol.sample_specular(p, n, view, float(i) / 15.0f, f0, rgb, glossy);
    }
    // With sky visibility: relit under twice its own sky (every record and layer rewritten), and
    // the result loads and samples.
    if (vol.has_sky()) {
        auto sky = std::make_unique<tprobe::rt::SkyProjection>();
        for (int c = 0; c < tprobe::rt::kSkyCellCount; ++c) {
            vol.sky_cell(c, sky->cells[c]);
            for (int k = 0; k < 9; ++k)
                for (int ch = 0; ch < 3; ++ch)
                    sky->cells[c][k][ch] *= 2.0f;
        }
        std::vector<unsigned char> relit;
        tprobe::rt::SkyRelightStats st;
        const tprobe::rt::SkyRelight r = tprobe::rt::relight_sky(buf.data(), buf.size(), *sky, relit, st);
        if (r == tprobe::rt::SkyRelight::bad_sky) return 0; // twice a cell near the float limit
        if (r != tprobe::rt::SkyRelight::ok) __builtin_trap();
        const tprobe::rt::AlignedBytes out(relit.data(), relit.size());
        tprobe::rt::Volume again;
        if (again.load(out.data(), out.size()) != tprobe::rt::Status::ok) __builtin_trap(); // a file that loaded relights to one that loads
        float rgb[3];
        again.sample(n, n, rgb);
    }
    return 0;
}
