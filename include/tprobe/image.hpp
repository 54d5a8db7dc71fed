// tprobe: linear RGB float images: textures, environment maps, renders.
#pragma once

#include "core/vec3.hpp"

#include <string>
#include <vector>

namespace tprobe {

struct Image {
    int width = 0, height = 0;
    std::vector<Vec3f> pixels; // row-major, row 0 at the top, linear RGB

    const Vec3f& at(int x, int y) const { return pixels[size_t(y) * size_t(width) + size_t(x)]; }
    Vec3f& at(int x, int y) { return pixels[size_t(y) * size_t(width) + size_t(x)]; }
    // Bilinear lookup with repeat wrapping; v = 0 is the top row.
    Vec3f sample_bilinear(float u, float v) const;
};

// Loads .exr (OpenEXR), .hdr (Radiance RGBE) as linear radiance, and .png/.jpg/.tga/.bmp as sRGB
// colour converted to linear. Throws tprobe::Error naming the file on any failure.
Image load_image(const std::string& path);
// Writes a linear image: .exr as half RGB; .png tone-mapped (clamp, sRGB). Atomic (temp + rename).
void save_image(const Image& img, const std::string& path);

} // namespace tprobe
