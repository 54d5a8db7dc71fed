// tprobe: a loaded scene as binary glTF 2.0 (.glb), for viewers that shade it with a probe volume
// and are compared with `tprobe render` (render_probe_lit) from the same camera.
#pragma once

#include "scene.hpp"

#include <cstdint>
#include <string>

namespace tprobe {

struct GltfExportStats {
    std::uint64_t triangles = 0, primitives = 0, textures = 0, bytes = 0;
};

// Writes `scene` to `path` as one .glb holding exactly the triangles the tracer intersects:
// - one node and one mesh, with one primitive per material that has triangles, in material order
//   and, within one, in scene triangle order;
// - the primitives are not indexed (3 vertices a triangle) so that each triangle's flat normal is
//   exact: POSITION (float32, the scene's positions bit for bit, with min/max), NORMAL (the
//   tracer's geometric normal normalize(cross(b - a, c - a)), counter-clockwise front face, on all
//   three vertices) and, for textured materials only, TEXCOORD_0 (the scene's uvs unchanged: both
//   put v = 0 at the image's top row);
// - every scene material, at its scene index: baseColorFactor = linear albedo (alpha 1),
//   metallic 0, roughness 1, doubleSided always (the viewer applies two_sided itself),
//   emissiveFactor = emission clamped to [0, 1], baseColorTexture (an embedded 8-bit sRGB PNG,
//   texels clamped to [0, 1], repeat wrapping, linear filtering without mipmaps, as
//   Image::sample_bilinear) where textured, and extras {"tprobe_albedo": [r, g, b],
//   "tprobe_emission": [r, g, b] (unclamped), "tprobe_two_sided": bool, "tprobe_name": name};
//   a material with a specular lobe (Material::specular) has its metallic and roughness instead,
//   "tprobe_specular": true in its extras, and, where f0 is not 0.04, KHR_materials_specular's
//   specularColorFactor = f0 / 0.04 (the glTF loader reads all of it back as it was);
// - asset.generator "tprobe <version>".
// The file is written atomically (a temporary beside it, renamed); on any failure (an invalid
// scene, a zero-area triangle, a file beyond .glb's 4 GiB, an I/O error) it throws tprobe::Error
// naming `path`, and a file already at `path` is left as it was.
void export_scene_gltf(const Scene& scene, const std::string& path, GltfExportStats& stats);

} // namespace tprobe
