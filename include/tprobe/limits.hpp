// tprobe: the bounds every input is checked against before any work starts, and why each holds.
// A number outside them is refused with a message naming the option, key or file; nothing is
// clamped silently.
#pragma once

#include <cstdint>

namespace tprobe::limits {

// Scene units, after transformation: scene geometry, probe bounds, lights, cameras and every point
// a command takes (--at, --look-from). Geometry is stored in float, and Embree refuses rays whose
// origin or extent reach 1.8e18; at 1e12 a float still resolves 1e5 units.
constexpr double kMaxCoordinate = 1e12;

// Radiance (W m^-2 sr^-1), irradiance (W m^-2) and intensity (W sr^-1) of every light, emitter,
// environment and map pixel, after its scale. A probe stores sums of light and of its square in
// float (largest 3.4e38): light up to 1e12 leaves twelve orders of magnitude for the square of a
// sample's weight. The sun's luminance is about 1.6e9 cd m^-2, so physical units fit.
constexpr double kMaxRadiance = 1e12;

// Pixels of an image a scene or compare-env reads (environment maps, textures): 16384 x 8192, the
// largest published HDR panoramas. An image is checked against it from its header, before its
// pixels are allocated; a map of that size takes about 40 bytes a pixel while it is sampled.
constexpr std::uint64_t kMaxImagePixels = std::uint64_t(1) << 27;
constexpr int kMaxImageSide = 65536;

// Reference paths one command may trace (lookups x samples per lookup; render: pixels x spp):
// about 2^36 = 6.9e10 paths, days on a workstation. Beyond, the run would not end in a useful time.
constexpr std::uint64_t kMaxReferenceSamples = std::uint64_t(1) << 36;

// Evaluation lookups one compare or sweep may hold (points x normals), at about 100 bytes each.
constexpr std::uint64_t kMaxLookups = std::uint64_t(1) << 22;

// Pixels of an image render writes: 8192 x 8192.
constexpr std::uint64_t kMaxRenderPixels = std::uint64_t(1) << 26;

// Angles in degrees that a rotation accepts: reduced modulo 360 after this check; larger
// magnitudes have no fractional degrees left in a double.
constexpr double kMaxAngleDeg = 1e9;

} // namespace tprobe::limits
