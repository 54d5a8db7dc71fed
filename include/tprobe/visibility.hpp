// tprobe: which probes can see a lookup point, so that light never crosses a wall.
// Header-only, standard C++ only: the C++ runtime (runtime.hpp), `query` and the denoiser use these
// functions, and runtime.glsl repeats them line for line.
//
// Data per probe (traced at bake time from the probe's final position, 78 bytes): along each of
// the 26 directions o to its grid neighbours (|o| = 1, sqrt 2 or sqrt 3 spacings), the distance to
// the first surface as a fraction f of |o| h, up to kFreeRange, in one byte (encode_free_fraction),
// and that surface's normal m (facing the probe) in two (encode_octahedral).
//
// The test. Each hit k defines a plane, dot(x, m_k) = f_k dot(o_k, m_k); a point at offset d (in
// spacings) lies beyond it by the ratio rho_k(d) = dot(d, m_k) / (f_k dot(o_k, m_k)) (> 1: behind).
// The 26 directions split the sphere into 48 cones, each spanned by one face, one edge and one
// corner direction of the cube around the probe (the Kuhn split of each cube face in two). Write
// c1 >= c2 >= c3 for |d|'s sorted components: d = (c1 - c2) oF + (c2 - c3) oE + c3 oD, and these
// weights w_k (the piecewise-linear hat functions of the directions) say how close d lies to each
// direction, and the nearest plane hit along d's cone counts:
//     rho(d) = max_k min(1, w_k / (kPlaneFade c1)) max(rho_k(d), 0)   over the hits k of d's cone
// (occlusion_ratio; 0 when none hit). The nearest plane is the right one for a single plane (a
// wall, also when it is parallel to some directions: they miss and do not count), in a concave
// corner (a floor meeting a wall: the point is in front of both, so nothing is cut off), and for a
// thin wall standing on a floor (behind one plane is hidden, whatever the other says). Near a
// convex edge the extended plane of one face may hide a few points beside it (never a leak). Each
// plane fades out over a thin band at the edge of its direction's star, so rho is continuous.
// The point is hidden by its gap beyond the surface, |d| (1 - 1/rho) spacings, faded
// out smoothly between visibility_start and visibility_end (DDGI's Chebyshev test plays this role
// with depth moments; Majercik et al. 2019).
//
// A lookup blends the 8 corner probes of its cell with trilinear x backface x visibility weights.
// Visibility is tested at the lookup point itself (lifted visibility_start spacings along n), not at
// the point the normal bias moved, which may be beyond a wall. Where the visible probes carry less
// than kVisibleShareFallback of the trilinear weight, the visible probes within two spacings of
// the point (its 4^3 block) are blended in, weighted by (1 - r^2/4)^2 (r in spacings), in
// proportion to the missing share: continuous, and an answer wherever a valid probe nearby can see the point. Where no probe of the block can see it (a point inside geometry), the
// blend without visibility is returned and LookupWeights::hidden says so.
#pragma once

#include "vec3.hpp"

#include <cmath>
#include <cstdint>

