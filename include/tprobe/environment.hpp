// tprobe: environment radiance and its importance sampling.
// Lat-long convention (y up): u = 0.5 + (atan2(x, -z) - rotation)/2pi, v = acos(y)/pi, v = 0 at the
// zenith. Maps are piecewise constant per pixel (so a map's exact integral is a pixel sum).
#pragma once

#include "scene.hpp"
#include "vec3.hpp"

#include <cstdint>
#include <vector>

namespace tprobe {

class EnvironmentLight {
  public:
    explicit EnvironmentLight(const Environment& env);

    Vec3f eval(const Vec3f& dir) const;       // radiance arriving from direction dir
    bool black() const { return kind_ == Environment::Kind::none; }
    // Maps and the sky have a table to sample from; a constant environment is sampled uniformly.
    bool importance_sampled() const { return kind_ == Environment::Kind::map || kind_ == Environment::Kind::sky; }
    // Samples a direction with probability density pdf (solid angle); pdf = 0 means no sample.
    // Maps and the tabulated sky use one alias table over all pixels (Walker 1977, Vose 1991):
    // O(1) and one or two cache lines per sample, instead of two binary searches over CDFs.
    Vec3f sample(float u1, float u2, float u3, float& pdf) const;
    float pdf(const Vec3f& dir) const;

    // Direction <-> lat-long coordinates, shared with compare-env's pixel integration.
    static void dir_to_uv(const Vec3f& d, float rotation, float& u, float& v);
    static Vec3f uv_to_dir(float u, float v, float rotation);

  private:
    Vec3f sky(const Vec3f& d) const;
    Environment::Kind kind_;
    Environment env_;
    float pixel_weight(int x, int y) const; // max channel * sin(theta) of a table pixel
    int w_ = 0, h_ = 0;             // sampling table size (the map's, or a tabulated sky's)
    struct AliasEntry {
        float prob;         // probability of keeping this pixel (else take alias)
        std::uint32_t alias;
    };
    std::vector<AliasEntry> alias_;
    std::vector<float> sky_table_;  // the sky's tabulated radiance weight (max channel), w*h
    double inv_total_ = 0;          // 1 / sum of pixel weights
};

} // namespace tprobe
