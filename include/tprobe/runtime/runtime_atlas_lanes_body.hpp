// tprobe runtime: the body of Atlas::sample_lanes4 and Atlas::sample_lanes8, included once per lane
// width by runtime_atlas_lanes.hpp (so it has no include guard) with
//   TPROBE_RT_LANES_FUNCTION  the member it defines: sample_lanes4 or sample_lanes8
//   TPROBE_RT_LANES_OPS       that width's operations: detail::Lanes4 or detail::Lanes8
//   TPROBE_RT_LANES_TARGET    that width's target attribute (none for SSE2)
//
// Up to W lookups at once (W = the width), one per lane, where level 0's cell answers each of them
// alone: its presence takes the whole share (at least kLevelFullPresence, or a single level), and
// the visible share is at least kVisibleShareFallback (no fallback block). Every lane applies
// sample_cells' operations in its order (corner_weights, resolve_weights, blend_weights,
// finish_blend), so the bits are the same (tests/test_atlas.cpp); what the lanes save is the
// per-lookup latency of the scalar chain. Returns the mask of lanes answered here (rgb written);
// the caller takes the others through sample_cells. `lane_cells` are a sampler's level-0 cells (W
// of them are used), held from batch to batch: a lane takes the previous lane's cell, any held one,
// or reads into one no earlier lane of the batch uses.

