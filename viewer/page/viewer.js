// tprobe's viewer: the scene (scene.glb) lit by the probe volume (probes/, the KTX2 export) through
// runtime_atlas.glsl, with the probes as instanced spheres, a picker for their records and the
// lookup's switches. viewer.json (written by `tprobe view`, viewer.hpp) says what is where.
// URL parameters, for links and tests: camera=NAME, width=W&height=H (a fixed canvas), decode=NAME
// (or sh1), visibility=0, backface=0, spheres=0|1, radius=R, exposure=K (a factor), levels=MASK,
// bare=1 (no panel), cull=0 (every sphere through the vertex shader, to test the culling),
// lighting=three (three.js's own LightProbeGrid lighting, where the folder has one: three_grid.js).
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import {
  ATLAS_H_BRICK_SIZE, ATLAS_H_LEVEL, ATLAS_H_LEVEL_RATIO, ATLAS_H_LEVEL_WORDS, ATLAS_H_LEVELS, ATLAS_H_SPACING, RECORD_FLOATS,
  fetchJson, loadProbes, loadRecords } from './probes.js';
import { atlasUniforms, backgroundMaterial, sphereMaterial, surfaceMaterial } from './shading.js';

const params = new URLSearchParams(location.search);
const state = window.tprobeViewer; // index.html's, with its fail(): errors before this module runs show too
const fail = state.fail;
const status = document.getElementById('status');

async function fetchText(url) {
  const r = await fetch(url).catch((e) => {
    throw new Error(`${url}: cannot be fetched (${e.message})`);
  });
  if (!r.ok) throw new Error(`${url}: the server answered ${r.status} ${r.statusText}`);
  return r.text();
}

async function loadEnvironment(info) {
  const r = await fetch(info.name);
  if (!r.ok) throw new Error(`${info.name}: the server answered ${r.status}`);
  const rgb = new Float32Array(await r.arrayBuffer());
  if (rgb.length !== info.width * info.height * 3) throw new Error(`${info.name}: ${rgb.length * 4} bytes; viewer.json says ${info.width} x ${info.height} RGB float32`);
  const rgba = new Float32Array(info.width * info.height * 4);
  for (let i = 0; i < info.width * info.height; ++i) rgba.set(rgb.subarray(3 * i, 3 * i + 3), 4 * i), (rgba[4 * i + 3] = 1);
  const tex = new THREE.DataTexture(rgba, info.width, info.height, THREE.RGBAFormat, THREE.FloatType);
  tex.wrapS = THREE.RepeatWrapping;
  tex.minFilter = tex.magFilter = THREE.NearestFilter; // float textures filter only with an extension
  tex.needsUpdate = true;
  return tex;
}

function surfaceOf(mesh) {
  const m = mesh.material, x = m.userData || {};
  const albedo = x.tprobe_albedo || [m.color.r, m.color.g, m.color.b];
  return { albedo, emission: x.tprobe_emission || [0, 0, 0], twoSided: !!x.tprobe_two_sided, map: m.map || null, name: x.tprobe_name || m.name };
}

function defaultCamera(desc) {
  const lo = desc.bounds.min, hi = desc.bounds.max;
  const c = lo.map((v, i) => (v + hi[i]) / 2), d = Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
  return { name: 'overview', from: [c[0] + 0.6 * d, c[1] + 0.5 * d, c[2] + 0.8 * d], at: c, up: [0, 1, 0], fov_deg: 50 };
}

