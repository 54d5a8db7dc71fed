#include "trace/tracer.hpp"

#include "tprobe/error.hpp"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace tprobe {

namespace {
void embree_error(void*, RTCError code, const char* str) {
    // Embree reports through this callback; we turn it into our one error model where we can
    // (rtcGetDeviceError after construction) and print here for asynchronous reports.
    std::fprintf(stderr, "tprobe: Embree error %d: %s\n", int(code), str ? str : "");
}
thread_local std::uint64_t tl_rays = 0;
thread_local std::vector<Tracer::RayRecord>* tl_log = nullptr;
thread_local std::uint64_t tl_log_seen = 0, tl_log_burst = 1, tl_log_stride = 1;

inline void log_ray(const Vec3f& o, const Vec3f& d, float tnear, float tfar, bool occlusion) {
    if (!tl_log) return;
    if ((tl_log_seen++ / tl_log_burst) % tl_log_stride == 0) tl_log->push_back({o, d, tnear, tfar, occlusion});
}
} // namespace

std::uint64_t Tracer::thread_ray_count() {
    return tl_rays;
}

void Tracer::set_thread_ray_log(std::vector<RayRecord>* log, std::uint64_t burst, std::uint64_t stride) {
    tl_log = log;
    tl_log_seen = 0;
    tl_log_burst = burst ? burst : 1;
    tl_log_stride = stride ? stride : 1;
}

namespace {
// An Embree handle released when it goes out of scope unless taken: a constructor that throws
// half-way leaves nothing behind.
template <typename Handle, void (*Release)(Handle)> struct Owned {
    Handle h = nullptr;
    explicit Owned(Handle x) : h(x) {}
    Owned(const Owned&) = delete;
    Owned& operator=(const Owned&) = delete;
    ~Owned() {
        if (h) Release(h);
    }
    Handle take() {
        Handle t = h;
        h = nullptr;
        return t;
    }
};
} // namespace

Tracer::Tracer(const Scene& scene) : scene_(scene) {
    Owned<RTCDevice, rtcReleaseDevice> dev(rtcNewDevice("threads=0"));
    if (!dev.h) throw Error("cannot create the Embree device (error " + std::to_string(int(rtcGetDeviceError(nullptr))) + ")");
    rtcSetDeviceErrorFunction(dev.h, embree_error, nullptr);
    Owned<RTCScene, rtcReleaseScene> sc(rtcNewScene(dev.h));
    if (!sc.h) throw Error("cannot create the Embree scene");
    rtcSetSceneFlags(sc.h, RTC_SCENE_FLAG_ROBUST);
    rtcSetSceneBuildQuality(sc.h, RTC_BUILD_QUALITY_HIGH);
    const size_t nt = scene.triangle_count();
    if (nt > 0) {
        Owned<RTCGeometry, rtcReleaseGeometry> geom(rtcNewGeometry(dev.h, RTC_GEOMETRY_TYPE_TRIANGLE));
        if (!geom.h) throw Error("cannot create the Embree triangle geometry");
        auto* vb = static_cast<float*>(
            rtcSetNewGeometryBuffer(geom.h, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), scene.positions.size()));
        auto* ib =
            static_cast<unsigned*>(rtcSetNewGeometryBuffer(geom.h, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), nt));
        if (!vb || !ib) throw Error("Embree could not allocate geometry buffers for " + std::to_string(nt) + " triangles");
        for (size_t i = 0; i < scene.positions.size(); ++i) {
            vb[3 * i] = scene.positions[i].x;
            vb[3 * i + 1] = scene.positions[i].y;
            vb[3 * i + 2] = scene.positions[i].z;
        }
        for (size_t i = 0; i < 3 * nt; ++i)
            ib[i] = scene.indices[i];
        rtcCommitGeometry(geom.h);
        rtcAttachGeometry(sc.h, geom.h); // the scene holds its own reference; ours is released here
    }
    rtcCommitScene(sc.h);
    if (rtcGetDeviceError(dev.h) != RTC_ERROR_NONE) throw Error("Embree failed to build the scene");
    normals_.resize(nt);
    edge_.resize(nt);
    for (size_t t = 0; t < nt; ++t) {
        const Vec3d a(scene.positions[scene.indices[3 * t]]), b(scene.positions[scene.indices[3 * t + 1]]),
            c(scene.positions[scene.indices[3 * t + 2]]);
        normals_[t] = Vec3f(normalize(cross(b - a, c - a)));
        edge_[t] = float(std::fmax(length(b - a), std::fmax(length(c - b), length(a - c))));
        max_edge_ = std::max(max_edge_, edge_[t]);
    }
    rtc_scene_ = sc.take();
    device_ = dev.take();
}

