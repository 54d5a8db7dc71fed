/* tprobe runtime, C API: sample a baked probe volume (.nvdb) or brick atlas (.tpatlas) from C,
 * or from any language that binds C (C# P/Invoke, Rust FFI, Python ctypes). A thin layer over the
 * C++ runtime header (runtime.hpp, runtime_atlas.hpp): the same validation and the same bits.
 * Link libtprobe_rt (shared, built with the runtime package component; it needs nothing but the
 * C++ standard library at run time).
 *
 *     tprobe_rt_volume* vol = NULL;
 *     tprobe_rt_status s = tprobe_rt_load("scene.nvdb", &vol);
 *     if (s != TPROBE_RT_OK) fail(tprobe_rt_status_text(s));
 *     float rgb[3];
 *     tprobe_rt_sample(vol, position, normal, NULL, rgb);   // W m^-2; NULL: default options
 *     tprobe_rt_free(vol);
 *
 * Contracts
 * - Loading reads the whole file, checks every byte as the C++ runtime does (header, version,
 *   checksum, tree or sections) and keeps its own copy: a bad file gives a status, never
 *   undefined behaviour, and the caller's buffer may go after tprobe_rt_load_memory returns.
 * - Sampling is thread-safe on one volume and allocation-free. A point without valid probes
 *   around it, a non-finite point or a zero or non-finite normal answer 0 and black.
 * - Every enum has a count; values never change meaning. tprobe_rt_options carries its own size,
 *   so a caller built against an older header keeps working with a newer library.
 * - ABI: TPROBE_RT_ABI_VERSION; tprobe_rt_abi_version() is the library's. */
#ifndef TPROBE_RT_H
#define TPROBE_RT_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define TPROBE_RT_ABI_VERSION 1

#if defined(_WIN32) && defined(TPROBE_RT_BUILD)
#define TPROBE_RT_API __declspec(dllexport)
#elif defined(_WIN32)
#define TPROBE_RT_API __declspec(dllimport)
#elif defined(__GNUC__)
#define TPROBE_RT_API __attribute__((visibility("default")))
#else
#define TPROBE_RT_API
#endif

typedef enum tprobe_rt_status {
    TPROBE_RT_OK = 0,
    TPROBE_RT_CANNOT_READ = 1,      /* the path is not a regular file or could not be read in full */
    TPROBE_RT_OUT_OF_MEMORY = 2,    /* no memory for the copy of the file */
    TPROBE_RT_INVALID_ARGUMENT = 3, /* a NULL pointer where one is required */
    TPROBE_RT_TOO_SMALL = 4,        /* shorter than a header */
    TPROBE_RT_BAD_MAGIC = 5,        /* neither a tprobe .nvdb volume nor a brick atlas */
    TPROBE_RT_NEWER_VERSION = 6,    /* written by a newer tprobe */
    TPROBE_RT_OLDER_VERSION = 7,    /* an older layout this runtime cannot read: export it again */
    TPROBE_RT_BAD_HEADER = 8,       /* inconsistent sizes, counts or offsets */
    TPROBE_RT_TRUNCATED = 9,        /* the header promises more bytes than there are */
    TPROBE_RT_CHECKSUM = 10,        /* the bytes were altered */
    TPROBE_RT_BAD_GRID = 11,        /* .nvdb: not the NanoVDB grid the format expects */
    TPROBE_RT_BAD_TREE = 12,        /* .nvdb: a node offset outside the grid */
    TPROBE_RT_BAD_PAYLOAD = 13,     /* .nvdb: the probe payload is missing or inconsistent */
    TPROBE_RT_BAD_SECTION = 14,     /* atlas: a section outside the file or of the wrong size */
    TPROBE_RT_BAD_CONTENT = 15,     /* atlas: an indirection entry or visibility index out of range */
    TPROBE_RT_STATUS_COUNT = 16
} tprobe_rt_status;

/* The decodes (core/tvector.hpp's Decode, docs/representations.md); -1: the volume's own. */
typedef enum tprobe_rt_decode {
    TPROBE_RT_DECODE_AHD = 0,
    TPROBE_RT_DECODE_LITERAL = 1,
    TPROBE_RT_DECODE_LINEAR = 2,
    TPROBE_RT_DECODE_GEOMERICS = 3,
    TPROBE_RT_DECODE_BLEND = 4,
    TPROBE_RT_DECODE_HALLUCINATED = 5,
    TPROBE_RT_DECODE_TZ = 6,
    TPROBE_RT_DECODE_TL2 = 7,
    TPROBE_RT_DECODE_SH2 = 8,
    TPROBE_RT_DECODE_COUNT = 9
} tprobe_rt_decode;

typedef enum tprobe_rt_kind { TPROBE_RT_KIND_NVDB = 0, TPROBE_RT_KIND_ATLAS = 1, TPROBE_RT_KIND_COUNT = 2 } tprobe_rt_kind;

/* The lookup's options (runtime_common.hpp's SampleOptions). Fill with tprobe_rt_default_options. */
typedef struct tprobe_rt_options {
    uint32_t size;           /* sizeof(tprobe_rt_options) as the caller was built; set by the defaults */
    int32_t decode;          /* -1 (default): the volume's convention; else a tprobe_rt_decode */
    int32_t use_sh1;         /* non-zero: evaluate SH L1 where the file stores it */
    float normal_bias;       /* move the point this many spacings along the normal (0.25) */
    int32_t backface_weight; /* non-zero (default): weight probes behind the surface down */
    float backface_floor;    /* 0.2 */
    int32_t visibility;      /* non-zero (default): probes that cannot see the point do not answer */
    float visibility_start;  /* 0.02 spacings behind a probe's surface */
    float visibility_end;    /* 0.06 */
} tprobe_rt_options;

