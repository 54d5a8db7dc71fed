/* See capi_check.h. */
#include "capi_check.h"

#include <tprobe/runtime/tprobe_rt.h>

#include <stdlib.h>
#include <string.h>

capi_result capi_sample_bytes(const void* bytes, size_t size, const float* p, const float* n, size_t count, int decode, int visibility,
                              float* rgb_one, int* answered_one, float* rgb_many) {
    capi_result r;
    tprobe_rt_volume* vol = NULL;
    tprobe_rt_options o;
    size_t i;
    memset(&r, 0, sizeof r);
    r.status = (int)tprobe_rt_load_memory(bytes, size, &vol);
    if (r.status != TPROBE_RT_OK) return r;
    r.kind = (int)tprobe_rt_volume_kind(vol);
    r.probe_count = tprobe_rt_probe_count(vol);
    r.levels = tprobe_rt_levels(vol);
    tprobe_rt_default_options(&o);
    o.decode = decode;
    o.visibility = visibility;
    for (i = 0; i < count; ++i)
        answered_one[i] = tprobe_rt_sample(vol, p + 3 * i, n + 3 * i, &o, rgb_one + 3 * i);
    r.answered_many = tprobe_rt_sample_many(vol, p, n, count, &o, rgb_many);
    tprobe_rt_free(vol);
    return r;
}

int capi_sample_layered(const void* bytes, size_t size, const float* p, const float* n, size_t count, const float* weights,
                        int weight_count, int* layer_count, char* first_name, size_t name_size, float* rgb, int* answered, float* rgb_many) {
    tprobe_rt_volume* vol = NULL;
    tprobe_rt_options o;
    size_t i;
    const int status = (int)tprobe_rt_load_memory(bytes, size, &vol);
    if (status != TPROBE_RT_OK) return status;
    *layer_count = tprobe_rt_layer_count(vol);
    if (name_size > 0) {
        strncpy(first_name, tprobe_rt_layer_name(vol, 0), name_size - 1);
        first_name[name_size - 1] = 0;
    }
    tprobe_rt_default_options(&o);
    for (i = 0; i < count; ++i)
        answered[i] = tprobe_rt_sample_layered(vol, p + 3 * i, n + 3 * i, &o, weights, weight_count, rgb + 3 * i);
    tprobe_rt_sample_many_layered(vol, p, n, count, &o, weights, weight_count, rgb_many);
    tprobe_rt_free(vol);
    return status;
}

#define CHECK_C(cond)                                                                                                                      \
    do {                                                                                                                                   \
        if (!(cond)) {                                                                                                                     \
            if (!failed) *first_failure = #cond;                                                                                           \
            ++failed;                                                                                                                      \
        }                                                                                                                                  \
    } while (0)

int capi_check_bad_input(const char* missing_path, const void* good, size_t good_size, const float* pts, const float* nrm, size_t count,
                         const char** first_failure) {
    int failed = 0, s, differs = 0, same = 1;
    size_t i;
    tprobe_rt_volume* vol = (tprobe_rt_volume*)&failed; /* not NULL: a failed load must set it to NULL */
    unsigned char* bad;
    tprobe_rt_options old;
    float rgb[3] = {1, 1, 1};
    const float p[3] = {0, 0, 0}, n[3] = {0, 1, 0}, zero[3] = {0, 0, 0};
    *first_failure = "";

    CHECK_C(tprobe_rt_abi_version() == TPROBE_RT_ABI_VERSION);
    for (s = 0; s < TPROBE_RT_STATUS_COUNT; ++s)
        CHECK_C(strcmp(tprobe_rt_status_text((tprobe_rt_status)s), "unknown status") != 0);
    CHECK_C(strcmp(tprobe_rt_status_text(TPROBE_RT_STATUS_COUNT), "unknown status") == 0);

    CHECK_C(tprobe_rt_load(missing_path, &vol) == TPROBE_RT_CANNOT_READ && vol == NULL);
    CHECK_C(tprobe_rt_load(NULL, &vol) == TPROBE_RT_INVALID_ARGUMENT && vol == NULL);
    CHECK_C(tprobe_rt_load(missing_path, NULL) == TPROBE_RT_INVALID_ARGUMENT);
    CHECK_C(tprobe_rt_load_memory(NULL, 10, &vol) == TPROBE_RT_INVALID_ARGUMENT && vol == NULL);
    CHECK_C(tprobe_rt_load_memory(good, 0, &vol) == TPROBE_RT_TOO_SMALL && vol == NULL);
    CHECK_C(tprobe_rt_load_memory("not a volume at all, but long enough for a header: 0123456789012345678901234567890123456789",
                                  90, &vol) == TPROBE_RT_BAD_MAGIC);
    CHECK_C(tprobe_rt_load_memory(good, good_size / 2, &vol) == TPROBE_RT_TRUNCATED && vol == NULL);
    bad = (unsigned char*)malloc(good_size);
    if (bad) {
        memcpy(bad, good, good_size);
        bad[good_size - 7] ^= 0x5a; /* a flipped byte in the checksummed body */
        CHECK_C(tprobe_rt_load_memory(bad, good_size, &vol) == TPROBE_RT_CHECKSUM && vol == NULL);
        free(bad);
    }

    /* NULL handles and pointers answer 0 and black, never crash. */
    tprobe_rt_free(NULL);
    CHECK_C(tprobe_rt_sample(NULL, p, n, NULL, rgb) == 0 && rgb[0] == 0 && rgb[1] == 0 && rgb[2] == 0);
    CHECK_C(tprobe_rt_probe_count(NULL) == 0 && tprobe_rt_levels(NULL) == 0 && tprobe_rt_level_spacing(NULL, 0) == 0.0f);

    CHECK_C(tprobe_rt_load_memory(good, good_size, &vol) == TPROBE_RT_OK && vol != NULL);
    if (vol) {
        CHECK_C(tprobe_rt_sample(vol, NULL, n, NULL, rgb) == 0);
        CHECK_C(tprobe_rt_sample(vol, p, zero, NULL, rgb) == 0); /* a zero normal has no side to light */
        CHECK_C(tprobe_rt_level_spacing(vol, -1) == 0.0f && tprobe_rt_level_spacing(vol, tprobe_rt_levels(vol)) == 0.0f);
        CHECK_C(tprobe_rt_level_spacing(vol, 0) > 0.0f);
        /* A caller built against a header whose struct ended before `visibility` keeps its default,
         * where the whole struct with visibility off answers otherwise somewhere. */
        tprobe_rt_default_options(&old);
        old.visibility = 0;
        for (i = 0; i < count; ++i) {
            float a[3], b[3], c[3];
            int ra, rb;
            tprobe_rt_sample(vol, pts + 3 * i, nrm + 3 * i, &old, c);
            old.size = (uint32_t)offsetof(tprobe_rt_options, visibility);
            ra = tprobe_rt_sample(vol, pts + 3 * i, nrm + 3 * i, &old, a);
            old.size = (uint32_t)sizeof old;
            rb = tprobe_rt_sample(vol, pts + 3 * i, nrm + 3 * i, NULL, b);
            same = same && ra == rb && memcmp(a, b, sizeof a) == 0;
            differs += memcmp(b, c, sizeof b) != 0;
        }
        CHECK_C(same);
        CHECK_C(differs > 0);
        tprobe_rt_free(vol);
    }
    return failed;
}
