// tprobe: irradiance lookups in a baked volume (the brute-force reference they are judged by:
// reference.hpp).
#pragma once

#include "../core/specular.hpp"
#include "../core/tvector.hpp"
#include "../core/visibility.hpp"
#include "../probe_volume.hpp"
#include "../reference.hpp"
#include "../scene.hpp"

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace tprobe {

// Every representation and decode a volume can be read with.
enum class Basis {
    tvec_ahd,
    tvec_literal,
    tvec_linear,
    tvec_geomerics,
    tvec_blend,
    tvec_hallucinated,
    tz,
    tl2,
    sh1_linear,
    sh1_geomerics,
    zh3,
    sh2
};
// The representation `query`, `sweep` and `export` use unless told otherwise, chosen by error
// against bytes per probe (docs/representations.md).
constexpr Basis kDefaultBasis = Basis::tl2;
const std::vector<Basis>& all_bases();
const char* basis_name(Basis b);
Basis parse_basis(const std::string& name); // throws naming the accepted names
// Stored scalars per probe for a representation (6 for the T-vector, 7 T-vector + zonal, 27 for
// tl2 (6 of them half or float, 21 in 8 bits), 12 SH L1, 15 ZH3, 27 SH L2).
int basis_floats(Basis b);
// Bytes per probe of a representation's payload as the runtime stores it, in float and in half
// precision (tl2's 22 quantised bytes are the same in both).
int basis_bytes(Basis b, bool half);

// The probe payload blended by the lookup rule (visibility.hpp): the 8 probes around the point,
// with trilinear, backface and visibility weights as options say.
struct Blend {
    TVectorf t{};
    SHL2RGB<float> sh{};
    Vec3f zh3_zonal{};
    // tl2 (tl2.hpp): each probe's 27 YCoCg coefficients as its tl2 bytes give them back, blended.
    float tl2[3][9] = {};
    float weight = 0; // sum of the normalised weights used (1 up to rounding)
    int probes = 0;
    bool hidden = false, fallback = false; // LookupWeights' flags, over the levels blended
    unsigned levels = 0;                   // bit L: level L took part
    // The share of the point the levels' placed probes cover (1 - what the coarsest level left):
    // 1 inside the probe bounds; below 1 only outside them, where the blend is renormalised.
    float coverage = 0;
};
// Runtime defaults (LookupOptions{}) for surface lookups as a renderer makes them; in_air_lookup()
// for points in the air (compare's probe centres and midpoints): no normal bias, no backface
// weight, the visibility test on.
LookupOptions in_air_lookup();
// Throws when no valid probe is around p, or p or n is not finite (n need not be unit).
Blend blend_at(const ProbeVolume& vol, const Vec3d& p, const Vec3d& n, const LookupOptions& o);
Vec3f evaluate(const Blend& b, Basis basis, const Vec3f& n);
// The glossy lobe's outgoing radiance towards unit wo (W m^-2 sr^-1) reconstructed from the
// blend by `method` (core/specular.hpp); n unit.
Vec3f evaluate_specular(const Blend& b, specular::Method method, const Vec3f& n, const Vec3f& wo, const specular::Lobe& lobe);
Vec3f query_irradiance(const ProbeVolume& vol, const Vec3d& p, const Vec3d& n, Basis basis, const LookupOptions& o);

} // namespace tprobe
