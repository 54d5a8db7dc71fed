// tprobe: which probes can see a lookup point, so that light never crosses a wall.
// Header-only, standard C++ only: the C++ runtime (runtime.hpp), `query` and the denoiser use these
// functions, and runtime.glsl repeats them line for line.
//
// Data per probe (traced at bake time from the probe's final position, 26 bytes): along each of
// the 26 directions o to its grid neighbours (|o| = 1, sqrt 2 or sqrt 3 spacings), the first
// surface within kFreeRange neighbour distances, kept as the plane through the hit with that
// surface's normal m (pointing away from the probe) and offset e = dot(hit - probe, m) in spacings.
// Rays that hit one flat surface give one plane, and a probe sees few surfaces (a floor, a wall, a
// ceiling): at most 5 distinct planes for all but 0.6% of the probes of the project's scenes and a
// real classroom. So the planes are stored once, in a palette of kPalettePlanes (normal in two
// bytes, offset in one), and each direction holds a 3-bit index into it (kNoPlane: no hit). A
// probe with more distinct planes has its closest planes merged (encode_visibility).
//
// The test. A point at offset d (spacings) from the probe lies beyond plane k by the ratio
// rho_k(d) = dot(d, m_k) / e_k (> 1: behind it). The 26 directions split the sphere into 48 cones,
// each spanned by one face, one edge and one corner direction of the cube around the probe (the
// Kuhn split of each cube face in two). Write c1 >= c2 >= c3 for |d|'s sorted components:
// d = (c1 - c2) oF + (c2 - c3) oE + c3 oD, and these weights w_k (the piecewise-linear hat
// functions of the directions) say how close d lies to each direction. The nearest plane hit
// along d's cone counts:
//     rho(d) = max_k min(1, w_k / (kPlaneFade c1)) max(rho_k(d), 0)   over the hits k of d's cone
// (occlusion_ratio; 0 when none hit). The nearest plane is the right one for a single plane (a
// wall, also when it is parallel to some directions: they miss and do not count), in a concave
// corner (a floor meeting a wall: the point is in front of both, so nothing is cut off), and for a
// thin wall standing on a floor (behind one plane is hidden, whatever the other says). Near a
// convex edge the extended plane of one face may hide a few points beside it (never a leak). Each
// plane fades out over a thin band at the edge of its direction's star, so rho is continuous. The
// point is hidden by its gap beyond the surface, |d| (1 - 1/rho) spacings, faded out smoothly
// between visibility_start and visibility_end (DDGI's Chebyshev test on depth moments plays this
// role there; Majercik et al. 2019).
//
// A lookup blends the 8 corner probes of its cell with trilinear x backface x visibility weights.
// Visibility is tested at the lookup point itself (lifted visibility_start spacings along n), not
// at the point the normal bias moved, which may be beyond a wall. Where the visible probes carry
// less than kVisibleShareFallback of the trilinear weight, the visible probes within 1.5 spacings
// of the point (all in the 3^3 block around its nearest grid point) are blended in, weighted by
// (1 - r^2/1.5^2)^2 (r in spacings), in proportion to the missing share: continuous, and an answer
// wherever a valid probe nearby can see the point. Where no probe of the block can see it (a point
// inside geometry), the blend without visibility is returned and LookupWeights::hidden says so.
#pragma once

#include "vec3.hpp"

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>