// Every texel of the atlas that holds a placed probe: in every brick the indirection names, the
// texels of the brick's own B^3 (not its apron). visit(level, i, j, k, x, y, z, w0, w1) gets the
// probe's lattice point (the brick's times B plus the texel's place in it), its texel and the
// texel's first two words; brickEnd(level) follows each brick's texels.
function forEachPlacedTexel(probes, visit, brickEnd = () => {}) {
  const h = probes.header, words = probes.indirectionWords, B = h[ATLAS_H_BRICK_SIZE], S = B + 1;
  const tex = probes.textures.probes.image, W = tex.width, H = tex.height, texels = tex.data;
  for (let l = 0; l < Math.min(8, h[ATLAS_H_LEVELS]); ++l) { // at most 8 levels (runtime_atlas.hpp)
    const lw = ATLAS_H_LEVEL + ATLAS_H_LEVEL_WORDS * l, nx = h[lw + 3], ny = h[lw + 4], nz = h[lw + 5];
    const ox = h[lw] | 0, oy = h[lw + 1] | 0, oz = h[lw + 2] | 0; // the level's origin (int32)
    for (let bz = 0, i = h[lw + 6]; bz < nz; ++bz)
      for (let by = 0; by < ny; ++by)
        for (let bx = 0; bx < nx; ++bx, ++i) {
          const e = words[i];
          if (!e) continue;
          const ax = (e & 1023) * S, ay = ((e >>> 10) & 1023) * S, az = ((e >>> 20) & 1023) * S;
          for (let z = 0; z < B; ++z)
            for (let y = 0; y < B; ++y)
              for (let x = 0; x < B; ++x) {
                const at = 4 * (((az + z) * H + ay + y) * W + ax + x), w1 = texels[at + 1];
                if (w1 & 0x10000) visit(l, ox + bx * B + x, oy + by * B + y, oz + bz * B + z, ax + x, ay + y, az + z, texels[at], w1);
              }
          brickEnd(l);
        }
  }
}

// SPHERE_VERTEX's inputs: each sphere's centre (float32 x 3) and texel (int16 x 4).
function sphereGeometry(centre, texel) {
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.BufferAttribute(centre, 3));
  const a = new THREE.BufferAttribute(texel, 4);
  a.gpuType = THREE.IntType;
  g.setAttribute('texel', a);
  return g;
}

// One point per probe (shading.js: impostors), from the atlas itself (forEachPlacedTexel): its
// final position is its lattice point plus its texel's offsets (tprobe_atlas_view), computed here
// once rather than per vertex, in float32 as the shader computes them.
function buildSpheres(probes, material) {
  const h = probes.header, ratio = h[ATLAS_H_LEVEL_RATIO];
  const spacing0 = new Float32Array(new Uint32Array([h[ATLAS_H_SPACING]]).buffer)[0];
  // Per level: its spacing and the offset code's unit (float32, as the shader computes them).
  const levelSpacing = new Float32Array(8), offsetUnit = new Float32Array(8);
  for (let l = 0, hl = spacing0; l < Math.min(8, h[ATLAS_H_LEVELS]); ++l, hl *= ratio) {
    levelSpacing[l] = Math.fround(hl);
    offsetUnit[l] = Math.fround(levelSpacing[l] * 0.000244140625);
  }
  let n = 0, bricks = 0;
  forEachPlacedTexel(probes, () => ++n, () => ++bricks);
  // Texels as 16-bit attributes: the atlas is at most 1024 bricks of 9 texels along each axis.
  const centre = new Float32Array(3 * n), texel = new Int16Array(4 * n);
  // Per brick: its first sphere and the box of its spheres' centres, for cullSpheres.
  const first = new Uint32Array(bricks + 1), level = new Uint8Array(bricks), box = new Float32Array(6 * bricks).fill(NaN);
  let shown = 0, brick = 0;
  // No allocation per probe: a large volume holds millions of them.
  forEachPlacedTexel(
    probes,
    (l, i, j, k, x, y, z, w0, w1) => {
      const hl = levelSpacing[l], u = offsetUnit[l], c = 3 * shown, t = 4 * shown, b = 6 * brick;
      centre[c] = Math.fround(Math.fround(i * hl) + Math.fround(((w0 << 16) >> 16) * u));
      centre[c + 1] = Math.fround(Math.fround(j * hl) + Math.fround((w0 >> 16) * u));
      centre[c + 2] = Math.fround(Math.fround(k * hl) + Math.fround(((w1 << 16) >> 16) * u));
      texel[t] = x, texel[t + 1] = y, texel[t + 2] = z, texel[t + 3] = l | (w1 & 0x20000 ? 256 : 0);
      for (let a = 0; a < 3; ++a) {
        if (!(box[b + a] <= centre[c + a])) box[b + a] = centre[c + a];
        if (!(box[b + 3 + a] >= centre[c + a])) box[b + 3 + a] = centre[c + a];
      }
      ++shown;
    },
    (l) => ((level[brick] = l), (first[++brick] = shown)),
  );
  // One point per probe, drawn brick by brick: the runs of bricks cullSpheres keeps. (Instanced
  // quads, a draw per instance on software rasterisers such as SwiftShader, took 27 s for 2.3 M
  // probes there, and points pulling their data from textures 11 s; points with their data as
  // attributes about 1 s for all of them: docs/viewer.md.)
  const g = sphereGeometry(centre, texel);
  const points = new THREE.Points(g, [material]); // a material per group: one draw per run
  points.frustumCulled = false;
  points.userData = { material, bricks: { count: bricks, first, level, box } };
  g.addGroup(0, n, 0);
  return points;
}

