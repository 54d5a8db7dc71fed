#include "tprobe/image.hpp"

#include "io/input_file.hpp"
#include "io/output_file.hpp"
#include "tprobe/error.hpp"
#include "tprobe/limits.hpp"

#include <OpenEXR/ImfArray.h>
#include <OpenEXR/ImfRgbaFile.h>
#include <OpenEXR/ImfStdIO.h>
#include <stb/stb_image.h>
#include <stb/stb_image_write.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>

namespace tprobe {

namespace {

std::string lower_extension(const std::string& path) {
    const auto dot = path.find_last_of('.');
    if (dot == std::string::npos) return "";
    std::string e = path.substr(dot + 1);
    std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    return e;
}

float srgb_to_linear(float c) {
    return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}
float linear_to_srgb(float c) {
    c = std::clamp(c, 0.0f, 1.0f);
    return c <= 0.0031308f ? c * 12.92f : 1.055f * std::pow(c, 1.0f / 2.4f) - 0.055f;
}

// Refuses a declared size beyond limits::kMaxImagePixels before anything is allocated for it.
void check_image_size(const std::string& path, long long w, long long h) {
    if (w > limits::kMaxImageSide || h > limits::kMaxImageSide || std::uint64_t(w) * std::uint64_t(h) > limits::kMaxImagePixels)
        throw Error(path + ": the image declares " + std::to_string(w) + " x " + std::to_string(h) +
                    " pixels, beyond the largest tprobe reads (" + std::to_string(limits::kMaxImagePixels) +
                    " pixels, e.g. 16384 x 8192); resample it");
}

Image load_exr(const std::string& path) {
    try {
        Imf::RgbaInputFile file(path.c_str());
        const Imath::Box2i dw = file.dataWindow();
        const int w = dw.max.x - dw.min.x + 1, h = dw.max.y - dw.min.y + 1;
        if (w <= 0 || h <= 0) throw Error(path + ": empty EXR data window");
        check_image_size(path, w, h);
        Imf::Array2D<Imf::Rgba> px(h, w);
        file.setFrameBuffer(&px[0][0] - dw.min.x - dw.min.y * w, 1, size_t(w));
        file.readPixels(dw.min.y, dw.max.y);
        Image img;
        img.width = w;
        img.height = h;
        img.pixels.resize(size_t(w) * size_t(h));
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x)
                img.at(x, y) = {float(px[y][x].r), float(px[y][x].g), float(px[y][x].b)};
        return img;
    } catch (const Error&) {
        throw;
    } catch (const std::exception& e) {
        throw Error(path + ": cannot read OpenEXR image: " + e.what());
    }
}

// Radiance RGBE (.hdr) reader of our own: stb_image's loops forever on a truncated run-length
// scanline (it reads zeros past the end and makes no progress), so every loop here is bounded by
// the bytes left. Supports the "-Y H +X W" orientation, flat and new-style RLE scanlines.
Image load_rgbe(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    const std::string data((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    size_t pos = 0;
    auto line = [&]() {
        std::string l;
        while (pos < data.size() && data[pos] != '\n')
            l += data[pos++];
        if (pos >= data.size()) throw Error(path + ": truncated Radiance HDR header");
        ++pos;
        return l;
    };
    const std::string magic = line();
    if (magic.rfind("#?", 0) != 0) throw Error(path + ": not a Radiance HDR file (no #? signature)");
    bool rgbe = false;
    for (int guard = 0;; ++guard) {
        const std::string l = line();
        if (l.empty()) break;
        if (l == "FORMAT=32-bit_rle_rgbe") rgbe = true;
        if (l.rfind("FORMAT=", 0) == 0 && l != "FORMAT=32-bit_rle_rgbe")
            throw Error(path + ": unsupported Radiance format '" + l.substr(7) + "' (expected 32-bit_rle_rgbe)");
        if (guard > 1000) throw Error(path + ": Radiance HDR header too long");
    }
    (void)rgbe;
    const std::string res = line();
    int w = 0, h = 0;
    char extra = 0;
    long long wl = 0, hl = 0;
    if (std::sscanf(res.c_str(), "-Y %lld +X %lld%c", &hl, &wl, &extra) != 2 || wl <= 0 || hl <= 0)
        throw Error(path + ": unsupported Radiance resolution line '" + res + "' (expected '-Y H +X W' with positive H and W)");
    check_image_size(path, wl, hl);
    w = int(wl), h = int(hl);
    Image img;
    img.width = w;
    img.height = h;
    img.pixels.resize(size_t(w) * size_t(h));
    std::vector<unsigned char> scan(size_t(w) * 4);
    auto need = [&](size_t n) {
        if (pos + n > data.size()) throw Error(path + ": truncated Radiance HDR pixel data");
    };
    for (int y = 0; y < h; ++y) {
        need(4);
        const auto* p = reinterpret_cast<const unsigned char*>(data.data() + pos);
        if (w >= 8 && w < 32768 && p[0] == 2 && p[1] == 2 && (p[2] & 0x80) == 0) {
            if (((int(p[2]) << 8) | p[3]) != w) throw Error(path + ": bad RLE scanline width");
            pos += 4;
            for (int c = 0; c < 4; ++c) {
                int x = 0;
                while (x < w) {
                    need(1);
                    int count = static_cast<unsigned char>(data[pos++]);
                    if (count > 128) {
                        count -= 128;
                        if (count > w - x) throw Error(path + ": RLE run overflows its scanline");
                        need(1);
                        const auto v = static_cast<unsigned char>(data[pos++]);
                        for (int k = 0; k < count; ++k)
                            scan[size_t(x++) * 4 + size_t(c)] = v;
                    } else {
                        if (count == 0 || count > w - x) throw Error(path + ": bad RLE literal run");
                        need(size_t(count));
                        for (int k = 0; k < count; ++k)
                            scan[size_t(x++) * 4 + size_t(c)] = static_cast<unsigned char>(data[pos++]);
                    }
                }
            }
        } else { // flat scanline
            need(size_t(w) * 4);
            std::memcpy(scan.data(), data.data() + pos, size_t(w) * 4);
            pos += size_t(w) * 4;
        }
        for (int x = 0; x < w; ++x) {
            const unsigned char* e = &scan[size_t(x) * 4];
            const float k = e[3] ? std::ldexp(1.0f, int(e[3]) - 136) : 0.0f; // 2^(E - 128) / 256
            img.at(x, y) = {e[0] * k, e[1] * k, e[2] * k};
        }
    }
    return img;
}

Image load_stb(const std::string& path) {
    int w = 0, h = 0, n = 0;
    Image img;
    if (stbi_info(path.c_str(), &w, &h, &n)) check_image_size(path, w, h);
    unsigned char* data = stbi_load(path.c_str(), &w, &h, &n, 3);
    if (!data) throw Error(path + ": cannot read image: " + stbi_failure_reason());
    img.width = w;
    img.height = h;
    img.pixels.resize(size_t(w) * size_t(h));
    for (size_t i = 0; i < img.pixels.size(); ++i)
        img.pixels[i] = {srgb_to_linear(data[3 * i] / 255.0f), srgb_to_linear(data[3 * i + 1] / 255.0f),
                         srgb_to_linear(data[3 * i + 2] / 255.0f)};
    stbi_image_free(data);
    return img;
}

} // namespace

Vec3f Image::sample_bilinear(float u, float v) const {
    const float fx = u * float(width) - 0.5f, fy = v * float(height) - 0.5f;
    const float x0f = std::floor(fx), y0f = std::floor(fy);
    const float tx = fx - x0f, ty = fy - y0f;
    // Repeat wrapping; the divisions only where a footprint crosses the edge (they were most of a
    // lookup's cost), the same indices either way.
    auto wrap = [](long i, int n) { return i >= 0 && i < n ? int(i) : int(((i % n) + n) % n); };
    const long x0 = long(x0f), y0 = long(y0f);
    const int xa = wrap(x0, width), xb = wrap(x0 + 1, width), ya = wrap(y0, height), yb = wrap(y0 + 1, height);
    return (at(xa, ya) * (1 - tx) + at(xb, ya) * tx) * (1 - ty) + (at(xa, yb) * (1 - tx) + at(xb, yb) * tx) * ty;
}

Image load_image(const std::string& path) {
    require_regular_file(path, "image file");
    {
        std::ifstream f(path, std::ios::binary);
        if (!f) throw Error(path + ": cannot open image file");
    }
    const std::string ext = lower_extension(path);
    Image img;
    if (ext == "exr")
        img = load_exr(path);
    else if (ext == "hdr")
        img = load_rgbe(path);
    else if (ext == "png" || ext == "jpg" || ext == "jpeg" || ext == "tga" || ext == "bmp")
        img = load_stb(path);
    else
        throw Error(path + ": unsupported image extension '." + ext + "' (expected .exr, .hdr, .png, .jpg, .tga, .bmp)");
    for (std::size_t i = 0; i < img.pixels.size(); ++i) {
        const Vec3f& p = img.pixels[i];
        if (isfinite(p) && p.x >= 0 && p.y >= 0 && p.z >= 0 && std::max(p.x, std::max(p.y, p.z)) <= float(limits::kMaxRadiance)) continue;
        char value[96];
        std::snprintf(value, sizeof value, "(%g, %g, %g)", double(p.x), double(p.y), double(p.z));
        throw Error(path + ": pixel (" + std::to_string(i % std::size_t(img.width)) + ", " + std::to_string(i / std::size_t(img.width)) +
                    ") holds " + value + ": expected finite, non-negative values up to 1e12 (the largest radiance a probe stores)");
    }
    return img;
}

void save_image(const Image& img, const std::string& path) {
    // Encoded in memory, then written through OutputFile: the encoders' own file writers do not
    // report a short write.
    const std::string ext = lower_extension(path);
    std::string bytes;
    if (ext == "exr") {
        std::vector<Imf::Rgba> px(img.pixels.size());
        for (size_t i = 0; i < px.size(); ++i)
            px[i] = Imf::Rgba(img.pixels[i].x, img.pixels[i].y, img.pixels[i].z, 1.0f);
        try {
            Imf::StdOSStream os;
            {
                Imf::RgbaOutputFile file(os, Imf::Header(img.width, img.height), Imf::WRITE_RGBA);
                file.setFrameBuffer(px.data(), 1, size_t(img.width));
                file.writePixels(img.height);
            }
            bytes = os.str();
        } catch (const std::exception& e) {
            throw Error(path + ": cannot encode OpenEXR image: " + e.what());
        }
    } else if (ext == "png") {
        std::vector<unsigned char> px(img.pixels.size() * 3);
        for (size_t i = 0; i < img.pixels.size(); ++i)
            for (int c = 0; c < 3; ++c)
                px[3 * i + size_t(c)] = (unsigned char)std::lround(255.0f * linear_to_srgb(img.pixels[i][c]));
        auto append = [](void* ctx, void* data, int n) {
            static_cast<std::string*>(ctx)->append(static_cast<const char*>(data), size_t(n));
        };
        if (!stbi_write_png_to_func(append, &bytes, img.width, img.height, 3, px.data(), img.width * 3))
            throw Error(path + ": cannot encode PNG image");
    } else {
        throw Error(path + ": unsupported output image extension (expected .exr or .png)");
    }
    write_file_atomically(path, bytes);
}

} // namespace tprobe