namespace tprobe {

constexpr int kFreeDirections = 26;
constexpr float kFreeRange = 2.0f;        // rays are traced to 2 neighbour distances
constexpr std::uint8_t kFreeNoHit = 255;  // nothing within kFreeRange
constexpr float kOffsetUnit = 1.0f / 4096; // probe offsets are stored as int16 multiples of h/4096
constexpr float kVisibleShareFallback = 0.05f;
constexpr float kPlaneFade = 0.05f; // a hit's plane fades over this share of the weights at its star's edge

// Direction index of the neighbour offset (x, y, z) in {-1, 0, 1}^3 \ {0}: x fastest, the centre
// skipped (probe_volume.hpp's NeighbourOffsets order).
constexpr int free_direction(int x, int y, int z) {
    const int lin = (z + 1) * 9 + (y + 1) * 3 + (x + 1);
    return lin < 13 ? lin : lin - 1;
}

// One byte per direction: c = round(254 sqrt(f / 2)) (finer near the probe, where walls matter
// most: 0.011 of a neighbour distance at f = 1), 255 for no hit.
inline std::uint8_t encode_free_fraction(float f) {
    if (!(f < kFreeRange)) return kFreeNoHit; // also NaN: nothing was hit
    if (!(f > 0)) return 0;
    const float c = std::floor(254.0f * std::sqrt(f / kFreeRange) + 0.5f);
    return std::uint8_t(c < 254.0f ? c : 254.0f);
}
// 1/f per code (0 for no hit; code 0 reads as c = 1/2), built at compile time.
struct FreeInverseTable {
    float g[256];
    constexpr FreeInverseTable() : g{} {
        for (int c = 0; c < 255; ++c) {
            const float cc = c == 0 ? 0.5f : float(c);
            g[c] = 32258.0f / (cc * cc); // 1 / (2 (c/254)^2); 254^2 / 2 = 32258
        }
        g[255] = 0.0f;
    }
};
inline constexpr FreeInverseTable kFreeInverse{};
inline float free_fraction(std::uint8_t c) { return c == kFreeNoHit ? INFINITY : 1.0f / kFreeInverse.g[c]; }

// The surface's normal at each hit, facing the probe, in 16 bits: octahedral (Cigolle et al.,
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
inline Vec3f decode_octahedral(std::uint8_t lo, std::uint8_t hi) {
    float u = float(lo) * (2.0f / 255.0f) - 1.0f, v = float(hi) * (2.0f / 255.0f) - 1.0f;
    const float z = 1.0f - std::fabs(u) - std::fabs(v);
    if (z < 0) {
        const float fu = (1 - std::fabs(v)) * (u >= 0 ? 1.0f : -1.0f), fv = (1 - std::fabs(u)) * (v >= 0 ? 1.0f : -1.0f);
        u = fu, v = fv;
    }
    return {u, v, z};
}

// A probe's visibility data: the 26 distance codes, then the 26 normals (little-endian uint16).
constexpr int kVisibilityDataBytes = 3 * kFreeDirections;

// rho(d) above; d in spacings from the probe. rho <= 1: in front of the surface.
inline float occlusion_ratio(const std::uint8_t data[kVisibilityDataBytes], float dx, float dy, float dz) {
    const float a[3] = {std::fabs(dx), std::fabs(dy), std::fabs(dz)};
    const int s[3] = {dx < 0 ? -1 : 1, dy < 0 ? -1 : 1, dz < 0 ? -1 : 1};
    int o0 = 0, o1 = 1, o2 = 2, t;
    if (a[o0] < a[o1]) t = o0, o0 = o1, o1 = t;
    if (a[o1] < a[o2]) t = o1, o1 = o2, o2 = t;
    if (a[o0] < a[o1]) t = o0, o0 = o1, o1 = t;
    // The cone's face, edge and corner directions and their weights.
    int dir[3][3] = {{0, 0, 0}, {0, 0, 0}, {s[0], s[1], s[2]}};
    dir[0][o0] = dir[1][o0] = s[o0];
    dir[1][o1] = s[o1];
    const float b[3] = {a[o0] - a[o1], a[o1] - a[o2], a[o2]};
    const float band = kPlaneFade * a[o0];
    float rho = 0;
    for (int k = 0; k < 3; ++k) {
        const int idx = free_direction(dir[k][0], dir[k][1], dir[k][2]);
        const std::uint8_t code = data[idx];
        if (code == kFreeNoHit || !(b[k] > 0)) continue;
        const Vec3f m = decode_octahedral(data[kFreeDirections + 2 * idx], data[kFreeDirections + 2 * idx + 1]);
        const float om = float(dir[k][0]) * m.x + float(dir[k][1]) * m.y + float(dir[k][2]) * m.z;
        // A grazing hit's plane is ill-conditioned along o: cap its slant at about 84 degrees.
        const float lim = -0.1f * (std::fabs(m.x) + std::fabs(m.y) + std::fabs(m.z));
        float rk = kFreeInverse.g[code] * (dx * m.x + dy * m.y + dz * m.z) / (om < lim ? om : lim);
        if (b[k] < band) rk *= b[k] / band; // fades out at the edge of its direction's star
        rho = rk > rho ? rk : rho;
    }
    return rho;
}

// 1 where the point at d (spacings) is visible from the probe, 0 where it is more than `end`
// spacings behind the probe's surface, smooth (C1) in between.
inline float visibility_weight(const std::uint8_t free[kVisibilityDataBytes], float dx, float dy, float dz, float start, float end) {
    const float rho = occlusion_ratio(free, dx, dy, dz);
    if (!(rho > 1.0f)) return 1.0f;
    const float len = std::sqrt(dx * dx + dy * dy + dz * dz);
    const float gap = len - len / rho;
    if (gap <= start) return 1.0f;
    if (gap >= end) return 0.0f;
    const float x = (gap - start) / (end - start);
    return 1.0f - x * x * (3.0f - 2.0f * x);
}

// Lookup options shared by every consumer (runtime.hpp's SampleOptions, `query`, `render`).
struct LookupOptions {
    float normal_bias = 0.25f;     // move the lookup point this many spacings along the normal
    bool backface_weight = true;   // DDGI: weight probes behind the surface down (below)
    float backface_floor = 0.2f;
    bool visibility = true;        // the test above; false only to compare with it off
    float visibility_start = 0.02f, visibility_end = 0.06f; // spacings behind a probe's surface
};

// A probe as a lookup sees it: an id for the caller, its final position (world) and its 26 codes.
struct ProbeView {
    std::uint32_t id = 0;
    Vec3f position{};
    const std::uint8_t* free = nullptr;
};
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

// The trilinear x backface weights of the 8 corners of a lookup (corner c = base + (c&1, c>>1&1,
// c>>2&1)), from the biased point p and the surface point. Backface (o.backface_weight): DDGI's
// ((dot(dir, n) + 1)/2)^2 + floor from the nominal probe position, and a cut (x 1e-6) for probes
// behind the surface's tangent plane. runtime.hpp has a bit-identical SSE version (tested).
inline void corner_weights(const std::int32_t base[3], float h, const Vec3f& p, const Vec3f& surface, const Vec3f& n, float tx, float ty,
                           float tz, const LookupOptions& o, float w[8]) {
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
            if (ps.x * n.x + ps.y * n.y + ps.z * n.z < 0) wc *= 1e-6f;
        }
        w[c] = wc;
    }
}

