// tprobe (internal): a KTX 2.0 file writer for uncompressed 2D and 3D textures of one mip level
// (Khronos, "KTX File Format Specification", version 2.0; its data format descriptor from the
// "Khronos Data Format Specification" 1.3, section 5, basic descriptor block). The level is the
// texels as given, or Zstandard-supercompressed (KTX2 section 3.12.3, scheme 2).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace tprobe {

// The formats the KTX2 export writes, by their VkFormat values (Vulkan specification, VkFormat).
enum class Ktx2Format : std::uint32_t {
    r8g8b8a8_unorm = 37,
    r16g16b16a16_sfloat = 97,
    r32_uint = 98,
    r32g32_uint = 101,
    r32g32b32a32_uint = 107,
    r32g32b32a32_sfloat = 109,
};
constexpr int kKtx2FormatCount = 6;

// Bytes per texel, per channel, and the channel count of a format.
std::uint32_t ktx2_texel_bytes(Ktx2Format f);
std::uint32_t ktx2_type_size(Ktx2Format f);
std::uint32_t ktx2_channels(Ktx2Format f);
const char* ktx2_format_name(Ktx2Format f); // "RGBA8", "RGBA16F", "R32UI", ...

struct Ktx2Image {
    Ktx2Format format = Ktx2Format::r32_uint;
    std::uint32_t width = 1, height = 1, depth = 0; // depth 0: a 2D texture
    const void* texels = nullptr;                   // width * height * max(depth, 1) texels, x fastest, then y, then z
};

// Zstandard's levels (ZSTD_minCLevel() reaches below 1, into its fast modes, which we do not offer).
constexpr int kKtx2ZstdMinLevel = 1, kKtx2ZstdMaxLevel = 22;

// The whole file: identifier, header, index, one level, the data format descriptor, the
// key/value data (KTXwriter plus `extra`, sorted by key as the specification requires) and the
// texels, Zstandard-compressed at `zstd_level` (1-22) or as they are (0). The same texels and level
// give the same bytes (one-shot, single-threaded compression). Throws tprobe::Error on a zero
// extent or a level outside 0-22.
std::string ktx2_file(const Ktx2Image& image, const std::string& writer, const std::vector<std::pair<std::string, std::string>>& extra = {},
                      int zstd_level = 0);

} // namespace tprobe