typedef struct tprobe_rt_volume tprobe_rt_volume;

TPROBE_RT_API uint32_t tprobe_rt_abi_version(void);
TPROBE_RT_API const char* tprobe_rt_status_text(tprobe_rt_status status); /* never NULL */
TPROBE_RT_API void tprobe_rt_default_options(tprobe_rt_options* options);

/* Loads a .nvdb volume or a brick atlas (told apart by their magic). On success *out is a new
 * volume; on failure *out is NULL. */
TPROBE_RT_API tprobe_rt_status tprobe_rt_load(const char* path, tprobe_rt_volume** out);
TPROBE_RT_API tprobe_rt_status tprobe_rt_load_memory(const void* data, size_t size, tprobe_rt_volume** out);
TPROBE_RT_API void tprobe_rt_free(tprobe_rt_volume* volume); /* NULL is allowed */

TPROBE_RT_API tprobe_rt_kind tprobe_rt_volume_kind(const tprobe_rt_volume* volume);
TPROBE_RT_API uint32_t tprobe_rt_probe_count(const tprobe_rt_volume* volume);
TPROBE_RT_API int32_t tprobe_rt_levels(const tprobe_rt_volume* volume);
TPROBE_RT_API float tprobe_rt_level_spacing(const tprobe_rt_volume* volume, int32_t level); /* 0 outside 0..levels-1 */
/* The light-group layers of a .nvdb or an atlas (0 for a file without), and layer g's name ("" outside
 * 0..count-1; never NULL; valid while the volume is). */
TPROBE_RT_API int32_t tprobe_rt_layer_count(const tprobe_rt_volume* volume);
TPROBE_RT_API const char* tprobe_rt_layer_name(const tprobe_rt_volume* volume, int32_t layer);

/* RGB irradiance (W m^-2) at position p for surface normal n. Returns 1 when probes answered, else
 * 0 with rgb black. options NULL: the defaults. */
TPROBE_RT_API int tprobe_rt_sample(const tprobe_rt_volume* volume, const float p[3], const float n[3], const tprobe_rt_options* options,
                                   float rgb[3]);
/* tprobe_rt_sample for count points (xyz triples in, rgb triples out), the same bits, faster for
 * points in order (a camera's pixels). Returns how many answered. */
TPROBE_RT_API size_t tprobe_rt_sample_many(const tprobe_rt_volume* volume, const float* positions, const float* normals, size_t count,
                                           const tprobe_rt_options* options, float* rgb);
/* tprobe_rt_sample and tprobe_rt_sample_many with light-group weights, for a .nvdb or an atlas
 * exported with layers: layer g's light counts weights[g] times, blended before the decode.
 * weight_count 0: the stored lighting (as tprobe_rt_sample); otherwise it must equal
 * tprobe_rt_layer_count and each weight be finite, or the lookups answer 0 and black. */
TPROBE_RT_API int tprobe_rt_sample_layered(const tprobe_rt_volume* volume, const float p[3], const float n[3],
                                           const tprobe_rt_options* options, const float* weights, int32_t weight_count, float rgb[3]);
TPROBE_RT_API size_t tprobe_rt_sample_many_layered(const tprobe_rt_volume* volume, const float* positions, const float* normals,
                                                   size_t count, const tprobe_rt_options* options, const float* weights,
                                                   int32_t weight_count, float* rgb);
/* The GGX lobe's outgoing radiance (W m^-2 sr^-1) towards `view` (from the point to the eye; need
 * not be unit) with perceptual roughness and F0 per channel (both clamped to [0, 1]), from the
 * probes blended as tprobe_rt_sample blends them (rt::Volume::sample_specular, docs/specular.md).
 * method: -1 the most accurate the file stores, else a TPROBE_RT_SPECULAR_* value (a method whose
 * part the file lacks reconstructs as TPROBE_RT_SPECULAR_HALLUCINATED). 0 and black where
 * tprobe_rt_sample has no answer and for a zero or non-finite view, roughness or F0. */
typedef enum tprobe_rt_specular_method {
    TPROBE_RT_SPECULAR_TVECTOR = 0,        /* the T-vector document's rule */
    TPROBE_RT_SPECULAR_TVECTOR_LINEAR = 1, /* the T-vector as luma SH L1, convolved */
    TPROBE_RT_SPECULAR_HALLUCINATED = 2,   /* the same with ZH3's predicted zonal term */
    TPROBE_RT_SPECULAR_TZ = 3,             /* the same with the stored zonal scalar */
    TPROBE_RT_SPECULAR_TL2 = 4,            /* tl2's SH L2, convolved */
    TPROBE_RT_SPECULAR_SH1_DOMINANT = 5,   /* SH L1 by its dominant direction */
    TPROBE_RT_SPECULAR_SH1_LINEAR = 6,     /* SH L1, convolved */
    TPROBE_RT_SPECULAR_SH2 = 7,            /* SH L2 (the sh2 scalars), convolved */
    TPROBE_RT_SPECULAR_TZ_SPLIT = 8,       /* tz and the document's rule, blended by the zonal scalar */
    TPROBE_RT_SPECULAR_COUNT = 9
} tprobe_rt_specular_method;
TPROBE_RT_API int tprobe_rt_sample_specular(const tprobe_rt_volume* volume, const float p[3], const float n[3], const float view[3],
                                            float roughness, const float f0[3], int32_t method, const tprobe_rt_options* options,
                                            float rgb[3]);

#ifdef __cplusplus
}
#endif

#endif /* TPROBE_RT_H */
