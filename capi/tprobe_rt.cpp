// tprobe runtime's C API (include/tprobe/runtime/tprobe_rt.h): a handle that owns a 32-byte
// aligned copy of the file and either an rt::Volume or an rt::Atlas over it. Every call is the
// C++ runtime's own, so the answers are its bits. No exception leaves this file.
#include <tprobe/runtime/runtime.hpp>
#include <tprobe/runtime/runtime_atlas.hpp>
#include <tprobe/runtime/runtime_file.hpp>
#include <tprobe/runtime/tprobe_rt.h>

#include <cstddef>
#include <cstring>
#include <new>

using namespace tprobe;

static_assert(int(TPROBE_RT_DECODE_COUNT) == kDecodeCount, "the C decodes are tprobe::Decode");
static_assert(int(TPROBE_RT_DECODE_SH2) == int(Decode::sh2) && int(TPROBE_RT_DECODE_TL2) == int(Decode::tl2) &&
                  int(TPROBE_RT_DECODE_TZ) == int(Decode::tz) && int(TPROBE_RT_DECODE_AHD) == int(Decode::ahd),
              "the C decodes are tprobe::Decode");
static_assert(rt::kStatusCount == 11 && rt::kAtlasStatusCount == 10, "every runtime status has a C status (below)");

struct tprobe_rt_volume {
    rt::AlignedBytes bytes;
    tprobe_rt_kind kind = TPROBE_RT_KIND_NVDB;
    rt::Volume volume;
    rt::Atlas atlas;
};

namespace {

tprobe_rt_status from_status(rt::Status s) {
    switch (s) {
    case rt::Status::ok: return TPROBE_RT_OK;
    case rt::Status::too_small: return TPROBE_RT_TOO_SMALL;
    case rt::Status::bad_magic: return TPROBE_RT_BAD_MAGIC;
    case rt::Status::newer_version: return TPROBE_RT_NEWER_VERSION;
    case rt::Status::bad_header: return TPROBE_RT_BAD_HEADER;
    case rt::Status::truncated: return TPROBE_RT_TRUNCATED;
    case rt::Status::checksum: return TPROBE_RT_CHECKSUM;
    case rt::Status::bad_grid: return TPROBE_RT_BAD_GRID;
    case rt::Status::bad_tree: return TPROBE_RT_BAD_TREE;
    case rt::Status::bad_payload: return TPROBE_RT_BAD_PAYLOAD;
    case rt::Status::older_version: return TPROBE_RT_OLDER_VERSION;
    }
    return TPROBE_RT_BAD_HEADER;
}

tprobe_rt_status from_status(rt::AtlasStatus s) {
    switch (s) {
    case rt::AtlasStatus::ok: return TPROBE_RT_OK;
    case rt::AtlasStatus::too_small: return TPROBE_RT_TOO_SMALL;
    case rt::AtlasStatus::bad_magic: return TPROBE_RT_BAD_MAGIC;
    case rt::AtlasStatus::newer_version: return TPROBE_RT_NEWER_VERSION;
    case rt::AtlasStatus::older_version: return TPROBE_RT_OLDER_VERSION;
    case rt::AtlasStatus::bad_header: return TPROBE_RT_BAD_HEADER;
    case rt::AtlasStatus::truncated: return TPROBE_RT_TRUNCATED;
    case rt::AtlasStatus::checksum: return TPROBE_RT_CHECKSUM;
    case rt::AtlasStatus::bad_section: return TPROBE_RT_BAD_SECTION;
    case rt::AtlasStatus::bad_content: return TPROBE_RT_BAD_CONTENT;
    }
    return TPROBE_RT_BAD_HEADER;
}

// The bytes are the handle's: told apart by magic, validated by the runtime's own load().
tprobe_rt_status open_bytes(tprobe_rt_volume* v) {
    const bool atlas = v->bytes.size() >= 8 && std::memcmp(v->bytes.data(), "TPROBEAT", 8) == 0;
    v->kind = atlas ? TPROBE_RT_KIND_ATLAS : TPROBE_RT_KIND_NVDB;
    if (atlas) return from_status(v->atlas.load(v->bytes.data(), v->bytes.size()));
    return from_status(v->volume.load(v->bytes.data(), v->bytes.size()));
}

tprobe_rt_status finish_load(tprobe_rt_volume* v, tprobe_rt_volume** out) {
    const tprobe_rt_status s = open_bytes(v);
    if (s != TPROBE_RT_OK) {
        delete v;
        return s;
    }
    *out = v;
    return TPROBE_RT_OK;
}

// The caller's options over the defaults, as far as its struct reaches (an older, shorter struct
// keeps the defaults for the fields it does not have).
rt::SampleOptions to_options(const tprobe_rt_options* in) {
    tprobe_rt_options c;
    tprobe_rt_default_options(&c);
    if (in) {
        const std::size_t n = in->size < sizeof c ? std::size_t(in->size) : sizeof c;
        if (n > sizeof c.size) std::memcpy(reinterpret_cast<unsigned char*>(&c) + sizeof c.size,
                                           reinterpret_cast<const unsigned char*>(in) + sizeof c.size, n - sizeof c.size);
    }
    rt::SampleOptions o;
    o.decode = c.decode >= 0 && c.decode < kDecodeCount ? c.decode : -1;
    o.use_sh1 = c.use_sh1 != 0;
    o.normal_bias = c.normal_bias;
    o.backface_weight = c.backface_weight != 0;
    o.backface_floor = c.backface_floor;
    o.visibility = c.visibility != 0;
    o.visibility_start = c.visibility_start;
    o.visibility_end = c.visibility_end;
    return o;
}

} // namespace