Tracer::~Tracer() {
    if (rtc_scene_) rtcReleaseScene(static_cast<RTCScene>(rtc_scene_));
    if (device_) rtcReleaseDevice(static_cast<RTCDevice>(device_));
}

Hit Tracer::intersect(const Vec3f& o, const Vec3f& d, float tnear, float tfar) const {
    ++tl_rays;
    log_ray(o, d, tnear, tfar, false);
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    RTCRayHit rh;
    rh.ray.org_x = o.x, rh.ray.org_y = o.y, rh.ray.org_z = o.z;
    rh.ray.dir_x = d.x, rh.ray.dir_y = d.y, rh.ray.dir_z = d.z;
    rh.ray.tnear = tnear;
    rh.ray.tfar = tfar;
    rh.ray.mask = ~0u;
    rh.ray.flags = 0;
    rh.ray.time = 0;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(static_cast<RTCScene>(rtc_scene_), &ctx, &rh);
    Hit h;
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return h;
    h.hit = true;
    h.t = rh.ray.tfar;
    h.prim = rh.hit.primID;
    h.u = rh.hit.u;
    h.v = rh.hit.v;
    h.ng = normals_[h.prim];
    h.front = dot(d, h.ng) < 0;
    return h;
}

bool Tracer::occluded(const Vec3f& o, const Vec3f& d, float tnear, float tfar) const {
    ++tl_rays;
    log_ray(o, d, tnear, tfar, true);
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    RTCRay r;
    r.org_x = o.x, r.org_y = o.y, r.org_z = o.z;
    r.dir_x = d.x, r.dir_y = d.y, r.dir_z = d.z;
    r.tnear = tnear;
    r.tfar = tfar;
    r.mask = ~0u;
    r.flags = 0;
    r.time = 0;
    rtcOccluded1(static_cast<RTCScene>(rtc_scene_), &ctx, &r);
    return r.tfar < 0; // Embree sets tfar = -inf on a hit
}

namespace {
// Per-thread ray buffers for the stream calls, kept between calls.
thread_local std::vector<RTCRayHit> tl_rayhits;
thread_local std::vector<RTCRay> tl_rays_only;

inline void fill_ray(RTCRay& r, const Tracer::Query& q) {
    r.org_x = q.o.x, r.org_y = q.o.y, r.org_z = q.o.z;
    r.dir_x = q.d.x, r.dir_y = q.d.y, r.dir_z = q.d.z;
    r.tnear = q.tnear;
    r.tfar = q.tfar;
    r.mask = ~0u;
    r.flags = 0;
    r.time = 0;
}
} // namespace

void Tracer::intersect_many(const Query* queries, std::size_t n, Hit* hits) const {
    if (n == 0) return;
    tl_rays += n;
    std::vector<RTCRayHit>& rh = tl_rayhits;
    if (rh.size() < n) rh.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
        const Query& q = queries[i];
        log_ray(q.o, q.d, q.tnear, q.tfar, false);
        fill_ray(rh[i].ray, q);
        rh[i].hit.geomID = RTC_INVALID_GEOMETRY_ID;
        rh[i].hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    }
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
    rtcIntersect1M(static_cast<RTCScene>(rtc_scene_), &ctx, rh.data(), unsigned(n), sizeof(RTCRayHit));
    for (std::size_t i = 0; i < n; ++i) {
        Hit& h = hits[i];
        h = Hit{};
        if (rh[i].hit.geomID == RTC_INVALID_GEOMETRY_ID) continue;
        h.hit = true;
        h.t = rh[i].ray.tfar;
        h.prim = rh[i].hit.primID;
        h.u = rh[i].hit.u;
        h.v = rh[i].hit.v;
        h.ng = normals_[h.prim];
        h.front = dot(queries[i].d, h.ng) < 0;
    }
}