TPROBE_RT_LANES_TARGET inline unsigned Atlas::TPROBE_RT_LANES_FUNCTION(const float* pin, const float* nin, int lanes, float* rgb,
                                                                       const SampleOptions& o, AtlasCell lane_cells[8]) const {
    using namespace detail;
    using L = TPROBE_RT_LANES_OPS;
    using F = L::F;
    using I = L::I;
    constexpr int W = L::width;
    constexpr int kRegisters = 8 / W; // registers per corner's 8 payload channels
    const float h = spacing_[0];
    alignas(32) float sx[W], sy[W], sz[W], nx[W], ny[W], nz[W];
    for (int l = 0; l < W; ++l) {
        const int q = 3 * (l < lanes ? l : 0);
        sx[l] = pin[q], sy[l] = pin[q + 1], sz[l] = pin[q + 2], nx[l] = nin[q], ny[l] = nin[q + 1], nz[l] = nin[q + 2];
    }
    const F Sx = L::load(sx), Sy = L::load(sy), Sz = L::load(sz);
    const F Nx = L::load(nx), Ny = L::load(ny), Nz = L::load(nz);
    const F S[3] = {Sx, Sy, Sz}, N[3] = {Nx, Ny, Nz};
    // sample_level: p = surface + n (bias h), g = p / h, its floor and fraction.
    const F bias = L::set1(o.normal_bias * h), vh = L::set1(h);
    const F P[3] = {L::add(Sx, L::mul(Nx, bias)), L::add(Sy, L::mul(Ny, bias)), L::add(Sz, L::mul(Nz, bias))};
    const F Gx = L::div(P[0], vh), Gy = L::div(P[1], vh), Gz = L::div(P[2], vh);
    const F Fx = L::floor(Gx), Fy = L::floor(Gy), Fz = L::floor(Gz);
    const F limit = L::set1(0x1p29f), sign = L::set1(-0.0f);
    const unsigned in_range = L::bits(
        L::bit_and(L::bit_and(L::lt(L::and_not(sign, Fx), limit), L::lt(L::and_not(sign, Fy), limit)), L::lt(L::and_not(sign, Fz), limit)));
    const F Tx = L::sub(Gx, Fx), Ty = L::sub(Gy, Fy), Tz = L::sub(Gz, Fz);
    alignas(32) float tx[W], ty[W], tz[W];
    L::store(tx, Tx), L::store(ty, Ty), L::store(tz, Tz);
    // Integer bases (lanes out of range read as 0 and are dropped).
    alignas(32) std::int32_t bx[W], by[W], bz[W];
    const F ok = L::lanes(in_range);
    const I Bx = L::truncate(L::bit_and(ok, Fx)), By = L::truncate(L::bit_and(ok, Fy)), Bz = L::truncate(L::bit_and(ok, Fz));
    L::store(bx, Bx), L::store(by, By), L::store(bz, Bz);
    // Each lane's cell. Points in order meet the same cells in different lanes from batch to batch.
    AtlasCell* cell[W];
    unsigned fast = 0, used = 0;
    for (int l = 0; l < lanes; ++l) {
        const std::int32_t base[3] = {bx[l], by[l], bz[l]};
        auto holds = [&](const AtlasCell& c) { return c.known && c.base[0] == base[0] && c.base[1] == base[1] && c.base[2] == base[2]; };
        cell[l] = l > 0 && holds(*cell[l - 1]) ? cell[l - 1] : nullptr;
        for (int k = 0; k < W && !cell[l]; ++k)
            if (holds(lane_cells[k])) cell[l] = &lane_cells[k], used |= 1u << k;
        if (!cell[l]) {
            int k = l;
            while (used >> k & 1u)
                k = (k + 1) % W;
            read_cell(0, base, lane_cells[k]);
            cell[l] = &lane_cells[k], used |= 1u << k;
        }
        if (!(in_range >> l & 1) || cell[l]->empty) continue;
        const float presence = level_presence(tx[l], ty[l], tz[l], cell[l]->placed);
        if (presence > 0 && (levels_ == 1 || presence >= kLevelFullPresence)) fast |= 1u << l;
    }
    // The lanes apply the surface rule: points with less than a whole surface under them (open
    // air) go through the sampler.
    if (uses_surface_tools(o))
        for (int l = 0; l < lanes; ++l)
            if (fast >> l & 1u) {
                const Vec3f at{sx[l], sy[l], sz[l]};
                if (presence_in_cells(at, lane_cells, W) < 1) fast &= ~(1u << l);
            }
    if (!fast) return 0;
    // Lanes not answered here compute on a fast lane's cell (their results are dropped).
    int first = 0;
    while (!(fast >> first & 1u))
        ++first;
    for (int l = 0; l < W; ++l)
        if (!(fast >> l & 1u)) cell[l] = cell[first];
    // corner_weights (trilinear x backface, cut) per corner, the lanes side by side.
    const F one = L::set1(1.0f), zero = L::zero();
    const F Wx[2] = {L::sub(one, Tx), Tx}, Wy[2] = {L::sub(one, Ty), Ty}, Wz[2] = {L::sub(one, Tz), Tz};
    F wc[8], present[8], cut[8];
    F w0 = zero;
    for (int c = 0; c < 8; ++c) {
        const int dx = c & 1, dy = c >> 1 & 1, dz = c >> 2 & 1;
        F w = L::mul(L::mul(Wx[dx], Wy[dy]), Wz[dz]);
        cut[c] = zero;
        if (o.backface_weight) {
            const F q[3] = {L::corner(Bx, dx, vh), L::corner(By, dy, vh), L::corner(Bz, dz, vh)};
            w = L::backface(w, q, P, S, N, o.backface_floor, cut[c]);
        }
        wc[c] = w;
        unsigned valid = 0;
        for (int l = 0; l < W; ++l)
            valid |= (cell[l]->valid >> c & 1u) << l;
        present[c] = L::bit_and(L::gt(w, zero), L::lanes(valid));
        w0 = L::add(w0, L::bit_and(present[c], w));
    }
    // resolve_weights: the visibility test of the present corners that are not cut, as seen from
    // the point lifted by visibility_start.
    F wv[8], w1 = zero;
    if (o.visibility) {
        const F lift = L::set1(o.visibility_start * h), inv_h = L::set1(1.0f / h);
        const F Vx = L::add(Sx, L::mul(Nx, lift)), Vy = L::add(Sy, L::mul(Ny, lift)), Vz = L::add(Sz, L::mul(Nz, lift));
        for (int c = 0; c < 8; ++c) {
            const F tested = L::and_not(cut[c], present[c]);
            if (!L::bits(tested)) {
                wv[c] = zero;
                continue;
            }
            alignas(32) float qx[W], qy[W], qz[W];
            const DecodedVisibility* entry[W];
            for (int l = 0; l < W; ++l) {
                const ProbeView& v = cell[l]->views[c];
                qx[l] = v.position.x, qy[l] = v.position.y, qz[l] = v.position.z;
                entry[l] = cell[l]->decoded[c];
            }
            const F Dx = L::mul(L::sub(Vx, L::load(qx)), inv_h), Dy = L::mul(L::sub(Vy, L::load(qy)), inv_h),
                    Dz = L::mul(L::sub(Vz, L::load(qz)), inv_h);
            // visibility_weight's clear-octant shortcut, per lane.
            const unsigned ox = L::bits(L::lt(Dx, zero)), oy = L::bits(L::lt(Dy, zero)), oz = L::bits(L::lt(Dz, zero));
            unsigned clear = 0;
            for (int l = 0; l < W; ++l)
                clear |= (unsigned(cell[l]->views[c].clear) >> ((ox >> l & 1u) | (oy >> l & 1u) << 1 | (oz >> l & 1u) << 2) & 1u) << l;
            F vis = one;
            if (clear != (1u << W) - 1u)
                vis = L::select(L::lanes(clear), one, L::visibility(Dx, Dy, Dz, o.visibility_start, o.visibility_end, entry));
            wv[c] = L::bit_and(tested, L::mul(wc[c], vis));
        }
    } else {
        for (int c = 0; c < 8; ++c)
            wv[c] = L::bit_and(present[c], wc[c]);
    }
    for (int c = 0; c < 8; ++c)
        w1 = L::add(w1, wv[c]);
    const F share = L::div(w1, L::select(L::gt(w0, zero), w0, one));
    F answered = L::gt(w0, zero);
    if (o.visibility) answered = L::bit_and(answered, L::ge(share, L::set1(kVisibleShareFallback)));
    fast &= L::bits(answered);
    if (!fast) return 0;
    const F inv = L::div(one, L::select(L::gt(w1, zero), w1, one));
    // Each corner's weight in each lane, and whether it blends (w > 0): the blend adds +0 where it
    // does not, which leaves a sum that starts at +0 unchanged, as skipping the corner does.
    alignas(32) float weight[8][W];
    alignas(32) std::int32_t blends[8][W];
    for (int c = 0; c < 8; ++c) {
        L::store(weight[c], L::mul(wv[c], inv));
        L::store_mask(blends[c], L::gt(wv[c], zero));
    }
    // blend_weights (level 0's share is 1, so w x 1 = w) and finish_blend, per lane.
    const DecodeMode mode = mode_of(o);
    if (mode.want_sh) { // SH L1 blends the SH textures too, through add_texel
        for (int l = 0; l < lanes; ++l) {
            if (!(fast >> l & 1u)) continue;
            __m128 acc[5] = {_mm_setzero_ps(), _mm_setzero_ps(), _mm_setzero_ps(), _mm_setzero_ps(), _mm_setzero_ps()};
            for (int c = 0; c < 8; ++c)
                if (blends[c][l]) add_texel(cell[l]->texel[c], weight[c][l] * 1.0f, true, acc);
            finish_blend_sse(acc, 1.0f, 0.0f, Vec3f{nx[l], ny[l], nz[l]}, mode.decode, true, false, rgb + 3 * l);
        }
        return fast;
    }
    // The other decodes blend each corner's payload from the cell's converted copy (one multiply
    // and add per channel, as add_texel's).
    const unsigned char* first_texture = irradiance_;
    const unsigned char* second_texture = irradiance_ + 8 * std::size_t(texels_);
    alignas(32) float blended[W][8]; // per lane: (v.xyz, Y, Co, Cg, Z, 0)
    for (int l = 0; l < W; ++l) {
        F acc[kRegisters];
        for (int r = 0; r < kRegisters; ++r)
            acc[r] = zero;
        if (fast >> l & 1u) {
            AtlasCell& at = *cell[l];
            if (!at.payload_known) L::convert_cell(first_texture, second_texture, inv_exposure_, at);
            for (int c = 0; c < 8; ++c) {
                const F w = L::set1(weight[c][l] * 1.0f), blend = L::all_or_none(blends[c][l]);
                for (int r = 0; r < kRegisters; ++r)
                    acc[r] = L::add(acc[r], L::bit_and(blend, L::mul(L::load(at.payload[c] + W * r), w)));
            }
        }
        for (int r = 0; r < kRegisters; ++r)
            L::store(blended[l] + W * r, acc[r]);
    }
    if (mode.want_zonal) { // finish_blend's tz decode (remaining is 0: no renormalisation), four lanes at a time
        for (int group = 0; group < W / 4; ++group) {
            alignas(16) float col[7][4];
            for (int k = 0; k < 7; ++k)
                for (int j = 0; j < 4; ++j)
                    col[k][j] = blended[4 * group + j][k];
            const __m128 v[3] = {_mm_load_ps(col[0]), _mm_load_ps(col[1]), _mm_load_ps(col[2])};
            const __m128 n4[3] = {_mm_load_ps(nx + 4 * group), _mm_load_ps(ny + 4 * group), _mm_load_ps(nz + 4 * group)};
            __m128 e[3];
            const int rare = irradiance_tz4(v, _mm_load_ps(col[3]), _mm_load_ps(col[4]), _mm_load_ps(col[5]), _mm_load_ps(col[6]), n4, e);
            alignas(16) float out[3][4];
            for (int k = 0; k < 3; ++k)
                _mm_store_ps(out[k], e[k]);
            for (int j = 0; j < 4; ++j) {
                const int l = 4 * group + j;
                if (l >= lanes || !(fast >> l & 1u)) continue;
                const float* b = blended[l];
                if (rare >> j & 1) {
                    const Vec3f x =
                        irradiance_rgb(mode.decode, TVectorf{{b[0], b[1], b[2]}, b[3], b[4], b[5]}, b[6], Vec3f{nx[l], ny[l], nz[l]});
                    rgb[3 * l] = x.x, rgb[3 * l + 1] = x.y, rgb[3 * l + 2] = x.z;
                } else
                    for (int k = 0; k < 3; ++k)
                        rgb[3 * l + k] = out[k][j];
            }
        }
    } else {
        for (int l = 0; l < lanes; ++l) {
            if (!(fast >> l & 1u)) continue;
            const float* b = blended[l];
            finish_blend(TVectorf{{b[0], b[1], b[2]}, b[3], b[4], b[5]}, b[6], SHL1RGB<float>{}, 1.0f, 0.0f, Vec3f{nx[l], ny[l], nz[l]},
                         mode.decode, false, false, rgb + 3 * l);
        }
    }
    return fast;
}