extern "C" {

uint32_t tprobe_rt_abi_version(void) {
    return TPROBE_RT_ABI_VERSION;
}

const char* tprobe_rt_status_text(tprobe_rt_status s) {
    switch (s) {
    case TPROBE_RT_OK: return "ok";
    case TPROBE_RT_CANNOT_READ: return "cannot read the file (not a regular file, or not in full)";
    case TPROBE_RT_OUT_OF_MEMORY: return "out of memory for the volume";
    case TPROBE_RT_INVALID_ARGUMENT: return "a required pointer is NULL";
    case TPROBE_RT_TOO_SMALL: return "file too small for a tprobe volume or atlas header";
    case TPROBE_RT_BAD_MAGIC: return "not a tprobe .nvdb volume or brick atlas (bad magic)";
    case TPROBE_RT_NEWER_VERSION: return "written by a newer tprobe (unsupported format version)";
    case TPROBE_RT_OLDER_VERSION: return "an older layout this runtime cannot read: export it again from its .vdb";
    case TPROBE_RT_BAD_HEADER: return "inconsistent file header";
    case TPROBE_RT_TRUNCATED: return "file is truncated";
    case TPROBE_RT_CHECKSUM: return "checksum mismatch: the file is corrupted";
    case TPROBE_RT_BAD_GRID: return "unexpected NanoVDB grid (magic, version, type or size)";
    case TPROBE_RT_BAD_TREE: return "corrupted NanoVDB tree (node offset out of range)";
    case TPROBE_RT_BAD_PAYLOAD: return "corrupted or missing probe payload";
    case TPROBE_RT_BAD_SECTION: return "atlas section outside the file or of the wrong size";
    case TPROBE_RT_BAD_CONTENT: return "atlas indirection entry or visibility index out of range";
    case TPROBE_RT_STATUS_COUNT: break;
    }
    return "unknown status";
}

void tprobe_rt_default_options(tprobe_rt_options* o) {
    if (!o) return;
    const rt::SampleOptions d;
    o->size = sizeof *o;
    o->decode = -1;
    o->use_sh1 = d.use_sh1 ? 1 : 0;
    o->normal_bias = d.normal_bias;
    o->backface_weight = d.backface_weight ? 1 : 0;
    o->backface_floor = d.backface_floor;
    o->visibility = d.visibility ? 1 : 0;
    o->visibility_start = d.visibility_start;
    o->visibility_end = d.visibility_end;
}

tprobe_rt_status tprobe_rt_load(const char* path, tprobe_rt_volume** out) {
    if (!out) return TPROBE_RT_INVALID_ARGUMENT;
    *out = nullptr;
    if (!path) return TPROBE_RT_INVALID_ARGUMENT;
    tprobe_rt_volume* v = new (std::nothrow) tprobe_rt_volume;
    if (!v) return TPROBE_RT_OUT_OF_MEMORY;
    try {
        if (!rt::read_file(path, v->bytes)) {
            delete v;
            return TPROBE_RT_CANNOT_READ;
        }
    } catch (const std::bad_alloc&) {
        delete v;
        return TPROBE_RT_OUT_OF_MEMORY;
    } catch (...) { // the file system's own errors
        delete v;
        return TPROBE_RT_CANNOT_READ;
    }
    return finish_load(v, out);
}

tprobe_rt_status tprobe_rt_load_memory(const void* data, size_t size, tprobe_rt_volume** out) {
    if (!out) return TPROBE_RT_INVALID_ARGUMENT;
    *out = nullptr;
    if (!data && size) return TPROBE_RT_INVALID_ARGUMENT;
    tprobe_rt_volume* v = new (std::nothrow) tprobe_rt_volume;
    if (!v) return TPROBE_RT_OUT_OF_MEMORY;
    try {
        v->bytes = rt::AlignedBytes(data, size);
    } catch (...) {
        delete v;
        return TPROBE_RT_OUT_OF_MEMORY;
    }
    return finish_load(v, out);
}

void tprobe_rt_free(tprobe_rt_volume* v) {
    delete v;
}

tprobe_rt_kind tprobe_rt_volume_kind(const tprobe_rt_volume* v) {
    return v ? v->kind : TPROBE_RT_KIND_NVDB;
}

uint32_t tprobe_rt_probe_count(const tprobe_rt_volume* v) {
    if (!v) return 0;
    return v->kind == TPROBE_RT_KIND_ATLAS ? v->atlas.probe_count() : v->volume.probe_count();
}

int32_t tprobe_rt_levels(const tprobe_rt_volume* v) {
    if (!v) return 0;
    return v->kind == TPROBE_RT_KIND_ATLAS ? v->atlas.levels() : v->volume.levels();
}

float tprobe_rt_level_spacing(const tprobe_rt_volume* v, int32_t level) {
    if (!v) return 0.0f;
    return v->kind == TPROBE_RT_KIND_ATLAS ? v->atlas.level_spacing(level) : v->volume.level_spacing(level);
}

int32_t tprobe_rt_layer_count(const tprobe_rt_volume* v) {
    if (!v) return 0;
    return v->kind == TPROBE_RT_KIND_ATLAS ? v->atlas.layer_count() : v->volume.layer_count();
}

const char* tprobe_rt_layer_name(const tprobe_rt_volume* v, int32_t layer) {
    if (!v) return "";
    return v->kind == TPROBE_RT_KIND_ATLAS ? v->atlas.layer_name(layer) : v->volume.layer_name(layer);
}

int tprobe_rt_sample(const tprobe_rt_volume* v, const float p[3], const float n[3], const tprobe_rt_options* options, float rgb[3]) {
    if (!rgb) return 0;
    rgb[0] = rgb[1] = rgb[2] = 0.0f;
    if (!v || !p || !n) return 0;
    const rt::SampleOptions o = to_options(options);
    return (v->kind == TPROBE_RT_KIND_ATLAS ? v->atlas.sample(p, n, rgb, o) : v->volume.sample(p, n, rgb, o)) ? 1 : 0;
}

size_t tprobe_rt_sample_many(const tprobe_rt_volume* v, const float* positions, const float* normals, size_t count,
                             const tprobe_rt_options* options, float* rgb) {
    if (!rgb || count == 0) return 0;
    if (!v || !positions || !normals) {
        std::memset(rgb, 0, count * 3 * sizeof(float));
        return 0;
    }
    const rt::SampleOptions o = to_options(options);
    return v->kind == TPROBE_RT_KIND_ATLAS ? v->atlas.sample_many(positions, normals, count, rgb, o)
                                           : v->volume.sample_many(positions, normals, count, rgb, o);
}

static_assert(TPROBE_RT_SPECULAR_COUNT == tprobe::specular::kMethodCount, "tprobe_rt_specular_method is specular::Method");

int tprobe_rt_sample_specular(const tprobe_rt_volume* v, const float p[3], const float n[3], const float view[3], float roughness,
                              const float f0[3], int32_t method, const tprobe_rt_options* options, float rgb[3]) {
    if (!rgb) return 0;
    rgb[0] = rgb[1] = rgb[2] = 0.0f;
    if (!v || !p || !n || !view || !f0 || method < -1 || method >= TPROBE_RT_SPECULAR_COUNT) return 0;
    rt::SampleOptions o = to_options(options);
    o.specular = method;
    return (v->kind == TPROBE_RT_KIND_ATLAS ? v->atlas.sample_specular(p, n, view, roughness, f0, rgb, o)
                                            : v->volume.sample_specular(p, n, view, roughness, f0, rgb, o))
               ? 1
               : 0;
}

int tprobe_rt_sample_layered(const tprobe_rt_volume* v, const float p[3], const float n[3], const tprobe_rt_options* options,
                             const float* weights, int32_t weight_count, float rgb[3]) {
    if (!rgb) return 0;
    rgb[0] = rgb[1] = rgb[2] = 0.0f;
    if (!v || !p || !n) return 0;
    rt::SampleOptions o = to_options(options);
    o.layer_weights = weights;
    o.layer_weight_count = weight_count;
    return (v->kind == TPROBE_RT_KIND_ATLAS ? v->atlas.sample(p, n, rgb, o) : v->volume.sample(p, n, rgb, o)) ? 1 : 0;
}

size_t tprobe_rt_sample_many_layered(const tprobe_rt_volume* v, const float* positions, const float* normals, size_t count,
                                     const tprobe_rt_options* options, const float* weights, int32_t weight_count, float* rgb) {
    if (!rgb || count == 0) return 0;
    if (!v || !positions || !normals) {
        std::memset(rgb, 0, count * 3 * sizeof(float));
        return 0;
    }
    rt::SampleOptions o = to_options(options);
    o.layer_weights = weights;
    o.layer_weight_count = weight_count;
    return v->kind == TPROBE_RT_KIND_ATLAS ? v->atlas.sample_many(positions, normals, count, rgb, o)
                                           : v->volume.sample_many(positions, normals, count, rgb, o);
}

} // extern "C"
