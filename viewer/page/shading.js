// The page's shaders: surfaces, probe spheres and the environment, each lit through
// runtime_atlas.glsl's tprobe_atlas_sample, the same lookup as the C++ runtime and `tprobe render`.
// A surface's pixel is render_probe_lit's: emission + albedo E / pi on the front face (and on the
// back of two-sided materials), black behind one-sided ones; a sphere's is E / pi of the lookup
// at the probe's centre with its own normal (no bias, no backface weight), as `render --probes`.
// Output: linear radiance times the exposure, encoded as sRGB, as tprobe's PNGs are.
import * as THREE from 'three';

const COMMON = /* glsl */ `
uniform float u_exposure;
uniform int u_decode;
uniform bool u_use_sh1;
uniform bool u_visibility;
uniform bool u_backface;
out highp vec4 tprobe_fragment;
vec3 tprobe_srgb(vec3 c) { // image.cpp's linear_to_srgb
    c = clamp(c, 0.0, 1.0);
    return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), c));
}
TprobeAtlasOptions tprobe_page_options() {
    TprobeAtlasOptions o = tprobe_atlas_options();
    o.decode = u_decode;
    o.use_sh1 = u_use_sh1;
    o.visibility = u_visibility;
    o.backface_weight = u_backface;
    return o;
}
`;

const SURFACE_VERTEX = /* glsl */ `
in vec3 position;
in vec3 normal;
in vec2 uv;
uniform mat4 modelMatrix, viewMatrix, projectionMatrix;
out vec3 v_world;
flat out vec3 v_normal;
out vec2 v_uv;
void main() {
    vec4 w = modelMatrix * vec4(position, 1.0);
    v_world = w.xyz;
    v_normal = normalize(transpose(inverse(mat3(modelMatrix))) * normal);
    v_uv = uv;
    gl_Position = projectionMatrix * viewMatrix * w;
}
`;

const SURFACE_FRAGMENT = /* glsl */ `
uniform vec3 u_albedo;
uniform vec3 u_emission;
uniform bool u_two_sided;
uniform bool u_textured;
uniform sampler2D u_albedo_map;
in vec3 v_world;
flat in vec3 v_normal;
in vec2 v_uv;
void main() {
    vec3 rgb = vec3(0.0);
    if (gl_FrontFacing || u_two_sided) {
        vec3 n = gl_FrontFacing ? v_normal : -v_normal;
        vec3 e;
        tprobe_atlas_sample(v_world, n, tprobe_page_options(), e);
        vec3 albedo = u_textured ? u_albedo * texture(u_albedo_map, v_uv).rgb : u_albedo;
        rgb = u_emission + albedo * e * 0.318309886; // 1 / pi
    }
    tprobe_fragment = vec4(tprobe_srgb(rgb * u_exposure), 1.0);
}
`;

// Probe spheres as impostors: one point sprite per probe, as large as the sphere's silhouette,
// and per fragment the exact ray-sphere hit (its normal and depth): a true sphere at any size for
// one vertex a probe (up to the driver's largest point size). A probe's attributes are its final
// position and its atlas texel (found through the indirection as the lookup finds it) with its
// level and valid flag; its colour is the decode of its own stored light for the sphere's normal.
const SPHERE_VERTEX = /* glsl */ `
precision highp float;
precision highp int;
in vec3 position;             // the probe's final position
in ivec4 texel;               // its atlas texel x y z, level | valid << 8
uniform mat4 viewMatrix, projectionMatrix;
uniform vec3 u_camera;
uniform vec2 u_resolution;
uniform float u_radius;       // in spacings
uniform float u_spacing[8];   // per level
uniform int u_level_mask;
flat out vec3 v_centre;
flat out float v_valid, v_r;
flat out ivec3 v_texel;
void main() {
    float r = u_radius * u_spacing[texel.w & 255];
    float d = length(u_camera - position);
    // The silhouette's radius in the plane through the centre that faces the camera.
    float s = d > 1.01 * r ? r * d / sqrt(d * d - r * r) : 0.0;
    vec4 clip = projectionMatrix * viewMatrix * vec4(position, 1.0);
    v_centre = position, v_r = r, v_texel = texel.xyz;
    v_valid = (texel.w & 256) != 0 ? 1.0 : 0.0;
    // The silhouette's diameter in pixels. Spheres below a pixel are not drawn: a pixel's ray
    // seldom hits them, and a far view of a big volume holds millions of them.
    float pixels = clip.w > 0.0 ? 2.0 * s * projectionMatrix[1][1] * 0.5 * u_resolution.y / clip.w : 0.0;
    bool shown = pixels >= 1.0 && ((u_level_mask >> (texel.w & 255)) & 1) != 0;
    gl_Position = shown ? clip : vec4(2.0, 2.0, 2.0, 1.0);
    // One pixel of margin: the sprite covers every pixel centre of the silhouette.
    gl_PointSize = shown ? ceil(pixels) + 1.0 : 0.0;
}
`;

