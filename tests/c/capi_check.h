/* The C side of the C API's test (tests/test_capi.cpp): C code calling tprobe_rt.h, compiled as
 * C99 with warnings as errors, so the header is proven to be C and the calls to work from C. */
#ifndef TPROBE_CAPI_CHECK_H
#define TPROBE_CAPI_CHECK_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* What capi_sample_bytes found. */
typedef struct capi_result {
    int status;           /* tprobe_rt_load_memory's */
    int kind;             /* tprobe_rt_volume_kind */
    unsigned probe_count; /* tprobe_rt_probe_count */
    int levels;           /* tprobe_rt_levels */
    size_t answered_many; /* tprobe_rt_sample_many's return */
} capi_result;

/* Loads the bytes through the C API and samples count points (p, n: xyz triples) one at a time
 * into rgb_one (answered_one[i]: tprobe_rt_sample's return) and in one call into rgb_many, with
 * the default options but decode (-1: the volume's) and visibility (0 off, 1 on). */
capi_result capi_sample_bytes(const void* bytes, size_t size, const float* p, const float* n, size_t count, int decode, int visibility,
                              float* rgb_one, int* answered_one, float* rgb_many);

/* The C API's answers to bad calls and bad files, and to an options struct from an older, shorter
 * header, checked from C on the good bytes of a volume and count points inside it: returns the
 * number of checks that failed (0: all held) and names the first in *first_failure. */
int capi_check_bad_input(const char* missing_path, const void* good, size_t good_size, const float* p, const float* n, size_t count,
                         const char** first_failure);

/* The light-group layers of a .nvdb through the C API: *layer_count and the first layer's name
 * (copied into first_name, name_size bytes), then count lookups one at a time with weight_count
 * weights (rgb, answered[i]), and in one call (rgb_many). Returns tprobe_rt_load_memory's status. */
int capi_sample_layered(const void* bytes, size_t size, const float* p, const float* n, size_t count, const float* weights,
                        int weight_count, int* layer_count, char* first_name, size_t name_size, float* rgb, int* answered, float* rgb_many);

#ifdef __cplusplus
}
#endif

#endif
