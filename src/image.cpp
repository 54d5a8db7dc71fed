#include "tprobe/image.hpp"

#include "atomic_file.hpp"
#include "tprobe/error.hpp"

#include <OpenEXR/ImfArray.h>
#include <OpenEXR/ImfRgbaFile.h>
#include <stb/stb_image.h>
#include <stb/stb_image_write.h>

#include <algorithm>
#include <cmath>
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

Image load_exr(const std::string& path) {
    try {
        Imf::RgbaInputFile file(path.c_str());
        const Imath::Box2i dw = file.dataWindow();
        const int w = dw.max.x - dw.min.x + 1, h = dw.max.y - dw.min.y + 1;
        if (w <= 0 || h <= 0) throw Error(path + ": empty EXR data window");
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

Image load_stb(const std::string& path, bool hdr) {
    int w = 0, h = 0, n = 0;
    Image img;
    if (hdr) {
        float* data = stbi_loadf(path.c_str(), &w, &h, &n, 3);
        if (!data) throw Error(path + ": cannot read Radiance HDR image: " + stbi_failure_reason());
        img.width = w;
        img.height = h;
        img.pixels.resize(size_t(w) * size_t(h));
        for (size_t i = 0; i < img.pixels.size(); ++i) img.pixels[i] = {data[3 * i], data[3 * i + 1], data[3 * i + 2]};
        stbi_image_free(data);
    } else {
        unsigned char* data = stbi_load(path.c_str(), &w, &h, &n, 3);
        if (!data) throw Error(path + ": cannot read image: " + stbi_failure_reason());
        img.width = w;
        img.height = h;
        img.pixels.resize(size_t(w) * size_t(h));
        for (size_t i = 0; i < img.pixels.size(); ++i)
            img.pixels[i] = {srgb_to_linear(data[3 * i] / 255.0f), srgb_to_linear(data[3 * i + 1] / 255.0f),
                             srgb_to_linear(data[3 * i + 2] / 255.0f)};
        stbi_image_free(data);
    }
    for (const Vec3f& p : img.pixels)
        if (!isfinite(p) || p.x < 0 || p.y < 0 || p.z < 0)
            throw Error(path + ": image has a negative or non-finite pixel");
    return img;
}

} // namespace

Vec3f Image::sample_bilinear(float u, float v) const {
    const float fx = u * float(width) - 0.5f, fy = v * float(height) - 0.5f;
    const float x0f = std::floor(fx), y0f = std::floor(fy);
    const float tx = fx - x0f, ty = fy - y0f;
    auto wrap = [](long i, int n) { return int(((i % n) + n) % n); };
    const long x0 = long(x0f), y0 = long(y0f);
    const int xa = wrap(x0, width), xb = wrap(x0 + 1, width), ya = wrap(y0, height), yb = wrap(y0 + 1, height);
    return (at(xa, ya) * (1 - tx) + at(xb, ya) * tx) * (1 - ty) + (at(xa, yb) * (1 - tx) + at(xb, yb) * tx) * ty;
}

Image load_image(const std::string& path) {
    {
        std::ifstream f(path, std::ios::binary);
        if (!f) throw Error(path + ": cannot open image file");
    }
    const std::string ext = lower_extension(path);
    Image img;
    if (ext == "exr") img = load_exr(path);
    else if (ext == "hdr") img = load_stb(path, true);
    else if (ext == "png" || ext == "jpg" || ext == "jpeg" || ext == "tga" || ext == "bmp") img = load_stb(path, false);
    else throw Error(path + ": unsupported image extension '." + ext + "' (expected .exr, .hdr, .png, .jpg, .tga, .bmp)");
    for (const Vec3f& p : img.pixels)
        if (!isfinite(p)) throw Error(path + ": image has a non-finite pixel");
    return img;
}

void save_image(const Image& img, const std::string& path) {
    const std::string ext = lower_extension(path);
    AtomicFile out(path);
    if (ext == "exr") {
        std::vector<Imf::Rgba> px(img.pixels.size());
        for (size_t i = 0; i < px.size(); ++i) px[i] = Imf::Rgba(img.pixels[i].x, img.pixels[i].y, img.pixels[i].z, 1.0f);
        try {
            Imf::RgbaOutputFile file(out.temp_path().c_str(), img.width, img.height, Imf::WRITE_RGBA);
            file.setFrameBuffer(px.data(), 1, size_t(img.width));
            file.writePixels(img.height);
        } catch (const std::exception& e) {
            throw Error(path + ": cannot write OpenEXR image: " + e.what());
        }
    } else if (ext == "png") {
        std::vector<unsigned char> px(img.pixels.size() * 3);
        for (size_t i = 0; i < img.pixels.size(); ++i)
            for (int c = 0; c < 3; ++c) px[3 * i + size_t(c)] = (unsigned char)std::lround(255.0f * linear_to_srgb(img.pixels[i][c]));
        if (!stbi_write_png(out.temp_path().c_str(), img.width, img.height, 3, px.data(), img.width * 3))
            throw Error(path + ": cannot write PNG image");
    } else {
        throw Error(path + ": unsupported output image extension (expected .exr or .png)");
    }
    out.commit();
}

} // namespace tprobe
