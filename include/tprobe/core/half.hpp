// tprobe: IEEE 754 binary16 conversion and the half-precision storage policy.
//
// Policy: values are multiplied by a per-volume exposure scale s = 2^k before conversion, chosen so
// the volume's largest magnitude lands near 2^15 (half's largest finite value is 65504 < 2^16). A
// power of two keeps the scaling exact, the whole volume keeps half's 11-bit relative precision, and
// a 1e5 W m^-2 sun or a 1e-6 dim room are stored equally well. Anything still above 65504 after
// scaling saturates to +-65504 (never Inf). Decoders divide by s (T-vector decodes are scale
// invariant, so s only matters for the absolute value).
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>

namespace tprobe {

// Round-to-nearest-even float -> half bits. Inf stays Inf, NaN becomes a quiet NaN; finite values
// at or above 65520 (the rounding boundary) become Inf: use float_to_half_saturate for storage.
inline std::uint16_t float_to_half_bits(float f) {
    std::uint32_t x;
    std::memcpy(&x, &f, 4);
    const std::uint32_t sign = (x >> 16) & 0x8000u;
    const std::uint32_t a = x & 0x7fffffffu;
    if (a >= 0x7f800000u) return std::uint16_t(sign | (a > 0x7f800000u ? 0x7e00u : 0x7c00u));
    if (a >= 0x477ff000u) return std::uint16_t(sign | 0x7c00u); // >= 65520 rounds to Inf
    if (a < 0x38800000u) {                                      // below 2^-14: half subnormal
        if (a < 0x33000000u) return std::uint16_t(sign);        // <= 2^-25 rounds to zero
        const std::uint32_t e = a >> 23;
        const std::uint32_t m = (a & 0x7fffffu) | 0x800000u;
        const std::uint32_t shift = 126u - e; // h = m * 2^(e - 150 + 24)
        std::uint32_t h = m >> shift;
        const std::uint32_t rem = m & ((1u << shift) - 1u), halfway = 1u << (shift - 1u);
        if (rem > halfway || (rem == halfway && (h & 1u))) ++h;
        return std::uint16_t(sign | h);
    }
    const std::uint32_t r = a - (112u << 23); // rebias exponent 127 -> 15
    std::uint32_t h = r >> 13;
    const std::uint32_t rem = r & 0x1fffu;
    if (rem > 0x1000u || (rem == 0x1000u && (h & 1u))) ++h; // carry into the exponent is correct
    return std::uint16_t(sign | h);
}

inline float half_bits_to_float(std::uint16_t h) {
    // Move exponent and mantissa into a float's fields and rescale by 2^112, the difference of the
    // biases (127 - 15): exact for normals and for subnormals alike (a half subnormal m 2^-24 lands
    // on the float subnormal m 2^-136). Inf and NaN keep the all-ones exponent instead.
    const std::uint32_t em = std::uint32_t(h & 0x7fffu) << 13;
    float f;
    std::memcpy(&f, &em, 4);
    f *= 5.192296858534828e33f; // 2^112
    std::uint32_t bits;
    std::memcpy(&bits, &f, 4);
    if ((h & 0x7c00u) == 0x7c00u) bits = 0x7f800000u | em;
    bits |= std::uint32_t(h & 0x8000u) << 16;
    std::memcpy(&f, &bits, 4);
    return f;
}

constexpr float kHalfMax = 65504.0f;

// Storage conversion: finite values saturate at +-65504; NaN is the caller's bug and maps to 0.
inline std::uint16_t float_to_half_saturate(float f) {
    if (std::isnan(f)) return 0;
    if (f > kHalfMax) f = kHalfMax;
    if (f < -kHalfMax) f = -kHalfMax;
    return float_to_half_bits(f);
}

// Exposure scale 2^k so that max_abs * s is in [2^14, 2^15): the top of half's range with room for
// interpolation overshoot. k is limited to [-120, 120] so s itself is a normal float.
inline float choose_half_exposure(float max_abs) {
    if (!(max_abs > 0.0f) || !std::isfinite(max_abs)) return 1.0f;
    int e = 0;
    std::frexp(max_abs, &e); // max_abs = f 2^e, f in [0.5, 1)
    int k = 15 - e;
    if (k > 120) k = 120;
    if (k < -120) k = -120;
    return std::ldexp(1.0f, k);
}

} // namespace tprobe