void Tracer::occluded_many(const Query* queries, std::size_t n, std::uint8_t* occluded) const {
    if (n == 0) return;
    tl_rays += n;
    std::vector<RTCRay>& r = tl_rays_only;
    if (r.size() < n) r.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
        log_ray(queries[i].o, queries[i].d, queries[i].tnear, queries[i].tfar, true);
        fill_ray(r[i], queries[i]);
    }
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
    rtcOccluded1M(static_cast<RTCScene>(rtc_scene_), &ctx, r.data(), unsigned(n), sizeof(RTCRay));
    for (std::size_t i = 0; i < n; ++i)
        occluded[i] = r[i].tfar < 0;
}

namespace {
inline void prefetch_line(const void* p) {
#if defined(__GNUC__) || defined(__clang__)
    __builtin_prefetch(p);
#else
    (void)p;
#endif
}
} // namespace

void Tracer::prefetch_triangle(std::uint32_t prim) const {
    prefetch_line(&scene_.indices[3 * std::size_t(prim)]);
    prefetch_line(&scene_.tri_material[prim]);
    prefetch_line(&edge_[prim]);
}

void Tracer::prefetch_vertices(std::uint32_t prim) const {
    const std::uint32_t* idx = &scene_.indices[3 * std::size_t(prim)];
    for (int k = 0; k < 3; ++k) {
        prefetch_line(&scene_.positions[idx[k]]);
        if (!scene_.uvs.empty()) prefetch_line(&scene_.uvs[2 * std::size_t(idx[k])]);
    }
    prefetch_line(&scene_.materials[scene_.tri_material[prim]]);
}

Vec3f Tracer::hit_point(const Hit& h) const {
    const auto& s = scene_;
    const Vec3f& a = s.positions[s.indices[3 * h.prim]];
    const Vec3f& b = s.positions[s.indices[3 * h.prim + 1]];
    const Vec3f& c = s.positions[s.indices[3 * h.prim + 2]];
    return a * (1.0f - h.u - h.v) + b * h.u + c * h.v;
}

float Tracer::offset_for(const Vec3f& p, std::uint32_t prim) const {
    const float m = std::max(std::fabs(p.x), std::max(std::fabs(p.y), std::fabs(p.z)));
    // 2^-20 relative (8 ulps): above float's 2^-24 rounding of both the coordinates and the
    // barycentric interpolation, far below any feature the probes can resolve.
    return (m + edge_[prim]) * 0x1p-20f;
}

Vec3f Tracer::surface_origin(const Vec3f& p, const Vec3f& n) const {
    if (normals_.empty()) return p;
    const float m = std::max(std::fabs(p.x), std::max(std::fabs(p.y), std::fabs(p.z)));
    const float reach = (m + max_edge_) * 0x1p-20f;
    // A surface just beyond p on side n (p rounded to its far side) is stepped over; one just
    // behind it (p on it, or rounded to this side) only needs the ordinary offset.
    const Hit ahead = intersect(p, n, 0.0f, reach);
    if (ahead.hit) return p + n * (ahead.t + offset_for(p, ahead.prim));
    const Hit behind = intersect(p, -n, 0.0f, reach);
    if (behind.hit) return p + n * offset_for(p, behind.prim);
    return p;
}

Vec3f Tracer::spawn(const Vec3f& p, const Vec3f& n, std::uint32_t prim) const {
    return p + n * offset_for(p, prim);
}

} // namespace tprobe
