// tprobe: ray queries against the scene through Embree 3 (one device, one committed scene).
#pragma once

#include "tprobe/core/vec3.hpp"
#include "tprobe/scene.hpp"

#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

namespace tprobe {

struct Hit {
    bool hit = false;
    float t = 0;
    std::uint32_t prim = 0;
    float u = 0, v = 0; // barycentrics of vertices 1 and 2
    Vec3f ng{};         // unit geometric normal, counter-clockwise front face
    bool front = false; // the ray arrived on the front side (dot(d, ng) < 0)
};

class Tracer {
  public:
    explicit Tracer(const Scene& scene);
    ~Tracer();
    Tracer(const Tracer&) = delete;
    Tracer& operator=(const Tracer&) = delete;

    Hit intersect(const Vec3f& o, const Vec3f& d, float tnear = 0.0f, float tfar = std::numeric_limits<float>::infinity()) const;
    bool occluded(const Vec3f& o, const Vec3f& d, float tnear = 0.0f, float tfar = std::numeric_limits<float>::infinity()) const;

    // Many queries at once (Embree's ray streams, rtcIntersect1M / rtcOccluded1M): Embree packs
    // them into SIMD packets, which shares node fetches between rays from nearby origins and keeps
    // several traversals' misses in flight. Each result is bit-identical to the one-ray call's.
    struct Query {
        Vec3f o, d;
        float tnear, tfar;
    };
    // Embree's incoherent stream mode: its coherent mode (octant sorting, frustum packets)
    // measured no faster on probe rays, which share an origin but not a direction.
    void intersect_many(const Query* queries, std::size_t n, Hit* hits) const;
    void occluded_many(const Query* queries, std::size_t n, std::uint8_t* occluded) const;

    // Prefetches what shading a hit on triangle prim reads, in two steps for a batch of hits: its
    // vertex indices, material index and size, then (once the indices have arrived) its vertices
    // and texture coordinates.
    void prefetch_triangle(std::uint32_t prim) const;
    void prefetch_vertices(std::uint32_t prim) const;

    // The hit point from barycentrics (more accurate than o + t d far from the origin).
    Vec3f hit_point(const Hit& h) const;
    // A ray origin just off the surface on side n (unit, +-ng). The offset scales with the point's
    // magnitude and the triangle's size, never a fixed epsilon, so it is right for a 1e-3-unit
    // scene and for one 1e5 units from the origin alike.
    Vec3f spawn(const Vec3f& p, const Vec3f& n, std::uint32_t prim) const;
    float offset_for(const Vec3f& p, std::uint32_t prim) const;
    const Vec3f& normal(std::uint32_t prim) const { return normals_[prim]; } // unit, counter-clockwise front
    // The origin for rays leaving p into the hemisphere of n (unit) when p may lie on a surface (a
    // user's lookup point on a floor): if a surface is within the rounding distance of p along +-n,
    // (|p| + the longest edge) * 2^-20, the origin is moved to offset_for() beyond it on side n;
    // otherwise p itself. A point on a surface then gets its irradiance instead of its own shadow.
    Vec3f surface_origin(const Vec3f& p, const Vec3f& n) const;

    // Benchmark support: while a log is set on a thread, that thread's queries are appended to it,
    // in bursts of `burst` consecutive queries out of every `stride` bursts (so a replay keeps the
    // locality of consecutive rays). nullptr stops recording.
    struct RayRecord {
        Vec3f o, d;
        float tnear, tfar;
        bool occlusion;
    };
    static void set_thread_ray_log(std::vector<RayRecord>* log, std::uint64_t burst = 4096, std::uint64_t stride = 1);

    const Scene& scene() const { return scene_; }
    // Rays (intersect + occluded) issued by the calling thread since it started; for Mrays/s.
    static std::uint64_t thread_ray_count();
    void* embree_scene() const { return rtc_scene_; } // for the raw-Embree benchmark

  private:
    const Scene& scene_;
    void* device_ = nullptr;
    void* rtc_scene_ = nullptr;
    std::vector<Vec3f> normals_; // per triangle, unit
    std::vector<float> edge_;    // per triangle, longest edge
    float max_edge_ = 0;
};

// Inside closed or one-sided geometry: some axis ray from p meets a back face first (how tests and
// benchmarks keep random points out of solids).
inline bool inside_geometry(const Tracer& tracer, const Vec3f& p) {
    for (int a = 0; a < 6; ++a) {
        Vec3f d{};
        d[a / 2] = a % 2 ? -1.0f : 1.0f;
        const Hit h = tracer.intersect(p, d);
        if (h.hit && dot(h.ng, d) > 0) return true;
    }
    return false;
}

} // namespace tprobe
