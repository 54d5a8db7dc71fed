// tprobe: the in-memory scene: one world-space triangle soup with per-triangle materials,
// analytic lights, an environment, and the probe and bake settings read from the scene file.
// Units: lengths in scene units, radiance in W m^-2 sr^-1, irradiance in W m^-2, intensity in W sr^-1.
// Up is +y (for the procedural sky and lat-long maps).
#pragma once

#include "core/vec3.hpp"
#include "image.hpp"
#include "probe_volume.hpp" // kMaxLightGroups

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace tprobe {

struct Material {
    std::string name;
    Vec3f albedo{0.8f, 0.8f, 0.8f}; // multiplied by the texture where there is one
    int albedo_texture = -1;        // index into Scene::textures
    Vec3f emission{0, 0, 0};        // radiance emitted from the front face
    bool two_sided = false;         // one-sided surfaces are black from behind
    std::string group;              // light group of its emission (empty: "default"); Scene::light_groups
    std::uint8_t group_index = 0;   // into Scene::light_groups (assign_light_groups)
    // The glTF metallic-roughness model's specular lobe (GGX with Smith masking, core/ggx.hpp),
    // present when `specular` is set; without it the surface is Lambertian with `albedo`. With it
    // the BRDF is, with h the half vector and F Schlick's Fresnel of F0 = mix(f0, albedo, metallic):
    //     f = (1 - metallic) (1 - F_d(wo.h)) albedo / pi + F(wo.h) D G2 / (4 |n.wo| |n.wi|),
    // F_d the dielectric's own Fresnel (F0 = f0): reciprocal, as glTF's fresnel_mix.
    bool specular = false;
    float roughness = 1.0f;        // perceptual, in [0, 1]: alpha = roughness^2
    float metallic = 0.0f;         // in [0, 1]
    Vec3f f0{0.04f, 0.04f, 0.04f}; // the dielectric's reflectance at normal incidence (IOR 1.5)
};

enum class LightType { directional, point, spot };

struct Light {
    LightType type = LightType::point;
    Vec3f color{1, 1, 1};                     // directional: irradiance at normal incidence; point/spot: intensity
    Vec3f position{0, 0, 0};                  // point, spot
    Vec3f direction{0, -1, 0};                // directional, spot: the direction the light travels (unit)
    float cos_radius = 1.0f;                  // directional: cos of the sun disc's angular radius (1 = delta)
    float cos_inner = 1.0f, cos_outer = 0.0f; // spot cone (smoothstep falloff between them)
    std::string group;                        // light group (empty: "sun" for directional lights, else "default")
    std::uint8_t group_index = 0;             // into Scene::light_groups (assign_light_groups)
};

struct SkyParams {
    Vec3f zenith{0.2f, 0.35f, 0.7f}, horizon{0.7f, 0.8f, 0.9f}, ground{0.15f, 0.14f, 0.12f};
};

struct Environment {
    enum class Kind { none, constant, map, sky } kind = Kind::none;
    Vec3f radiance{0, 0, 0};    // constant
    std::shared_ptr<Image> map; // lat-long, u = 0.5 + atan2(x, -z)/2pi, v = acos(y)/pi
    float scale = 1.0f;
    float rotation = 0.0f; // radians about +y
    SkyParams sky;
    std::string group;            // light group (empty: "environment")
    std::uint8_t group_index = 0; // into Scene::light_groups (assign_light_groups)
};

struct ProbeSettings {
    bool auto_bounds = true;
    Vec3d bounds_min{0, 0, 0}, bounds_max{0, 0, 0};
    double spacing = 0;  // 0: automatic (scene diagonal / 16)
    double band = 1.0;   // level 0: probes within band * spacing of a surface
    int levels = 0;      // 0: "auto" (probe_grid.hpp); 1: level 0 alone
    int level_ratio = 3; // spacing ratio between levels: 2, 3 or 4
    // Lighting-driven refinement: a coarse cell whose 8 valid corners' luma Y spreads by more than
    // this share of its largest ((max - min) / max) gets the next finer level inside it, after
    // tracing (probe_grid.hpp, refinement_probes). 0: off.
    double refine = 0.3;
    double backface_threshold = 0.25; // fraction of back-face hits that makes a probe invalid
    double max_offset = 0.45;         // virtual offset limit, in spacings
    double min_clearance = 0.1;       // probes nearer a surface than this (spacings) are pushed away
};

struct BakeSettings {
    std::uint32_t rays = 256;
    std::uint32_t bounces = 4;
    std::uint64_t seed = 1;
    double guiding = 0; // BakeOptions::guiding (docs/tvector.md §9: off by default, by measurement)
};

struct Camera {
    Vec3d from{0, 0, 1}, at{0, 0, 0}, up{0, 1, 0};
    double fov_deg = 45; // vertical field of view
};

struct Scene {
    std::string path; // the scene file, for messages
    std::vector<std::pair<std::string, Camera>> cameras;
    std::vector<Vec3f> positions;
    std::vector<float> uvs;               // 2 per vertex (0 where the mesh has none)
    std::vector<std::uint32_t> indices;   // 3 per triangle
    std::size_t degenerate_triangles = 0; // zero-area triangles dropped while loading (reported)
    std::vector<std::uint32_t> tri_material;
    // Parts: one per scene object, OBJ shape or glTF primitive (probe placement asks of each
    // two-sided part whether it bounds solids). Empty when a scene was built without parts.
    std::vector<std::uint32_t> tri_part;
    std::uint32_t part_count = 0;
    std::vector<Material> materials;
    std::vector<Image> textures;
    std::vector<Light> lights;
    Environment env;
    // The light groups, in order of first appearance (lights, emissive materials, the environment):
    // each emitter's light can be told apart from the others' (a bake's layers). Empty for a scene
    // built in code: every emitter is then group 0.
    std::vector<std::string> light_groups;
    ProbeSettings probes;
    BakeSettings bake;
    std::uint64_t hash = 0;         // FNV-1a over the scene file and every file it references, then each glossy material's lobe
    std::vector<std::string> files; // every file the scene file pulled in (meshes, textures, maps)

    std::size_t triangle_count() const { return indices.size() / 3; }

    void bounds(Vec3d& lo, Vec3d& hi) const;
    // The probe bounds: probes.bounds, or the scene's bounds when they are "auto".
    void probe_bounds(Vec3d& lo, Vec3d& hi) const;
};

// Names every emitter's group (the defaults: "sun" for directional lights, "environment" for a
// non-black environment, "default" for the other lights and emissive materials) and sets the
// group indices and Scene::light_groups. Throws tprobe::Error past kMaxLightGroups groups.
void assign_light_groups(Scene& scene);
// Every emitter's power times its group's weight (one finite weight >= 0 per Scene::light_groups
// entry, e.g. parse_layer_weights'): lights' colour, emissive materials' emission, the
// environment's scale. The scene a bake relit with those weights (layers.hpp) stands for, for
// references and fresh bakes. Throws tprobe::Error when the weights do not match the groups.
void scale_light_groups(Scene& scene, const std::vector<double>& weights);

// Parses and validates a JSON scene file (docs/scene-format.md). Throws tprobe::Error naming the
// file and the key path (e.g. "objects[2].transform.scale") on any problem.
Scene load_scene(const std::string& path);
Scene parse_scene(const std::string& json_text, const std::string& path_for_messages, const std::string& base_dir);

} // namespace tprobe