// The runs of bricks that can hold a sphere SPHERE_VERTEX draws, as the points' draw groups: a
// brick is left out when its level is hidden, its box (grown by the radius) is outside the view,
// or every sphere in it is below a pixel. That bound is conservative: a sphere at distance d >= the
// box's from the camera, inside the view, has a silhouette radius s <= r d0 / sqrt(d0^2 - r^2) and a
// depth w >= d0 cos(the view's half-diagonal angle).
const cullBox = new THREE.Box3(), cullFrustum = new THREE.Frustum(), cullMatrix = new THREE.Matrix4();
function cullSpheres(points, camera, height, radius, spacings, levelMask) {
  const { count, first, level, box } = points.userData.bricks, g = points.geometry;
  cullMatrix.multiplyMatrices(camera.projectionMatrix, camera.matrixWorldInverse);
  cullFrustum.setFromProjectionMatrix(cullMatrix);
  const p11 = camera.projectionMatrix.elements[5], tanY = 1 / p11, tanX = tanY * camera.aspect;
  const cosEdge = 1 / Math.sqrt(1 + tanX * tanX + tanY * tanY), eye = camera.position;
  g.clearGroups();
  let runStart = -1, runEnd = -1;
  for (let b = 0; b < count; ++b) {
    const l = level[b], r = radius * spacings[l];
    let keep = ((levelMask >> l) & 1) !== 0;
    if (keep) {
      cullBox.min.set(box[6 * b] - r, box[6 * b + 1] - r, box[6 * b + 2] - r);
      cullBox.max.set(box[6 * b + 3] + r, box[6 * b + 4] + r, box[6 * b + 5] + r);
      keep = cullFrustum.intersectsBox(cullBox);
    }
    if (keep) {
      cullBox.expandByScalar(-r);
      const d0 = cullBox.distanceToPoint(eye);
      if (d0 > 1.02 * r) keep = (((r * d0) / Math.sqrt(d0 * d0 - r * r)) * p11 * height) / (d0 * cosEdge) >= 0.99;
    }
    if (!keep) continue;
    if (first[b] !== runEnd) {
      if (runEnd > runStart) g.addGroup(runStart, runEnd - runStart, 0);
      runStart = first[b];
    }
    runEnd = first[b + 1];
  }
  if (runEnd > runStart) g.addGroup(runStart, runEnd - runStart, 0);
}

// The first frame's spheres: the runs cullSpheres kept, copied into buffers of their own, so that
// the first frame uploads only the spheres it draws (a large volume's whole set, 20 bytes a probe,
// follows with the next frame).
function compactSpheres(points) {
  const g = points.geometry, c = g.getAttribute('position').array, t = g.getAttribute('texel').array;
  const n = g.groups.reduce((sum, x) => sum + x.count, 0), centre = new Float32Array(3 * n), texel = new Int16Array(4 * n);
  let at = 0;
  for (const { start, count } of g.groups) {
    centre.set(c.subarray(3 * start, 3 * (start + count)), 3 * at);
    texel.set(t.subarray(4 * start, 4 * (start + count)), 4 * at);
    at += count;
  }
  const first = new THREE.Points(sphereGeometry(centre, texel), points.userData.material);
  first.frustumCulled = false;
  return first;
}

// The nearest sphere the ray through a pixel hits, among the levels shown.
function pick(records, ray, radius, spacings, mask) {
  let best = -1, bestT = Infinity;
  const f = records.floats, u = records.words, o = ray.origin, d = ray.direction;
  for (let i = 0; i < records.count; ++i) {
    const at = RECORD_FLOATS * i, level = (u[at + 11] >> 8) & 255;
    if (!((mask >> level) & 1)) continue;
    const r = radius * spacings[level];
    const ox = o.x - f[at], oy = o.y - f[at + 1], oz = o.z - f[at + 2];
    const b = ox * d.x + oy * d.y + oz * d.z, c = ox * ox + oy * oy + oz * oz - r * r, disc = b * b - c;
    if (disc < 0) continue;
    const t = -b - Math.sqrt(disc);
    if (t > 0 && t < bestT) (bestT = t), (best = i);
  }
  return best;
}