// The probes a lookup blends and their normalised weights (sum 1).
struct LookupWeights {
    std::uint32_t id[8 + 64];
    float w[8 + 64];
    int count = 0;
    bool hidden = false;      // no probe near the point can see it: the blend ignores visibility
    bool fallback = false;    // the block around the point was blended in
};

// From the corner weights `w` and views (present[c]: a valid probe at corner c), the final
// weights. The probes must see `seen` (visibility_point()): the point itself, not the biased one,
// which the normal bias may have pushed through a wall. find(i, j, k, view) -> bool gives the
// probes around `seen` for the fallback.
// Returns false when no corner with weight holds a valid probe.
template <typename FindProbe>
inline bool resolve_weights(const Vec3f& seen, float h, const float w[8], const ProbeView corner[8],
                            const bool present[8], const LookupOptions& o, FindProbe&& find, LookupWeights& out) {
    out.count = 0;
    out.hidden = out.fallback = false;
    float w0 = 0;
    for (int c = 0; c < 8; ++c)
        if (present[c] && w[c] > 0) w0 += w[c];
    if (!(w0 > 0)) return false;
    const float inv_h = 1.0f / h;
    float wv[8], w1 = 0;
    for (int c = 0; c < 8; ++c) {
        wv[c] = 0;
        if (!present[c] || !(w[c] > 0)) continue;
        float vis = 1.0f;
        if (o.visibility) {
            const Vec3f d = (seen - corner[c].position) * inv_h;
            vis = visibility_weight(corner[c].free, d.x, d.y, d.z, o.visibility_start, o.visibility_end);
        }
        wv[c] = w[c] * vis;
        w1 += wv[c];
    }
    const float share = w1 / w0;
    if (!o.visibility || share >= kVisibleShareFallback) {
        const float inv = 1.0f / w1;
        for (int c = 0; c < 8; ++c)
            if (wv[c] > 0) out.id[out.count] = corner[c].id, out.w[out.count++] = wv[c] * inv;
        return true;
    }
    // Too little of the cell can see the point: blend in the visible probes within two spacings of
    // the point itself (all in the 4^3 block around its cell).
    ProbeView nb[64];
    float wf[64], wfs = 0;
    int m = 0;
    const Vec3f gs = seen * inv_h;
    const float sx = std::floor(gs.x), sy = std::floor(gs.y), sz = std::floor(gs.z);
    const bool in_range = std::fabs(sx) < 2e9f && std::fabs(sy) < 2e9f && std::fabs(sz) < 2e9f;
    const std::int32_t sb[3] = {in_range ? std::int32_t(sx) : 0, in_range ? std::int32_t(sy) : 0, in_range ? std::int32_t(sz) : 0};
    for (int z = -1; z <= 2 && in_range; ++z)
        for (int y = -1; y <= 2; ++y)
            for (int x = -1; x <= 2; ++x) {
                ProbeView v;
                if (!find(sb[0] + x, sb[1] + y, sb[2] + z, v)) continue;
                const Vec3f d = (seen - v.position) * inv_h;
                const float r2 = d.x * d.x + d.y * d.y + d.z * d.z;
                if (!(r2 < 4.0f)) continue;
                const float fall = (1.0f - 0.25f * r2) * (1.0f - 0.25f * r2);
                const float fw = fall * visibility_weight(v.free, d.x, d.y, d.z, o.visibility_start, o.visibility_end);
                if (!(fw > 0)) continue;
                nb[m] = v, wf[m] = fw, wfs += fw, ++m;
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
    for (int k = 0; k < m; ++k) out.id[out.count] = nb[k].id, out.w[out.count++] = wf[k] * inv;
    return true;
}

} // namespace tprobe
