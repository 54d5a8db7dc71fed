#include "io/ktx2.hpp"

#include "tprobe/error.hpp"

#include <zstd.h>

#include <algorithm>
#include <cstring>
#include <memory>

namespace tprobe {

namespace {

void put32(std::string& s, std::uint32_t v) {
    for (int i = 0; i < 4; ++i)
        s.push_back(char((v >> (8 * i)) & 0xffu));
}
void put64(std::string& s, std::uint64_t v) {
    put32(s, std::uint32_t(v)), put32(s, std::uint32_t(v >> 32));
}
void pad_to(std::string& s, std::size_t alignment) {
    while (s.size() % alignment)
        s.push_back('\0');
}
void set32(std::string& s, std::size_t at, std::uint32_t v) {
    for (int i = 0; i < 4; ++i)
        s[at + std::size_t(i)] = char((v >> (8 * i)) & 0xffu);
}
void set64(std::string& s, std::size_t at, std::uint64_t v) {
    set32(s, at, std::uint32_t(v)), set32(s, at + 4, std::uint32_t(v >> 32));
}

bool is_float(Ktx2Format f) {
    return f == Ktx2Format::r16g16b16a16_sfloat || f == Ktx2Format::r32g32b32a32_sfloat;
}

// The data format descriptor (KDF 1.3 section 5): dfdTotalSize, then one basic descriptor block
// of 24 bytes plus 16 per sample, a sample per channel. RGBSDA colour model (1), BT.709 primaries
// (1) and a linear transfer (1), as the Vulkan formats without _SRGB are; straight alpha (flags 0);
// a 1x1x1 texel block (dimensions stored minus one: 0); bytesPlane0 the texel's bytes. A sample:
// bitOffset (16 bits), bitLength - 1 (8), channelType (8: the channel id, R 0, G 1, B 2, A 15, with
// the qualifiers FLOAT 0x80 and SIGNED 0x40 for signed floats), samplePosition 0 (4 bytes),
// sampleLower and sampleUpper: -1.0f and 1.0f for floats, 0 and 1 for unnormalised integers, 0
// and 255 for 8-bit normalised ones (section 5.18, the values that mean "lower" and "upper": 1
// for an integer read as it is, 2^8 - 1 for one read as 1.0).
std::string data_format_descriptor(Ktx2Format f) {
    const std::uint32_t channels = ktx2_channels(f), bits = 8 * ktx2_type_size(f);
    const std::uint32_t block_size = 24 + 16 * channels;
    std::string d;
    put32(d, 4 + block_size);                   // dfdTotalSize
    put32(d, 0);                                // vendorId 0 (Khronos), descriptorType 0 (basic)
    put32(d, 2u | (block_size << 16));          // versionNumber 2 (KDF 1.3), descriptorBlockSize
    put32(d, 1u | (1u << 8) | (1u << 16));      // colorModel RGBSDA, colorPrimaries BT709, transfer LINEAR, flags 0
    put32(d, 0);                                // texelBlockDimension0..3: 1x1x1x1
    put32(d, ktx2_texel_bytes(f)), put32(d, 0); // bytesPlane0 .. bytesPlane7
    static const std::uint32_t kChannelId[4] = {0, 1, 2, 15};
    for (std::uint32_t c = 0; c < channels; ++c) {
        const std::uint32_t type = kChannelId[c] | (is_float(f) ? 0xC0u : 0u);
        put32(d, (c * bits) | ((bits - 1) << 16) | (type << 24));
        put32(d, 0); // samplePosition0..3
        put32(d, is_float(f) ? 0xBF800000u : 0u);
        put32(d, is_float(f) ? 0x3F800000u : f == Ktx2Format::r8g8b8a8_unorm ? 255u : 1u);
    }
    return d;
}

// Key/value data (KTX2 section 3.11): each entry is keyAndValueByteLength (uint32), the key and its
// NUL, the value (here a NUL-terminated UTF-8 string), then padding to 4 bytes; sorted by key.
std::string key_value_data(std::vector<std::pair<std::string, std::string>> kv) {
    std::sort(kv.begin(), kv.end());
    std::string d;
    for (const auto& [k, v] : kv) {
        put32(d, std::uint32_t(k.size() + 1 + v.size() + 1));
        d += k, d.push_back('\0');
        d += v, d.push_back('\0');
        pad_to(d, 4);
    }
    return d;
}

} // namespace

std::uint32_t ktx2_type_size(Ktx2Format f) {
    return f == Ktx2Format::r8g8b8a8_unorm ? 1u : f == Ktx2Format::r16g16b16a16_sfloat ? 2u : 4u;
}
std::uint32_t ktx2_channels(Ktx2Format f) {
    switch (f) {
    case Ktx2Format::r32_uint:
        return 1;
    case Ktx2Format::r32g32_uint:
        return 2;
    case Ktx2Format::r8g8b8a8_unorm:
    case Ktx2Format::r16g16b16a16_sfloat:
    case Ktx2Format::r32g32b32a32_uint:
    case Ktx2Format::r32g32b32a32_sfloat:
        return 4;
    }
    return 0;
}
std::uint32_t ktx2_texel_bytes(Ktx2Format f) {
    return ktx2_type_size(f) * ktx2_channels(f);
}
const char* ktx2_format_name(Ktx2Format f) {
    switch (f) {
    case Ktx2Format::r8g8b8a8_unorm:
        return "RGBA8";
    case Ktx2Format::r16g16b16a16_sfloat:
        return "RGBA16F";
    case Ktx2Format::r32_uint:
        return "R32UI";
    case Ktx2Format::r32g32_uint:
        return "RG32UI";
    case Ktx2Format::r32g32b32a32_uint:
        return "RGBA32UI";
    case Ktx2Format::r32g32b32a32_sfloat:
        return "RGBA32F";
    }
    return "unknown";
}

namespace {
// One Zstandard frame holding `bytes`, with its content size (KTX2 readers size their buffer by
// it) and its checksum (a reader finds a corrupt level rather than reading wrong texels).
std::string zstd_frame(const void* bytes, std::size_t size, int level) {
    std::unique_ptr<ZSTD_CCtx, std::size_t (*)(ZSTD_CCtx*)> cctx(ZSTD_createCCtx(), ZSTD_freeCCtx);
    if (!cctx) throw Error("KTX2: out of memory for Zstandard compression");
    ZSTD_CCtx_setParameter(cctx.get(), ZSTD_c_compressionLevel, level);
    ZSTD_CCtx_setParameter(cctx.get(), ZSTD_c_checksumFlag, 1);
    std::string out(ZSTD_compressBound(size), '\0');
    const std::size_t n = ZSTD_compress2(cctx.get(), out.data(), out.size(), bytes, size);
    if (ZSTD_isError(n)) throw Error(std::string("KTX2: Zstandard compression failed: ") + ZSTD_getErrorName(n));
    out.resize(n);
    return out;
}
} // namespace

std::string ktx2_file(const Ktx2Image& image, const std::string& writer, const std::vector<std::pair<std::string, std::string>>& extra,
                      int zstd_level) {
    if (image.width == 0 || image.height == 0) throw Error("KTX2: a texture of zero extent");
    if (zstd_level != 0 && (zstd_level < kKtx2ZstdMinLevel || zstd_level > kKtx2ZstdMaxLevel))
        throw Error("KTX2: Zstandard level " + std::to_string(zstd_level) + "; expected 1 to 22, or 0 for none");
    const std::uint64_t texels = std::uint64_t(image.width) * image.height * std::max<std::uint32_t>(image.depth, 1);
    const std::uint64_t level_bytes = texels * ktx2_texel_bytes(image.format);
    std::vector<std::pair<std::string, std::string>> kv = extra;
    kv.emplace_back("KTXwriter", writer);
    const std::string dfd = data_format_descriptor(image.format), kvd = key_value_data(kv);

    static const unsigned char kIdentifier[12] = {0xAB, 0x4B, 0x54, 0x58, 0x20, 0x32, 0x30, 0xBB, 0x0D, 0x0A, 0x1A, 0x0A};
    std::string f(reinterpret_cast<const char*>(kIdentifier), 12);
    put32(f, std::uint32_t(image.format)); // vkFormat
    put32(f, ktx2_type_size(image.format));
    put32(f, image.width), put32(f, image.height), put32(f, image.depth);
    put32(f, 0);                    // layerCount: not an array
    put32(f, 1);                    // faceCount
    put32(f, 1);                    // levelCount: one mip level
    put32(f, zstd_level ? 2u : 0u); // supercompressionScheme: Zstandard (2) or none (0)
    const std::size_t index_at = f.size();
    put32(f, 0), put32(f, 0), put32(f, 0), put32(f, 0); // dfd and kvd offsets and lengths (below)
    put64(f, 0), put64(f, 0);                           // no supercompression global data
    const std::size_t level_at = f.size();
    put64(f, 0), put64(f, 0), put64(f, 0); // level 0: byteOffset, byteLength, uncompressedByteLength
    const std::size_t dfd_at = f.size();
    f += dfd;
    const std::size_t kvd_at = f.size();
    f += kvd;
    // Level data start at a multiple of lcm(texel block bytes, 4) (section 3.9.7); every format
    // here has 4, 8 or 16 bytes a texel, each its own lcm with 4. A supercompressed level needs no
    // alignment (1), and gets no padding.
    if (!zstd_level) pad_to(f, std::max<std::uint32_t>(4, ktx2_texel_bytes(image.format)));
    const std::size_t data_at = f.size();
    if (zstd_level)
        f += zstd_frame(image.texels, std::size_t(level_bytes), zstd_level);
    else
        f.append(static_cast<const char*>(image.texels), std::size_t(level_bytes));
    set32(f, index_at, std::uint32_t(dfd_at)), set32(f, index_at + 4, std::uint32_t(dfd.size()));
    set32(f, index_at + 8, kvd.empty() ? 0u : std::uint32_t(kvd_at)), set32(f, index_at + 12, std::uint32_t(kvd.size()));
    set64(f, level_at, data_at), set64(f, level_at + 8, f.size() - data_at), set64(f, level_at + 16, level_bytes);
    return f;
}

} // namespace tprobe