namespace tprobe {

constexpr int kFreeDirections = 26;
constexpr float kFreeRange = 2.0f;         // rays are traced to 2 neighbour distances
constexpr std::uint8_t kFreeNoHit = 255;   // nothing within kFreeRange
constexpr float kPlaneRange = 4.0f;        // plane offsets are coded up to 4 spacings
constexpr float kOffsetUnit = 1.0f / 4096; // probe offsets are stored as int16 multiples of h/4096
constexpr float kVisibleShareFallback = 0.05f;
constexpr float kFallbackRadius2 = 2.25f; // the fallback's reach: 1.5 spacings, squared
constexpr float kPlaneFade = 0.05f;       // a hit's plane fades over this share of the weights at its star's edge

// Direction index of the neighbour offset (x, y, z) in {-1, 0, 1}^3 \ {0}: x fastest, the centre
// skipped (probe_volume.hpp's NeighbourOffsets order).
constexpr int free_direction(int x, int y, int z) {
    const int lin = (z + 1) * 9 + (y + 1) * 3 + (x + 1);
    return lin < 13 ? lin : lin - 1;
}

// A plane's offset e (spacings, e >= 0; see plane_through_hit) in one byte:
// c = round(254 sqrt(e / kPlaneRange)), finer near the probe where walls matter most (0.016
// spacings at e = 1); 255 is kept for "no hit".
inline std::uint8_t encode_plane_offset(float e) {
    if (!(e > 0)) return 0; // also NaN
    const float c = std::floor(254.0f * std::sqrt(e / kPlaneRange) + 0.5f);
    return std::uint8_t(c < 254.0f ? c : 254.0f);
}
// 1/e per code (0 for no hit; code 0 reads as c = 1/2), built at compile time.
struct PlaneInverseTable {
    float g[256];
    constexpr PlaneInverseTable() : g{} {
        for (int c = 0; c < 255; ++c) {
            const float cc = c == 0 ? 0.5f : float(c);
            g[c] = 16129.0f / (cc * cc); // 1 / (4 (c/254)^2); 254^2 / 4 = 16129
        }
        g[255] = 0.0f;
    }
};
inline constexpr PlaneInverseTable kPlaneInverse{};
inline float plane_offset(std::uint8_t c) {
    return c == kFreeNoHit ? INFINITY : 1.0f / kPlaneInverse.g[c];
}

// A plane's normal in 16 bits: octahedral (Cigolle et al.,
// "A Survey of Efficient Representations for Independent Unit Vectors", JCGT 2014), 8 bits per
// coordinate (under a degree of error). Decoded without normalising: rho_k below is scale-free.
inline std::uint16_t encode_octahedral(const Vec3f& n) {
    const float s = std::fabs(n.x) + std::fabs(n.y) + std::fabs(n.z);
    float u = s > 0 ? n.x / s : 0, v = s > 0 ? n.y / s : 0;
    if (n.z < 0) {
        const float fu = (1 - std::fabs(v)) * (u >= 0 ? 1.0f : -1.0f), fv = (1 - std::fabs(u)) * (v >= 0 ? 1.0f : -1.0f);
        u = fu, v = fv;
    }
    auto q = [](float x) {
        const float c = std::floor((x * 0.5f + 0.5f) * 255.0f + 0.5f);
        return std::uint16_t(c < 0 ? 0 : c > 255 ? 255 : c);
    };
    return std::uint16_t(q(u) | (q(v) << 8));
}
// c ? a : b as bit operations: lookups meet these selections in random order, and a
// mispredicted branch costs more than the arithmetic.
inline float select_float(bool c, float a, float b) {
    std::uint32_t ia, ib;
    std::memcpy(&ia, &a, 4);
    std::memcpy(&ib, &b, 4);
    const std::uint32_t mask = 0u - std::uint32_t(c), r = (ia & mask) | (ib & ~mask);
    float out;
    std::memcpy(&out, &r, 4);
    return out;
}
inline Vec3f decode_octahedral(std::uint8_t lo, std::uint8_t hi) {
    // u, v are never 0 (odd multiples of 1/255), so copysign is the sign test runtime.glsl makes.
    const float u = float(lo) * (2.0f / 255.0f) - 1.0f, v = float(hi) * (2.0f / 255.0f) - 1.0f;
    const float au = std::fabs(u), av = std::fabs(v);
    const float z = 1.0f - au - av;
    const float fu = std::copysign(1 - av, u), fv = std::copysign(1 - au, v); // the lower hemisphere's fold
    return {select_float(z < 0, fu, u), select_float(z < 0, fv, v), z};
}

// A probe's visibility data: the palette's plane-offset codes (bytes 0-4; 255 for an unused
// slot), its normals (bytes 5-14, octahedral lo, hi), the 26 directions' 3-bit palette indices
// (bytes 15-24, little-endian bit stream: direction b at bits 3b..3b+2), and a zero byte so that
// an index is always read from two bytes.
constexpr int kPalettePlanes = 5;
constexpr int kNoPlane = 7;
constexpr int kPaletteNormals = kPalettePlanes;
constexpr int kPlaneIndices = 3 * kPalettePlanes;
constexpr int kVisibilityDataBytes = kPlaneIndices + (3 * kFreeDirections + 7) / 8 + 1;
static_assert(kVisibilityDataBytes == 26, "the .nvdb visibility block is 6 + 26 bytes");
using VisibilityData = std::array<std::uint8_t, kVisibilityDataBytes>;

// One direction's hit as stored: plane-offset code (kFreeNoHit: nothing hit) and octahedral normal.
struct PlaneCode {
    std::uint8_t offset = kFreeNoHit;
    std::uint8_t lo = 0, hi = 0;
    bool hit() const { return offset != kFreeNoHit; }
    bool operator==(const PlaneCode& o) const { return offset == o.offset && lo == o.lo && hi == o.hi; }
};

// The stored plane of a hit: normal m pointing away from the probe (the decoded octahedral
// vector, whose L1 norm is 1) and offset e = dot(hit point - probe, m) in spacings, so that a
// point at offset d lies beyond it by rho = dot(d, m) / e. Encoded from the decoded normal, so
// that encoder and lookups agree on the plane.
inline PlaneCode plane_code(const Vec3f& hit_offset, const Vec3f& away_normal) {
    const std::uint16_t code = encode_octahedral(away_normal);
    PlaneCode p;
    p.lo = std::uint8_t(code & 0xff), p.hi = std::uint8_t(code >> 8);
    const Vec3f m = decode_octahedral(p.lo, p.hi);
    p.offset = encode_plane_offset(hit_offset.x * m.x + hit_offset.y * m.y + hit_offset.z * m.z);
    return p;
}

// Direction b's palette index (kNoPlane: no hit).
inline int plane_index(const std::uint8_t data[kVisibilityDataBytes], int b) {
    const int bit = 3 * b, at = kPlaneIndices + (bit >> 3);
    const unsigned two = unsigned(data[at]) | unsigned(data[at + 1]) << 8;
    return int(two >> (bit & 7) & 7u);
}
// Direction b's plane as stored (offset kFreeNoHit when it hit nothing).
inline PlaneCode direction_plane(const std::uint8_t data[kVisibilityDataBytes], int b) {
    const int q = plane_index(data, b);
    PlaneCode p;
    if (q >= kPalettePlanes) return p;
    p.offset = data[q], p.lo = data[kPaletteNormals + 2 * q], p.hi = data[kPaletteNormals + 2 * q + 1];
    return p;
}

// Along unit direction u from the probe, where plane (m, e) starts hiding: e / dot(u, m), or
// infinity if u runs parallel to it or away from it.
inline float hiding_start(const Vec3f& u, const PlaneCode& p) {
    if (!p.hit()) return INFINITY;
    const Vec3f m = decode_octahedral(p.lo, p.hi);
    const float um = u.x * m.x + u.y * m.y + u.z * m.z;
    return um > 0 ? plane_offset(p.offset) / um : INFINITY;
}

// The data of the 26 directions' planes. Equal planes share a palette slot. While more than
// kPalettePlanes remain, the directions of one plane are given another plane (or none), choosing
// the change that loses least: along each moved direction u, within `reach` (the largest |d|, in
// spacings, at which lookups test this probe), the stretch the old plane hid and the new one does
// not (a possible leak, weighted 16) plus the stretch the new one hides and the old did not. A
// plane farther than `reach` is dropped at no cost: a point at d is hidden only where
// dot(d, m)/e > 1, and |dot(d, m)| <= |d|, so it hides nothing a lookup can reach.
inline VisibilityData encode_visibility(const PlaneCode planes[kFreeDirections], float reach = INFINITY) {
    PlaneCode slot[kFreeDirections];
    int which[kFreeDirections], n = 0;
    Vec3f dir[kFreeDirections];
    for (int b = 0; b < kFreeDirections; ++b) {
        const int lin = b < 13 ? b : b + 1;
        dir[b] = normalize(Vec3f{float(lin % 3 - 1), float(lin / 3 % 3 - 1), float(lin / 9 - 1)});
        which[b] = -1;
        if (!planes[b].hit()) continue;
        int q = 0;
        while (q < n && !(slot[q] == planes[b]))
            ++q;
        if (q == n) slot[n++] = planes[b];
        which[b] = q;
    }
    auto clip = [&](float x) { return x < reach ? x : reach; };
    while (n > kPalettePlanes) {
        // Move plane `from`'s directions to plane `to` (n: to none).
        int best_from = 0, best_to = n;
        float best = INFINITY;
        for (int from = 0; from < n; ++from)
            for (int k = 0; k <= n; ++k) {
                const int to = k == 0 ? n : k - 1; // dropping first: of equal costs, the one that keeps least
                if (to == from) continue;
                float cost = 0;
                for (int b = 0; b < kFreeDirections; ++b) {
                    if (which[b] != from) continue;
                    const float s_old = clip(hiding_start(dir[b], slot[from])),
                                s_new = clip(to < n ? hiding_start(dir[b], slot[to]) : INFINITY);
                    cost += s_new > s_old ? 16 * (s_new - s_old) : s_old - s_new;
                }
                if (cost < best) best = cost, best_from = from, best_to = to;
            }
        for (int b = 0; b < kFreeDirections; ++b)
            if (which[b] == best_from) which[b] = best_to < n ? best_to : -1;
        // Move the last slot into the freed one.
        const int last = n - 1;
        if (best_from != last) {
            slot[best_from] = slot[last];
            for (int b = 0; b < kFreeDirections; ++b)
                if (which[b] == last) which[b] = best_from;
        }
        --n;
    }
    VisibilityData data{};
    for (int q = 0; q < kPalettePlanes; ++q) {
        const PlaneCode p = q < n ? slot[q] : PlaneCode{};
        data[size_t(q)] = p.offset;
        data[size_t(kPaletteNormals + 2 * q)] = p.lo;
        data[size_t(kPaletteNormals + 2 * q + 1)] = p.hi;
    }
    for (int b = 0; b < kFreeDirections; ++b) {
        const int bit = 3 * b;
        const unsigned shifted = unsigned(which[b] < 0 ? kNoPlane : which[b]) << (bit & 7);
        data[size_t(kPlaneIndices + (bit >> 3))] |= std::uint8_t(shifted & 0xff);
        data[size_t(kPlaneIndices + (bit >> 3) + 1)] |= std::uint8_t(shifted >> 8);
    }
    data[kVisibilityDataBytes - 1] = 0; // direction 25's index ends in byte 24; this one stays zero
    return data;
}
// The largest |d| (spacings) at which lookups with the default options test a probe whose final
// position is `offset` spacings from its grid point: anywhere in its 8 cells (sqrt 3), plus the
// normal bias (the cell is found from the biased point; the point tested is not biased), the
// lift of the tested point and the offset. The fallback reaches 1.5 spacings, less than this.
inline float lookup_reach(float offset_length) {
    return 1.7320508f + 0.25f + 0.02f + offset_length;
}
// The data of a probe that sees nothing within reach.
inline VisibilityData no_occluder() {
    const PlaneCode none[kFreeDirections] = {};
    return encode_visibility(none);
}

// The cone of directions an offset d falls in: its face, edge and corner directions (linear
// indices (z + 1) 9 + (y + 1) 3 + (x + 1)) and the fade of each, from the sorted components
// c1 >= c2 >= c3 of |d|. Written without data-dependent branches (lookups at random points would
// mispredict them).
struct DirectionCone {
    int lin[3];     // face, edge, corner
    float b[3];     // c1 - c2, c2 - c3, c3: how far d is from the cone's other directions
    float inv_band; // 1 / (kPlaneFade c1), 0 at d = 0
    int code() const { return lin[0] | lin[1] << 5 | lin[2] << 10; }
};
inline DirectionCone direction_cone(float dx, float dy, float dz) {
    const float ax = std::fabs(dx), ay = std::fabs(dy), az = std::fabs(dz);
    const int sx = 1 - 2 * int(dx < 0), sy = 1 - 2 * int(dy < 0), sz = 1 - 2 * int(dz < 0);
    // The sorted components c1 >= c2 >= c3 (min and max only).
    const float hi_xy = ax < ay ? ay : ax, lo_xy = ax < ay ? ax : ay;
    const float c1 = hi_xy < az ? az : hi_xy, c3 = lo_xy < az ? lo_xy : az;
    const float mid = hi_xy < az ? hi_xy : az, c2 = lo_xy > mid ? lo_xy : mid;
    // The largest and smallest components' axes, as strides of the direction index (x 1, y 3,
    // z 9), never the same axis. Ties may go either way: the tied directions' weights are 0 there.
    const int bx = int(ax >= ay) & int(ax >= az), by = (1 - bx) & int(ay >= az);
    const int big = bx + 3 * by + 9 * (1 - bx - by);
    const int lz = int(az <= ax) & int(az <= ay) & int(big != 9), ly = (1 - lz) & int(ay <= ax) & int(big != 3);
    const int least = 9 * lz + 3 * ly + (1 - lz - ly);
    const int sign_big = big == 1 ? sx : big == 3 ? sy : sz, sign_least = least == 1 ? sx : least == 3 ? sy : sz;
    const int corner = 13 + sz * 9 + sy * 3 + sx, face = 13 + sign_big * big, edge = corner - sign_least * least;
    return {{face, edge, corner}, {c1 - c2, c2 - c3, c3}, c1 > 0 ? 1.0f / (kPlaneFade * c1) : 0.0f};
}
// The plane of a cone's direction k: its inverse distance g (0 when the direction hit nothing, so
// that it contributes 0) and its normal m.
inline void cone_plane(const std::uint8_t data[kVisibilityDataBytes], const DirectionCone& cone, int k, float& g, Vec3f& m) {
    const int q = plane_index(data, cone.lin[k] - (cone.lin[k] > 13));
    const int slot = q < kPalettePlanes ? q : 0;
    g = select_float(q < kPalettePlanes, kPlaneInverse.g[data[slot]], 0.0f);
    m = decode_octahedral(data[kPaletteNormals + 2 * slot], data[kPaletteNormals + 2 * slot + 1]);
}
// rho(d) from the cone's three planes: the largest g fade (d . m), each faded out at the edge of
// its direction's star (a weight of 0 fades its plane out entirely).
inline float cone_rho(const DirectionCone& cone, const float g[3], const Vec3f m[3], float dx, float dy, float dz) {
    float rho = 0;
    for (int k = 0; k < 3; ++k) {
        const float fade = cone.b[k] * cone.inv_band < 1.0f ? cone.b[k] * cone.inv_band : 1.0f;
        const float rk = g[k] * fade * (dx * m[k].x + dy * m[k].y + dz * m[k].z);
        rho = rk > rho ? rk : rho;
    }
    return rho;
}

// rho(d) above; d in spacings from the probe. rho <= 1: in front of the surface.
inline float occlusion_ratio(const std::uint8_t data[kVisibilityDataBytes], float dx, float dy, float dz) {
    const DirectionCone cone = direction_cone(dx, dy, dz);
    float g[3];
    Vec3f m[3];
    for (int k = 0; k < 3; ++k)
        cone_plane(data, cone, k, g[k], m[k]);
    return cone_rho(cone, g, m, dx, dy, dz);
}

// The planes occlusion_ratio reads for one cone of one probe's data: what a second offset in the
// same cone of the same data reads again (a lookup tests a corner at the surface point for its
// presence and at the lifted point for visibility, nearly always in the same cone).
struct OcclusionCone {
    const std::uint8_t* data = nullptr; // the data the planes were read from (null: none yet)
    int code = -1;                      // DirectionCone::code()
    float g[3];
    Vec3f m[3];
};
// occlusion_ratio(data, d), the same bits; the planes of d's cone are taken from `cone` when it
// holds them for this data and cone, else read and kept there.
inline float occlusion_ratio(const std::uint8_t data[kVisibilityDataBytes], float dx, float dy, float dz, OcclusionCone& cache) {
    const DirectionCone cone = direction_cone(dx, dy, dz);
    const int code = cone.code();
    if (cache.data != data || cache.code != code) {
        for (int k = 0; k < 3; ++k)
            cone_plane(data, cone, k, cache.g[k], cache.m[k]);
        cache.data = data, cache.code = code;
    }
    return cone_rho(cone, cache.g, cache.m, dx, dy, dz);
}

// How near the first surface lies along each of the 26 unit steps (offsets in (z, y, x) order
// from (-1, -1, -1), the centre skipped): rho at the step, clamped to [0, 2] (1: a plane through
// the neighbour; 2: at half the step or nearer; 0: no plane in the data). Two probes whose
// surroundings differ, one above a block's top and one beside it, differ here whatever their
// noisy light says: the denoiser's geometry term compares them (DenoiseOptions::sigma_g).
inline std::array<float, kFreeDirections> surface_proximity(const std::uint8_t data[kVisibilityDataBytes]) {
    std::array<float, kFreeDirections> out{};
    int k = 0;
    for (int z = -1; z <= 1; ++z)
        for (int y = -1; y <= 1; ++y)
            for (int x = -1; x <= 1; ++x) {
                if (!x && !y && !z) continue;
                const float rho = occlusion_ratio(data, float(x), float(y), float(z));
                out[std::size_t(k++)] = rho > 2.0f ? 2.0f : (rho > 0.0f ? rho : 0.0f);
            }
    return out;
}

// 1 where the point at d (spacings) is visible from the probe, 0 where it is more than `end`
// spacings behind the probe's surface, smooth (C1) in between.
// The weight at occlusion ratio rho (occlusion_ratio at d).
inline float visibility_weight_at(float rho, float dx, float dy, float dz, float start, float end) {
    if (!(rho > 1.0f)) return 1.0f;
    const float len = std::sqrt(dx * dx + dy * dy + dz * dz);
    const float gap = len - len / rho;
    if (gap <= start) return 1.0f;
    if (gap >= end) return 0.0f;
    const float x = (gap - start) / (end - start);
    return 1.0f - x * x * (3.0f - 2.0f * x);
}
inline float visibility_weight(const std::uint8_t free[kVisibilityDataBytes], float dx, float dy, float dz, float start, float end) {
    return visibility_weight_at(occlusion_ratio(free, dx, dy, dz), dx, dy, dz, start, end);
}

// Lookup options shared by every consumer (runtime.hpp's SampleOptions, `query`, `render`).
struct LookupOptions {
    float normal_bias = 0.25f;   // move the lookup point this many spacings along the normal
    bool backface_weight = true; // DDGI: weight probes behind the surface down (below)
    float backface_floor = 0.2f;
    bool visibility = true;                                 // the test above; false only to compare with it off
    float visibility_start = 0.02f, visibility_end = 0.06f; // spacings behind a probe's surface
};

// Octant of an offset d: bit 0 for x < 0, bit 1 for y < 0, bit 2 for z < 0 (0 counts as +, as
// occlusion_ratio's signs do).
inline int octant_of(float dx, float dy, float dz) {
    return (dx < 0 ? 1 : 0) | (dy < 0 ? 2 : 0) | (dz < 0 ? 4 : 0);
}
// Bit o set when none of the 7 directions of octant o hit anything: every point in that octant is
// visible (rho = 0), so lookups skip the test there; the weight is the same either way. The .nvdb
// stores it in bits 8-15 of a record's flags; `query` does without it.
inline std::uint8_t clear_octants(const std::uint8_t data[kVisibilityDataBytes]) {
    std::uint8_t mask = 0;
    for (int o = 0; o < 8; ++o) {
        const int s[3] = {o & 1 ? -1 : 1, o & 2 ? -1 : 1, o & 4 ? -1 : 1};
        bool clear = true;
        for (int k = 1; k < 8; ++k)
            clear = clear && plane_index(data, free_direction(k & 1 ? s[0] : 0, k & 2 ? s[1] : 0, k & 4 ? s[2] : 0)) == kNoPlane;
        mask = std::uint8_t(mask | (clear ? 1u << o : 0u));
    }
    return mask;
}

// A probe as a lookup sees it: an id for the caller, its final position (world), its visibility
// data and clear_octants() of it (0 when not at hand: only a shortcut).
struct ProbeView {
    std::uint32_t id = 0;
    Vec3f position{};
    const std::uint8_t* free = nullptr;
    std::uint8_t clear = 0;
};
inline float visibility_weight(const ProbeView& v, const Vec3f& d, const LookupOptions& o) {
    if (v.clear >> octant_of(d.x, d.y, d.z) & 1u) return 1.0f;
    return visibility_weight(v.free, d.x, d.y, d.z, o.visibility_start, o.visibility_end);
}
// The same weight, the planes of d's cone shared through `cone` (occlusion_ratio above).
inline float visibility_weight(const ProbeView& v, const Vec3f& d, const LookupOptions& o, OcclusionCone& cone) {
    if (v.clear >> octant_of(d.x, d.y, d.z) & 1u) return 1.0f;
    return visibility_weight_at(occlusion_ratio(v.free, d.x, d.y, d.z, cone), d.x, d.y, d.z, o.visibility_start, o.visibility_end);
}
// Where visibility is tested: the lookup point lifted visibility_start spacings along its normal,
// so that a point on a surface is in front of the surface the probes see (their codes round to
// about 0.01 spacings), yet stays on its side of any wall thicker than that.
inline Vec3f visibility_point(const Vec3f& surface, const Vec3f& n, float h, const LookupOptions& o) {
    return surface + n * (o.visibility_start * h);
}

// Final position in float, computed identically by every consumer: nominal (i, j, k) h plus the
// stored offset code times h / 4096.
inline Vec3f probe_position(std::int32_t i, std::int32_t j, std::int32_t k, const std::int16_t offset[3], float h) {
    const float u = h * kOffsetUnit;
    return {float(i) * h + float(offset[0]) * u, float(j) * h + float(offset[1]) * u, float(k) * h + float(offset[2]) * u};
}

// Level L's spacing as every lookup computes it, from level 0's float spacing: the product in
// double, rounded once (exact for power-of-two spacings).
inline float level_spacing(float h0, int ratio, int level) {
    double h = double(h0);
    for (int l = 0; l < level; ++l)
        h *= double(ratio);
    return float(h);
}

// How much of a lookup one level can answer: the trilinear weight, at (tx, ty, tz) in the point's
// cell, of the corners the level placed (valid or not; bit c of `placed` for corner c), 1 exactly
// when all 8 are. It is the trilinear interpolation of a 0/1 lattice function, so it is continuous.
inline float level_presence(float tx, float ty, float tz, unsigned placed) {
    if ((placed & 0xFFu) == 0xFFu) return 1.0f;
    float a = 0;
    for (int c = 0; c < 8; ++c)
        if (placed >> c & 1u) a += ((c & 1) ? tx : 1.0f - tx) * ((c & 2) ? ty : 1.0f - ty) * ((c & 4) ? tz : 1.0f - tz);
    return a;
}
// The share of what the finer levels left that a level takes at presence a: min(1, a /
// kLevelFullPresence). A lookup takes level L's normalised blend B_L with weight s_L remaining_L:
// remaining_0 = 1, remaining_{L+1} = remaining_L (1 - s_L); the coarsest level takes all that
// remains. With a normal bias of 0.25 spacings, a point on a surface that the band (1 spacing or
// more) covers has presence at least 3/4 in its cell even where the corners beyond the band are
// missing, so the fine probes that see it answer alone rather than with coarse ones mixed in; the
// fine level hands over to the coarser one as its presence falls to 0. No seam: B_L = S_L / a with
// S_L the unnormalised trilinear sum, continuous like a, and s is continuous with s(0) = 0, so
// s_L B_L is continuous wherever a > 0 and tends to 0 with a (B_L is a convex combination,
// bounded). Linear, like the trilinear weights themselves: its slope (4/3 per unit presence) is
// the least that reaches 1 at 3/4, so the transition is as gentle as it can be. Level L's cells
// with 8 placed corners end the chain, and probe_grid.hpp places the coarser levels so that the
// coarsest has all 8 wherever the finer ones leave a remainder in the probe bounds.
constexpr float kLevelFullPresence = 0.75f;
inline float level_share(float presence) {
    return presence >= kLevelFullPresence ? 1.0f : presence * (1.0f / kLevelFullPresence);
}

// The trilinear x backface weights of the 8 corners of a lookup (corner c = base + (c&1, c>>1&1,
// c>>2&1)), from the biased point p and the surface point. Backface (o.backface_weight): DDGI's
// ((dot(dir, n) + 1)/2)^2 + floor from the nominal probe position, and a cut (x 1e-6) for probes
// behind the surface's tangent plane, whose bits `cut` returns. runtime.hpp has a bit-identical
// SSE version (tested).
inline void corner_weights(const std::int32_t base[3], float h, const Vec3f& p, const Vec3f& surface, const Vec3f& n, float tx, float ty,
                           float tz, const LookupOptions& o, float w[8], std::uint8_t& cut) {
    cut = 0;
    for (int c = 0; c < 8; ++c) {
        const int dx = c & 1, dy = (c >> 1) & 1, dz = (c >> 2) & 1;
        float wc = (dx ? tx : 1 - tx) * (dy ? ty : 1 - ty) * (dz ? tz : 1 - tz);
        if (o.backface_weight) {
            const Vec3f probe = Vec3f{float(base[0] + dx), float(base[1] + dy), float(base[2] + dz)} * h;
            const Vec3f to = probe - p;
            const float d2 = to.x * to.x + to.y * to.y + to.z * to.z; // within a cell of p: no overflow
            const float c01 = d2 > 0 ? ((to.x * n.x + to.y * n.y + to.z * n.z) / std::sqrt(d2) + 1) * 0.5f : 1.0f;
            const float cw = c01 > 0.0001f ? c01 : 0.0001f; // not std::fmax: without -ffast-math it is a libm call
            wc *= cw * cw + o.backface_floor;
            const Vec3f ps = probe - surface;
            if (ps.x * n.x + ps.y * n.y + ps.z * n.z < 0) wc *= 1e-6f, cut = std::uint8_t(cut | 1u << c);
        }
        w[c] = wc;
    }
}

// The surface tools (the normal bias, the backface weight and the tangent-plane cut) are for points
// on surfaces, where half of a cell's corners sit behind the surface. In open air, where probes
// light dynamic objects, nothing justifies them: they drop half of a cell's corners and
// extrapolate from the rest. So a lookup applies them in proportion to the evidence of a surface
// under the point, `surface_presence`: each valid corner of the point's own cell (unbiased) says
// how near the point is to the plane the probe sees in its direction (its visibility data), 1
// within kSurfaceNear spacings along the ray from the probe, 0 beyond kSurfaceFar, linear
// between; the corners' trilinear weights average these, so the presence is continuous across
// cells. At presence 1 the lookup is the surface rule exactly; at 0 it is plain trilinear (with
// the visibility test); between, the bias is scaled and the weights blended.
constexpr float kSurfaceNear = 0.1f, kSurfaceFar = 0.3f;
// The evidence at occlusion ratio rho (occlusion_ratio at d).
inline float surface_evidence_at(float rho, const Vec3f& d) {
    if (!(rho > 0)) return 0.0f;
    const float len = std::sqrt(d.x * d.x + d.y * d.y + d.z * d.z);
    const float gap = std::fabs(len - len / rho);
    if (gap <= kSurfaceNear) return 1.0f;
    if (gap >= kSurfaceFar) return 0.0f;
    return (kSurfaceFar - gap) * (1.0f / (kSurfaceFar - kSurfaceNear));
}
inline float corner_surface_evidence(const ProbeView& v, const Vec3f& surface, float inv_h) {
    const Vec3f d = (surface - v.position) * inv_h;
    if (v.clear >> octant_of(d.x, d.y, d.z) & 1u) return 0.0f; // nothing seen in that octant
    return surface_evidence_at(occlusion_ratio(v.free, d.x, d.y, d.z), d);
}
// The same evidence, the planes of d's cone kept in `cone` (occlusion_ratio above).
inline float corner_surface_evidence(const ProbeView& v, const Vec3f& surface, float inv_h, OcclusionCone& cone) {
    const Vec3f d = (surface - v.position) * inv_h;
    if (v.clear >> octant_of(d.x, d.y, d.z) & 1u) return 0.0f;
    return surface_evidence_at(occlusion_ratio(v.free, d.x, d.y, d.z, cone), d);
}
// The presence from the corners' evidence e[c] (present[c]: a valid probe at corner c).
inline float surface_presence_of(float tx, float ty, float tz, const float e[8], const bool present[8]) {
    float sw = 0, se = 0;
    for (int c = 0; c < 8; ++c) {
        if (!present[c]) continue;
        const float w = ((c & 1) ? tx : 1 - tx) * ((c & 2) ? ty : 1 - ty) * ((c & 4) ? tz : 1 - tz);
        sw += w;
        se += w * e[c];
    }
    return sw > 0 ? se / sw : 1.0f;
}
// The presence of a surface at the point from its own cell's corners (fractions tx, ty, tz;
// present[c]: a valid probe at corner c); 1 where no corner is valid (the surface rule).
inline float surface_presence(const Vec3f& surface, float h, float tx, float ty, float tz, const ProbeView corner[8],
                              const bool present[8]) {
    const float inv_h = 1.0f / h;
    float e[8];
    for (int c = 0; c < 8; ++c)
        e[c] = present[c] ? corner_surface_evidence(corner[c], surface, inv_h) : 0.0f;
    return surface_presence_of(tx, ty, tz, e, present);
}
// surface_presence with each corner's cone planes kept in cones[c], for the visibility test that
// follows (CachedVisibilityTest).
inline float surface_presence(const Vec3f& surface, float h, float tx, float ty, float tz, const ProbeView corner[8], const bool present[8],
                              OcclusionCone cones[8]) {
    const float inv_h = 1.0f / h;
    float e[8];
    for (int c = 0; c < 8; ++c)
        e[c] = present[c] ? corner_surface_evidence(corner[c], surface, inv_h, cones[c]) : 0.0f;
    return surface_presence_of(tx, ty, tz, e, present);
}
// Whether the options use the surface tools at all (else the presence changes nothing).
inline bool uses_surface_tools(const LookupOptions& o) {
    return o.backface_weight || o.normal_bias != 0;
}
// The corner weights at surface presence s: weights(options, w, cut) gives a rule's (the surface
// rule with o; corner_weights or a bit-identical version); below 1 they are (1 - s) plain
// trilinear's + s the surface rule's, and nothing is cut.
template <typename Options, typename Weights>
inline void presence_corner_weights(float s, const Options& o, Weights&& weights, float w[8], std::uint8_t& cut) {
    weights(o, w, cut);
    if (!(s < 1)) return;
    float wp[8];
    if (o.backface_weight) {
        Options plain = o;
        plain.backface_weight = false;
        std::uint8_t none;
        weights(plain, wp, none);
    } else { // the plain rule is o's own: the same weights
        for (int c = 0; c < 8; ++c)
            wp[c] = w[c];
    }
    for (int c = 0; c < 8; ++c)
        w[c] = (1 - s) * wp[c] + s * w[c];
    cut = 0;
}

// The probes a lookup blends and their normalised weights (sum 1).
struct LookupWeights {
    std::uint32_t id[8 + 27];
    float w[8 + 27];
    int count = 0;
    bool hidden = false;   // no probe near the point can see it: the blend ignores visibility
    bool fallback = false; // the block around the point was blended in
};

// The scalar visibility test of `count` probes at offsets d (spacings): visibility_weight(*views[k],
// d[k], o) into vis[k]. resolve_weights takes any tester that gives these same bits (runtime_common.hpp
// has an SSE2 one that tests 4 probes at a time).
struct ScalarVisibilityTest {
    void operator()(const ProbeView* const views[], const Vec3f d[], int count, const LookupOptions& o, float vis[]) const {
        for (int k = 0; k < count; ++k)
            vis[k] = visibility_weight(*views[k], d[k], o);
    }
};

// ScalarVisibilityTest's bits, the planes of each probe's cone taken from `cones` (count of them,
// filled by surface_presence) where one holds that probe's data, else read into a spare.
struct CachedVisibilityTest {
    OcclusionCone* cones;
    int count;
    void operator()(const ProbeView* const views[], const Vec3f d[], int n, const LookupOptions& o, float vis[]) const {
        for (int k = 0; k < n; ++k) {
            OcclusionCone spare;
            OcclusionCone* cone = &spare;
            for (int c = 0; c < count; ++c)
                if (cones[c].data == views[k]->free) cone = &cones[c];
            vis[k] = visibility_weight(*views[k], d[k], o, *cone);
        }
    }
};

// From the corner weights `w` and views (present[c]: a valid probe at corner c), the final
// weights. The probes must see `seen` (visibility_point()): the point itself, not the biased one,
// which the normal bias may have pushed through a wall. Corners in `cut` (behind the surface's
// tangent plane: corner_weights) count as hidden without a test: they carry a millionth of
// their weight already, and half of a lookup's corners are cut on average. find(i, j, k, view)
// -> bool gives the probes around `seen` for the fallback; test(views, d, count, o, vis) tests
// visibility as ScalarVisibilityTest does (the corners first, then the fallback's probes, each
// set in one call, so that a tester can take them several at a time).
// Returns false when no corner with weight holds a valid probe.
template <typename FindProbe, typename TestVisibility>
inline bool resolve_weights(const Vec3f& seen, float h, const float w[8], const ProbeView corner[8], const bool present[8],
                            std::uint8_t cut, const LookupOptions& o, FindProbe&& find, TestVisibility&& test, LookupWeights& out) {
    out.count = 0;
    out.hidden = out.fallback = false;
    float w0 = 0;
    for (int c = 0; c < 8; ++c)
        if (present[c] && w[c] > 0) w0 += w[c];
    if (!(w0 > 0)) return false;
    const float inv_h = 1.0f / h;
    // The corners to test: present, with weight, not cut.
    float wv[8], w1 = 0;
    const ProbeView* tested[8];
    Vec3f td[8];
    int tc[8], nt = 0;
    for (int c = 0; c < 8; ++c) {
        wv[c] = 0;
        if (!present[c] || !(w[c] > 0)) continue;
        if (!o.visibility)
            wv[c] = w[c];
        else if (!(cut >> c & 1u))
            tested[nt] = &corner[c], td[nt] = (seen - corner[c].position) * inv_h, tc[nt++] = c;
        // cut: hidden, wv stays 0
    }
    float vis[27];
    if (nt > 0) test(tested, td, nt, o, vis);
    for (int k = 0; k < nt; ++k)
        wv[tc[k]] = w[tc[k]] * vis[k];
    for (int c = 0; c < 8; ++c)
        w1 += wv[c];
    const float share = w1 / w0;
    if (!o.visibility || share >= kVisibleShareFallback) {
        const float inv = 1.0f / w1;
        for (int c = 0; c < 8; ++c)
            if (wv[c] > 0) out.id[out.count] = corner[c].id, out.w[out.count++] = wv[c] * inv;
        return true;
    }
    // Too little of the cell can see the point: blend in the visible probes within 1.5 spacings
    // of the point itself (all in the 3^3 block around its nearest grid point).
    ProbeView nb[27];
    const ProbeView* nbp[27];
    Vec3f nd[27];
    float fall[27], wf[27], wfs = 0;
    int nn = 0;
    const Vec3f gs = seen * inv_h;
    const float sx = std::floor(gs.x + 0.5f), sy = std::floor(gs.y + 0.5f), sz = std::floor(gs.z + 0.5f);
    const bool in_range = std::fabs(sx) < 2e9f && std::fabs(sy) < 2e9f && std::fabs(sz) < 2e9f;
    const std::int32_t sb[3] = {in_range ? std::int32_t(sx) : 0, in_range ? std::int32_t(sy) : 0, in_range ? std::int32_t(sz) : 0};
    for (int z = -1; z <= 1 && in_range; ++z)
        for (int y = -1; y <= 1; ++y)
            for (int x = -1; x <= 1; ++x) {
                ProbeView& v = nb[nn];
                if (!find(sb[0] + x, sb[1] + y, sb[2] + z, v)) continue;
                const Vec3f d = (seen - v.position) * inv_h;
                const float r2 = d.x * d.x + d.y * d.y + d.z * d.z;
                if (!(r2 < kFallbackRadius2)) continue;
                fall[nn] = (1.0f - r2 / kFallbackRadius2) * (1.0f - r2 / kFallbackRadius2);
                nbp[nn] = &v, nd[nn++] = d;
            }
    if (nn > 0) test(nbp, nd, nn, o, vis);
    int m = 0;
    for (int k = 0; k < nn; ++k) {
        const float fw = fall[k] * vis[k];
        if (!(fw > 0)) continue;
        nbp[m] = nbp[k], wf[m] = fw, wfs += fw, ++m;
    }
    if (!(wfs > 0)) {
        if (w1 > 0) { // only the few visible corners
            const float inv = 1.0f / w1;
            for (int c = 0; c < 8; ++c)
                if (wv[c] > 0) out.id[out.count] = corner[c].id, out.w[out.count++] = wv[c] * inv;
            return true;
        }
        out.hidden = true; // nothing nearby sees the point: ignore visibility rather than return nothing
        const float inv = 1.0f / w0;
        for (int c = 0; c < 8; ++c)
            if (present[c] && w[c] > 0) out.id[out.count] = corner[c].id, out.w[out.count++] = w[c] * inv;
        return true;
    }
    out.fallback = true;
    const float alpha = share / kVisibleShareFallback; // in [0, 1)
    if (w1 > 0) {
        const float inv = alpha / w1;
        for (int c = 0; c < 8; ++c)
            if (wv[c] > 0) out.id[out.count] = corner[c].id, out.w[out.count++] = wv[c] * inv;
    }
    const float inv = (1.0f - alpha) / wfs;
    for (int k = 0; k < m; ++k)
        out.id[out.count] = nbp[k]->id, out.w[out.count++] = wf[k] * inv;
    return true;
}
template <typename FindProbe>
inline bool resolve_weights(const Vec3f& seen, float h, const float w[8], const ProbeView corner[8], const bool present[8],
                            std::uint8_t cut, const LookupOptions& o, FindProbe&& find, LookupWeights& out) {
    return resolve_weights(seen, h, w, corner, present, cut, o, find, ScalarVisibilityTest{}, out);
}

} // namespace tprobe