function describeRecord(p, spacings) {
  const fmt = (x) => (Math.abs(x) >= 1e4 || (Math.abs(x) < 1e-3 && x !== 0) ? x.toExponential(4) : x.toPrecision(5));
  const vlen = Math.hypot(...p.v);
  const flags = [p.valid ? 'valid' : 'INVALID', p.relocated && 'relocated', p.filled && 'filled by the denoiser', p.refined && 'refined'].filter(Boolean);
  return [
    `probe ${p.index}, level ${p.level} (spacing ${fmt(spacings[p.level])})`,
    `position  ${p.position.map(fmt).join(', ')}`,
    `flags     ${flags.join(', ')}`,
    `v         ${p.v.map(fmt).join(', ')}  |v|/Y ${p.Y > 0 ? fmt(vlen / p.Y) : '-'}`,
    `Y         ${fmt(p.Y)}   Co ${fmt(p.Co)}   Cg ${fmt(p.Cg)}   (W m^-2)`,
    `variance  ${fmt(p.variance)} (of the mean of Y), relative std error ${p.Y > 0 ? fmt(Math.sqrt(Math.max(p.variance, 0)) / p.Y) : '-'}`,
    `samples   ${p.samples}`,
  ].join('\n');
}

async function main() {
  const desc = await fetchJson('viewer.json');
  if (desc.format !== 'tprobe-viewer') throw new Error('viewer.json: not a tprobe viewer descriptor');
  if (!(desc.version <= 1)) throw new Error(`viewer.json: version ${desc.version}; this page reads version 1`);
  document.getElementById('title').textContent = `tprobe · ${desc.volume}`;
  const canvas = document.getElementById('view');
  const fixed = params.has('width') && params.has('height');
  let width = fixed ? +params.get('width') : window.innerWidth, height = fixed ? +params.get('height') : window.innerHeight;
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: false, preserveDrawingBuffer: true });
  renderer.setPixelRatio(1);
  renderer.setSize(width, height, true);
  renderer.outputColorSpace = THREE.LinearSRGBColorSpace; // the shaders encode sRGB themselves
  renderer.debug.onShaderError = (gl, program, vs, fs) => {
    const log = gl.getShaderInfoLog(fs) || gl.getShaderInfoLog(vs) || gl.getProgramInfoLog(program);
    fail(`a shader did not compile: ${log}`);
  };

  // Spheres shown from the start where there are not too many to draw quickly.
  const probeCount = desc.records.count;
  const spheresAtStart = params.has('spheres') ? params.get('spheres') === '1' : probeCount <= 200000;
  if (params.get('lighting') === 'three' && !desc.three_grid)
    throw new Error('lighting=three: this folder has no three.js LightProbeGrid (tprobe view --three-grid writes one)');
  const initialDecode = params.get('decode') || 'file';
  const [probes, environment, runtime, webgl, gltf, three] = await Promise.all([
    // Each texture goes to the GPU as it arrives: the upload (in the GPU process) overlaps the
    // other fetches.
    loadProbes('', desc.probes_ktx2, (t) => renderer.initTexture(t), (d) => initialDecode === 'tl2' || (initialDecode === 'file' && d.decode === 'tl2')),
    loadEnvironment(desc.environment),
    fetchText('shaders/runtime_atlas.glsl'),
    fetchText('atlas_webgl.glsl'),
    new GLTFLoader().loadAsync(desc.scene).catch((e) => {
      throw new Error(`${desc.scene}: ${e.message || e}`);
    }),
    // three.js's own lighting's modules only where the folder has its grid.
    desc.three_grid ? import('./three_grid.js').then(async (m) => ({ ...m, grid: await m.loadThreeGrid(desc.three_grid, renderer) })) : null,
  ]);
  let records = null; // probes.bin, fetched when the picker is first used
  const getRecords = () => (records = records || loadRecords('', desc.records));
  state.timings = { data: performance.now() };
  const sources = { runtime, webgl };
  const spacings = desc.levels.map((l) => l.spacing);

  const shared = atlasUniforms(probes);
  const scene = new THREE.Scene();
  const threeGrid = three ? three.grid : null;
  let triangles = 0;
  const meshes = [];
  gltf.scene.traverse((o) => {
    if (!o.isMesh) return;
    const surface = surfaceOf(o);
    o.userData.atlasMaterial = o.material = surfaceMaterial(sources, probes, shared, surface);
    if (threeGrid) o.userData.threeMaterial = three.lambertMaterial(surface);
    meshes.push(o);
    o.frustumCulled = false;
    triangles += o.geometry.getAttribute('position').count / 3;
  });
  scene.add(gltf.scene);
  if (threeGrid) scene.add(threeGrid); // lights the Lambert materials only
  // The spheres: placed the first time they are shown.
  let spheres = null;
  async function addSpheres() {
    spheres = buildSpheres(probes, sphereMaterial(sources, probes, shared, spacings));
    // For tests: every sphere's centre, level and valid flag, as drawn.
    state.sphereData = () => {
      const c = spheres.geometry.getAttribute('position').array, t = spheres.geometry.getAttribute('texel').array;
      const levels = [], valid = [];
      for (let i = 3; i < t.length; i += 4) levels.push(t[i] & 255), valid.push((t[i] & 256) !== 0);
      return { centres: Array.from(c), levels, valid };
    };
    scene.add(spheres);
    state.timings.spheres = performance.now();
  }
  const background = new THREE.Mesh(new THREE.BufferGeometry(), backgroundMaterial(sources, probes, shared, environment));
  background.geometry.setAttribute('position', new THREE.Float32BufferAttribute([-1, -1, 0, 3, -1, 0, -1, 3, 0], 3));
  background.frustumCulled = false;
  background.renderOrder = -1;
  scene.add(background);

  // Cameras: the scene's, else an overview of its bounds.
  const cameras = desc.cameras.length ? desc.cameras : [defaultCamera(desc)];
  const lo = desc.bounds.min, hi = desc.bounds.max, diag = Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) || 1;
  const camera = new THREE.PerspectiveCamera(50, width / height, diag * 1e-4, diag * 8);
  const controls = new OrbitControls(camera, canvas);
  const cameraSelect = document.getElementById('camera');
  for (const c of cameras) cameraSelect.add(new Option(c.name, c.name));
  function useCamera(name) {
    const c = cameras.find((x) => x.name === name);
    if (!c) throw new Error(`camera=${name}: the scene has no such camera (it has: ${cameras.map((x) => x.name).join(', ')})`);
    camera.fov = c.fov_deg;
    camera.up.set(...c.up);
    camera.position.set(...c.from);
    controls.target.set(...c.at);
    camera.lookAt(...c.at);
    camera.updateProjectionMatrix();
    controls.update();
    cameraSelect.value = c.name;
  }
  useCamera(params.get('camera') || cameras[0].name);

  // Switches.
  const decodeSelect = document.getElementById('decode');
  decodeSelect.add(new Option(`the file's (${probes.descriptor.decode})`, 'file'));
  for (const d of desc.decodes) decodeSelect.add(new Option(d.name, d.name));
  if (probes.hasSh1) decodeSelect.add(new Option('SH L1 (linear, RGB)', 'sh1'));
  const ui = {
    visibility: document.getElementById('visibility'), backface: document.getElementById('backface'),
    spheres: document.getElementById('spheres'), radius: document.getElementById('radius'), exposure: document.getElementById('exposure'),
    three: document.getElementById('three'),
  };
  document.getElementById('three-row').hidden = !threeGrid;
  ui.three.checked = params.get('lighting') === 'three';
  const baseExposure = params.has('exposure') ? +params.get('exposure') : desc.exposure;
  if (params.has('decode')) decodeSelect.value = params.get('decode');
  if (!decodeSelect.value) throw new Error(`decode=${params.get('decode')}: not one of ${[...decodeSelect.options].map((o) => o.value).join(', ')}`);
  ui.visibility.checked = params.get('visibility') !== '0';
  ui.backface.checked = params.get('backface') !== '0';
  ui.spheres.checked = spheresAtStart;
  if (params.has('radius')) ui.radius.value = params.get('radius');
  if (params.get('bare') === '1') document.body.classList.add('bare');
  let levelMask = params.has('levels') ? +params.get('levels') : 255;
  const levelBox = document.getElementById('levels');
  desc.levels.forEach((l, i) => {
    const label = document.createElement('label'), box = document.createElement('input');
    box.type = 'checkbox';
    box.checked = ((levelMask >> i) & 1) !== 0;
    box.onchange = () => ((levelMask = box.checked ? levelMask | (1 << i) : levelMask & ~(1 << i)), apply());
    label.append(box, ` ${i}: spacing ${l.spacing}, ${l.probes} probes (${l.probes - l.valid} invalid)`);
    levelBox.append(label);
  });

  let dirty = true, pending = 0, sh1 = null, tl2 = null, tl2Ready = false;
  const decodeIndex = (name) => desc.decodes.find((x) => x.name === name).index;
  function apply() {
    const d = decodeSelect.value;
    const wantTl2 = probes.hasTl2 && (d === 'tl2' || (d === 'file' && probes.descriptor.decode === 'tl2'));
    if (wantTl2 && !tl2) {
      ++pending;
      tl2 = probes.loadTl2().then(([a, b]) => {
        shared.tprobe_atlas_tl2a.value = a, shared.tprobe_atlas_tl2b.value = b;
        tl2Ready = true;
        --pending;
        apply();
      }, (e) => fail(e.message));
    }
    if (d === 'sh1' && !sh1) {
      ++pending;
      sh1 = probes.loadSh1().then(([a, b, c]) => {
        shared.tprobe_atlas_sh0.value = a, shared.tprobe_atlas_sh1.value = b, shared.tprobe_atlas_sh2.value = c;
        --pending;
        apply();
      }, (e) => fail(e.message));
    }
    shared.u_use_sh1.value = d === 'sh1' && pending === 0;
    shared.u_decode.value = d === 'file' || d === 'sh1' ? -1 : decodeIndex(d);
    if (wantTl2 && !tl2Ready) shared.u_decode.value = decodeIndex('hallucinated'); // tl2 without its arrays, as the runtime's
    shared.u_visibility.value = ui.visibility.checked;
    shared.u_backface.value = ui.backface.checked;
    shared.u_exposure.value = baseExposure * Math.pow(2, +ui.exposure.value);
    // three.js's lighting: its Lambert materials, and its own sRGB encoding (the page's shaders
    // encode theirs and ignore the setting).
    const useThree = !!threeGrid && ui.three.checked;
    for (const o of meshes) o.material = useThree ? o.userData.threeMaterial : o.userData.atlasMaterial;
    renderer.outputColorSpace = useThree ? THREE.SRGBColorSpace : THREE.LinearSRGBColorSpace;
    if (threeGrid) three.setExposure(threeGrid, meshes.map((o) => o.userData.threeMaterial), shared.u_exposure.value);
    // A level left out of the lookup: its indirection extent set to nothing in the header's copy.
    const h = shared.tprobe_atlas_header.value;
    h.set(probes.header);
    for (let l = 0; l < desc.levels.length; ++l) if (!((levelMask >> l) & 1)) h[ATLAS_H_LEVEL + ATLAS_H_LEVEL_WORDS * l + 3] = 0;
    if (ui.spheres.checked && !spheres && !addSpheres.started) {
      addSpheres.started = true;
      ++pending;
      addSpheres().then(() => (--pending, apply()), (e) => fail(e.message));
    }
    if (spheres) {
      spheres.visible = ui.spheres.checked;
      spheres.userData.material.uniforms.u_radius.value = +ui.radius.value;
      spheres.userData.material.uniforms.u_level_mask.value = levelMask;
    }
    dirty = true;
  }
  for (const el of [decodeSelect, ui.visibility, ui.backface, ui.spheres, ui.radius, ui.exposure, ui.three]) el.addEventListener('input', apply);
  cameraSelect.addEventListener('input', () => ((dirty = true), useCamera(cameraSelect.value)));
  controls.addEventListener('change', () => (dirty = true));
  apply();

  // Fly keys: along the view, across it and up, a hundredth of the scene's size a step.
  window.addEventListener('keydown', (e) => {
    const step = diag * 0.01 * (e.shiftKey ? 5 : 1), f = new THREE.Vector3(), r = new THREE.Vector3();
    camera.getWorldDirection(f);
    r.crossVectors(f, camera.up).normalize();
    const move = { w: f, s: f.clone().negate(), d: r, a: r.clone().negate(), e: camera.up.clone(), q: camera.up.clone().negate() }[e.key.toLowerCase()];
    if (!move) return;
    move.multiplyScalar(step);
    camera.position.add(move);
    controls.target.add(move);
    controls.update();
  });

  // The picker: a click (not a drag) on a sphere shows its record.
  const record = document.getElementById('record');
  let down = null;
  canvas.addEventListener('pointerdown', (e) => (down = [e.clientX, e.clientY]));
  async function pickRay(ndc) {
    const caster = new THREE.Raycaster();
    caster.setFromCamera(ndc, camera);
    const all = await getRecords();
    const i = pick(all, caster.ray, +ui.radius.value, spacings, levelMask);
    record.textContent = i < 0 ? 'no probe sphere under the cursor' : describeRecord(all.record(i), spacings);
    return i < 0 ? null : all.record(i);
  }
  canvas.addEventListener('pointerup', (e) => {
    if (!down || Math.hypot(e.clientX - down[0], e.clientY - down[1]) > 4 || !spheres || !spheres.visible) return;
    const rect = canvas.getBoundingClientRect();
    record.textContent = 'picking…';
    pickRay(new THREE.Vector2(((e.clientX - rect.left) / rect.width) * 2 - 1, 1 - ((e.clientY - rect.top) / rect.height) * 2)).catch((x) => fail(x.message));
  });
  // For tests: a click at canvas pixel (x, y); resolves to the record shown, or null.
  state.pickAt = (x, y) => pickRay(new THREE.Vector2(((x + 0.5) / width) * 2 - 1, 1 - ((y + 0.5) / height) * 2));

  // Textures uploaded and shaders compiled before the first frame, so that each is timed.
  for (const t of [probes.indirection, probes.visibility, environment]) renderer.initTexture(t);
  renderer.compile(scene, camera);
  state.timings.gpu = performance.now();
  const bg = background.material.uniforms, gl = renderer.getContext();
  let firstSpheres = null; // compactSpheres', until the first frame is drawn
  function frame() {
    if (!dirty || state.error) return;
    dirty = false;
    const f = new THREE.Vector3(), r = new THREE.Vector3(1, 0, 0), u = new THREE.Vector3(0, 1, 0);
    camera.getWorldDirection(f);
    r.applyQuaternion(camera.quaternion), u.applyQuaternion(camera.quaternion);
    bg.u_forward.value.copy(f), bg.u_right.value.copy(r), bg.u_up.value.copy(u);
    bg.u_tan_half.value = Math.tan((camera.fov * Math.PI) / 360);
    bg.u_resolution.value.set(width, height);
    if (firstSpheres) {
      scene.remove(firstSpheres);
      firstSpheres.geometry.dispose();
      firstSpheres = null;
    }
    if (spheres && ui.spheres.checked) {
      camera.updateMatrixWorld();
      const cull = params.get('cull') !== '0';
      if (cull) cullSpheres(spheres, camera, height, +ui.radius.value, spacings, levelMask);
      state.spheresDrawn = spheres.geometry.groups.reduce((n, x) => n + x.count, 0);
      spheres.visible = state.ready || !cull;
      if (!spheres.visible) scene.add((firstSpheres = compactSpheres(spheres)));
      const su = spheres.userData.material.uniforms;
      su.u_camera.value.copy(camera.position);
      su.u_inverse_view_projection.value.multiplyMatrices(camera.projectionMatrix, camera.matrixWorldInverse).invert();
      su.u_resolution.value.set(width, height);
    }
    renderer.render(scene, camera);
    ++state.frames;
    if (!state.ready && !state.error && pending === 0) {
      const px = new Uint8Array(4);
      gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px); // waits for the frame
      const err = gl.getError();
      if (err !== gl.NO_ERROR) return fail(`WebGL error ${err} while drawing the first frame`);
      state.firstFrameMs = state.timings.frame = performance.now();
      state.ready = true;
      dirty = firstSpheres !== null; // the next frame draws the spheres from their whole set
      const t = state.timings, s = (x) => (x / 1000).toFixed(2);
      status.textContent = `${probeCount} probes, ${triangles} triangles; first frame at ${s(t.frame)} s (data ${s(t.data)} s, GPU upload and shaders ${s(t.gpu - t.data)} s, drawing ${s(t.frame - t.gpu)} s)`;
      document.body.dataset.ready = '1';
    }
  }
  renderer.setAnimationLoop(frame);
  if (!fixed)
    window.addEventListener('resize', () => {
      (width = window.innerWidth), (height = window.innerHeight);
      renderer.setSize(width, height, true);
      camera.aspect = width / height;
      camera.updateProjectionMatrix();
      dirty = true;
    });
  document.getElementById('stats').textContent = `${probeCount} probes in ${desc.levels.length} level(s); ${triangles} triangles`;
}

main().catch((e) => fail(e.message || String(e)));
