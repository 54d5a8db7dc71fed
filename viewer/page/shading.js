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

const SPHERE_VERTEX = /* glsl */ `
in vec3 position;
in vec3 centre;
in vec2 info; // level, valid
uniform mat4 viewMatrix, projectionMatrix;
uniform float u_radius;       // in spacings
uniform float u_spacing[8];   // per level
uniform int u_level_mask;
out vec3 v_world;
flat out vec3 v_centre;
flat out float v_valid;
void main() {
    int level = int(info.x);
    v_centre = centre;
    v_valid = info.y;
    v_world = centre + position * (u_radius * u_spacing[level]);
    gl_Position = ((u_level_mask >> level) & 1) != 0 ? projectionMatrix * viewMatrix * vec4(v_world, 1.0) : vec4(2.0, 2.0, 2.0, 1.0);
}
`;

const SPHERE_FRAGMENT = /* glsl */ `
in vec3 v_world;
flat in vec3 v_centre;
flat in float v_valid;
void main() {
    vec3 rgb;
    if (v_valid > 0.5) {
        TprobeAtlasOptions o = tprobe_page_options();
        o.normal_bias = 0.0;
        o.backface_weight = false;
        vec3 e;
        tprobe_atlas_sample(v_centre, normalize(v_world - v_centre), o, e);
        rgb = tprobe_srgb(e * 0.318309886 * u_exposure);
    } else {
        rgb = vec3(1.0, 0.0, 1.0); // invalid: no light of its own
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
  if (probes.hasSh1) Object.assign(u, { tprobe_atlas_sh0: { value: t.sh1_0 }, tprobe_atlas_sh1: { value: t.sh1_1 }, tprobe_atlas_sh2: { value: t.sh1_2 } });
  if (probes.hasTl2) Object.assign(u, { tprobe_atlas_tl2a: { value: t.tl2_0 }, tprobe_atlas_tl2b: { value: t.tl2_1 } });
  return u;
}

function fragmentSource(sources, probes, main) {
  const defines = (probes.hasSh1 ? '#define TPROBE_ATLAS_SH1\n' : '') + (probes.hasTl2 ? '#define TPROBE_ATLAS_TL2\n' : '');
  return defines + sources.webgl + '\n#line 1 1\n' + sources.runtime + '\n#line 1 2\n' + COMMON + main;
}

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
  const uniforms = { ...shared, u_radius: { value: 0.12 }, u_spacing: { value: s }, u_level_mask: { value: 255 } };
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