const SPHERE_FRAGMENT = /* glsl */ `
uniform mat4 viewMatrix, projectionMatrix, u_inverse_view_projection;
uniform vec3 u_camera;
uniform vec2 u_resolution;
flat in vec3 v_centre;
flat in float v_valid, v_r;
flat in ivec3 v_texel;
void main() {
    vec4 far = u_inverse_view_projection * vec4(gl_FragCoord.xy / u_resolution * 2.0 - 1.0, 1.0, 1.0);
    vec3 d = normalize(far.xyz / far.w - u_camera), oc = u_camera - v_centre;
    float b = dot(oc, d), disc = b * b - (dot(oc, oc) - v_r * v_r);
    if (disc < 0.0) discard;
    vec3 hit = u_camera + d * (-b - sqrt(disc));
    vec4 clip = projectionMatrix * viewMatrix * vec4(hit, 1.0);
    gl_FragDepth = 0.5 * clip.z / clip.w + 0.5;
    vec3 rgb = vec3(1.0, 0.0, 1.0); // invalid: no light of its own
    if (v_valid > 0.5) { // the probe's own light, decoded as a lookup that found it alone
        uint decode;
        bool want_sh, want_zonal;
        tprobe_atlas_mode(tprobe_page_options(), decode, want_sh, want_zonal);
        float inv_exposure = 1.0 / uintBitsToFloat(tprobe_atlas_word(TPROBE_ATLAS_H_EXPOSURE));
        TprobeAtlasSum s = tprobe_atlas_sum(vec3(0.0), 0.0, 0.0, 0.0, 0.0, 0.0);
#ifdef TPROBE_ATLAS_TL2
        s.want_tl2 = tprobe_atlas_want_tl2(decode, want_sh);
#endif
        tprobe_atlas_add(v_texel, 1.0, inv_exposure, want_sh, want_zonal, s);
        vec3 e = tprobe_atlas_finish(s, 0.0, normalize(hit - v_centre), decode, want_sh, want_zonal);
        rgb = tprobe_srgb(e * 0.318309886 * u_exposure);
    }
    tprobe_fragment = vec4(rgb, 1.0);
}
`;

const BACKGROUND_VERTEX = /* glsl */ `
in vec3 position;
void main() { gl_Position = vec4(position.xy, 1.0, 1.0); }
`;

// The ray of pixel (x, y) as render.cpp's ray_dir builds it, and the lat-long lookup of
// environment.bin (viewer.hpp: u = 0.5 + atan2(x, -z) / 2pi, v = acos(y) / pi).
const BACKGROUND_FRAGMENT = /* glsl */ `
uniform vec2 u_resolution;
uniform vec3 u_forward, u_right, u_up;
uniform float u_tan_half;
uniform sampler2D u_environment;
void main() {
    float px = gl_FragCoord.x, py = u_resolution.y - gl_FragCoord.y;
    float sx = (2.0 * px / u_resolution.x - 1.0) * u_tan_half * (u_resolution.x / u_resolution.y);
    float sy = (1.0 - 2.0 * py / u_resolution.y) * u_tan_half;
    vec3 d = normalize(u_forward + u_right * sx + u_up * sy);
    vec2 uv = vec2(0.5 + atan(d.x, -d.z) * 0.159154943, acos(clamp(d.y, -1.0, 1.0)) * 0.318309886);
    tprobe_fragment = vec4(tprobe_srgb(textureLod(u_environment, uv, 0.0).rgb * u_exposure), 1.0);
}
`;

// The atlas's resources and the page's options as uniforms every material shares.
export function atlasUniforms(probes) {
  const t = probes.textures;
  const u = {
    tprobe_atlas_header: { value: new Uint32Array(probes.header) },
    tprobe_atlas_irradiance0: { value: t.irradiance_0 },
    tprobe_atlas_irradiance1: { value: t.irradiance_1 },
    tprobe_atlas_probes: { value: t.probes },
    tprobe_atlas_indirection_words: { value: probes.indirection },
    tprobe_atlas_visibility_words: { value: probes.visibility },
    u_exposure: { value: 1.0 },
    u_decode: { value: -1 },
    u_use_sh1: { value: false },
    u_visibility: { value: true },
    u_backface: { value: true },
  };
  // SH L1's arrays arrive when that rung is first shown (probes.loadSh1); until then nothing reads them.
  if (probes.hasSh1) Object.assign(u, { tprobe_atlas_sh0: { value: null }, tprobe_atlas_sh1: { value: null }, tprobe_atlas_sh2: { value: null } });
  // tl2's likewise (probes.loadTl2): until then the page decodes tl2 as `hallucinated`.
  if (probes.hasTl2) Object.assign(u, { tprobe_atlas_tl2a: { value: probes.tl2Placeholders[0] }, tprobe_atlas_tl2b: { value: probes.tl2Placeholders[1] } });
  return u;
}

// A shader over runtime_atlas.glsl: the page's defines, atlas_webgl.glsl's declarations, the
// runtime's file itself, then (fragment shaders) the page's options and output, then `main`.
function atlasSource(sources, probes, main, fragment) {
  const defines = (probes.hasSh1 ? '#define TPROBE_ATLAS_SH1\n' : '') + (probes.hasTl2 ? '#define TPROBE_ATLAS_TL2\n' : '');
  return defines + sources.webgl + '\n' + sources.runtime + '\n' + (fragment ? COMMON : '') + main;
}
const fragmentSource = (sources, probes, main) => atlasSource(sources, probes, main, true);

function material(vertexShader, fragmentShader, uniforms, extra = {}) {
  return new THREE.RawShaderMaterial({ glslVersion: THREE.GLSL3, vertexShader, fragmentShader, uniforms, ...extra });
}

export function surfaceMaterial(sources, probes, shared, m) {
  const uniforms = {
    ...shared,
    u_albedo: { value: new THREE.Vector3(...m.albedo) },
    u_emission: { value: new THREE.Vector3(...m.emission) },
    u_two_sided: { value: m.twoSided },
    u_textured: { value: !!m.map },
    u_albedo_map: { value: m.map || null },
  };
  return material(SURFACE_VERTEX, fragmentSource(sources, probes, SURFACE_FRAGMENT), uniforms, { side: THREE.DoubleSide });
}

export function sphereMaterial(sources, probes, shared, spacings) {
  const s = new Float32Array(8);
  s.set(spacings.slice(0, 8));
  const uniforms = {
    ...shared,
    u_radius: { value: 0.12 },
    u_spacing: { value: s },
    u_level_mask: { value: 255 },
    u_camera: { value: new THREE.Vector3() },
    u_resolution: { value: new THREE.Vector2(1, 1) },
    u_inverse_view_projection: { value: new THREE.Matrix4() },
  };
  return material(SPHERE_VERTEX, fragmentSource(sources, probes, SPHERE_FRAGMENT), uniforms);
}

export function backgroundMaterial(sources, probes, shared, environment) {
  const uniforms = {
    ...shared,
    u_resolution: { value: new THREE.Vector2(1, 1) },
    u_forward: { value: new THREE.Vector3(0, 0, -1) },
    u_right: { value: new THREE.Vector3(1, 0, 0) },
    u_up: { value: new THREE.Vector3(0, 1, 0) },
    u_tan_half: { value: 1 },
    u_environment: { value: environment },
  };
  return material(BACKGROUND_VERTEX, fragmentSource(sources, probes, BACKGROUND_FRAGMENT), uniforms, { depthWrite: false, depthTest: false });
}
