// tprobe's viewer: the scene (scene.glb) lit by the probe volume (probes/, the KTX2 export) through
// runtime_atlas.glsl, with the probes as instanced spheres, a picker for their records and the
// lookup's switches. viewer.json (written by `tprobe view`, viewer.hpp) says what is where.
// URL parameters, for links and tests: camera=NAME, width=W&height=H (a fixed canvas), decode=NAME
// (or sh1), visibility=0, backface=0, spheres=0|1, radius=R, exposure=K (a factor), levels=MASK,
// bare=1 (no panel).
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { fetchJson, loadProbes, loadRecords } from './probes.js';
import { atlasUniforms, backgroundMaterial, sphereMaterial, surfaceMaterial } from './shading.js';

const params = new URLSearchParams(location.search);
const status = document.getElementById('status');
const state = { ready: false, error: null, firstFrameMs: null, frames: 0 };
window.tprobeViewer = state;

function fail(message) {
  state.error = message;
  status.textContent = message;
  status.classList.add('error');
  document.body.dataset.error = message;
  document.body.classList.remove('bare');
}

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

function buildSpheres(records, material) {
  const base = new THREE.IcosahedronGeometry(1, 1);
  const g = new THREE.InstancedBufferGeometry();
  g.index = base.index;
  g.setAttribute('position', base.getAttribute('position'));
  const n = records.count, centre = new Float32Array(3 * n), info = new Float32Array(2 * n);
  const f = records.floats, u = records.words;
  for (let i = 0; i < n; ++i) {
    centre[3 * i] = f[12 * i], centre[3 * i + 1] = f[12 * i + 1], centre[3 * i + 2] = f[12 * i + 2];
    info[2 * i] = (u[12 * i + 11] >> 8) & 255, info[2 * i + 1] = u[12 * i + 11] & 1;
  }
  g.setAttribute('centre', new THREE.InstancedBufferAttribute(centre, 3));
  g.setAttribute('info', new THREE.InstancedBufferAttribute(info, 2));
  g.instanceCount = n;
  const mesh = new THREE.Mesh(g, material);
  mesh.frustumCulled = false;
  return mesh;
}

// The nearest sphere the ray through a pixel hits, among the levels shown.
function pick(records, ray, radius, spacings, mask) {
  let best = -1, bestT = Infinity;
  const f = records.floats, u = records.words, o = ray.origin, d = ray.direction;
  for (let i = 0; i < records.count; ++i) {
    const level = (u[12 * i + 11] >> 8) & 255;
    if (!((mask >> level) & 1)) continue;
    const r = radius * spacings[level];
    const ox = o.x - f[12 * i], oy = o.y - f[12 * i + 1], oz = o.z - f[12 * i + 2];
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
  const [probes, records, environment, runtime, webgl, gltf] = await Promise.all([
    loadProbes('', desc.probes_ktx2),
    loadRecords('', desc.records),
    loadEnvironment(desc.environment),
    fetchText('shaders/runtime_atlas.glsl'),
    fetchText('atlas_webgl.glsl'),
    new GLTFLoader().loadAsync(desc.scene).catch((e) => {
      throw new Error(`${desc.scene}: ${e.message || e}`);
    }),
  ]);
  if (records.count !== probes.descriptor.probes && records.count < probes.descriptor.probes)
    throw new Error(`probes.bin holds ${records.count} records; the atlas holds ${probes.descriptor.probes} probes`);
  const sources = { runtime, webgl };
  const spacings = desc.levels.map((l) => l.spacing);

  const canvas = document.getElementById('view');
  const fixed = params.has('width') && params.has('height');
  const width = fixed ? +params.get('width') : window.innerWidth, height = fixed ? +params.get('height') : window.innerHeight;
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: false, preserveDrawingBuffer: true });
  renderer.setPixelRatio(1);
  renderer.setSize(width, height, true);
  renderer.outputColorSpace = THREE.LinearSRGBColorSpace; // the shaders encode sRGB themselves
  renderer.debug.onShaderError = (gl, program, vs, fs) => {
    const log = gl.getShaderInfoLog(fs) || gl.getShaderInfoLog(vs) || gl.getProgramInfoLog(program);
    fail(`a shader did not compile: ${log}`);
  };

  const shared = atlasUniforms(probes);
  const scene = new THREE.Scene();
  let triangles = 0;
  gltf.scene.traverse((o) => {
    if (!o.isMesh) return;
    o.material = surfaceMaterial(sources, probes, shared, surfaceOf(o));
    o.frustumCulled = false;
    triangles += o.geometry.getAttribute('position').count / 3;
  });
  scene.add(gltf.scene);
  const spheres = buildSpheres(records, sphereMaterial(sources, probes, shared, spacings));
  scene.add(spheres);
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
  };
  const baseExposure = params.has('exposure') ? +params.get('exposure') : desc.exposure;
  if (params.has('decode')) decodeSelect.value = params.get('decode');
  if (!decodeSelect.value) throw new Error(`decode=${params.get('decode')}: not one of ${[...decodeSelect.options].map((o) => o.value).join(', ')}`);
  ui.visibility.checked = params.get('visibility') !== '0';
  ui.backface.checked = params.get('backface') !== '0';
  ui.spheres.checked = params.has('spheres') ? params.get('spheres') === '1' : records.count <= 200000;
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

  let dirty = true;
  function apply() {
    const d = decodeSelect.value;
    shared.u_use_sh1.value = d === 'sh1';
    shared.u_decode.value = d === 'file' || d === 'sh1' ? -1 : desc.decodes.find((x) => x.name === d).index;
    shared.u_visibility.value = ui.visibility.checked;
    shared.u_backface.value = ui.backface.checked;
    shared.u_exposure.value = baseExposure * Math.pow(2, +ui.exposure.value);
    // A level left out of the lookup: its indirection extent set to nothing in the header's copy.
    const h = shared.tprobe_atlas_header.value;
    h.set(probes.header);
    for (let l = 0; l < desc.levels.length; ++l) if (!((levelMask >> l) & 1)) h[42 + 8 * l + 3] = 0;
    spheres.visible = ui.spheres.checked;
    spheres.material.uniforms.u_radius.value = +ui.radius.value;
    spheres.material.uniforms.u_level_mask.value = levelMask;
    dirty = true;
  }
  for (const el of [decodeSelect, ui.visibility, ui.backface, ui.spheres, ui.radius, ui.exposure]) el.addEventListener('input', apply);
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
  canvas.addEventListener('pointerup', (e) => {
    if (!down || Math.hypot(e.clientX - down[0], e.clientY - down[1]) > 4 || !spheres.visible) return;
    const rect = canvas.getBoundingClientRect(), caster = new THREE.Raycaster();
    caster.setFromCamera(new THREE.Vector2(((e.clientX - rect.left) / rect.width) * 2 - 1, 1 - ((e.clientY - rect.top) / rect.height) * 2), camera);
    const i = pick(records, caster.ray, +ui.radius.value, spacings, levelMask);
    record.textContent = i < 0 ? 'no probe sphere under the cursor' : describeRecord(records.record(i), spacings);
    state.picked = i;
  });
  state.pickAt = (x, y) => { // for tests: a click at canvas pixel (x, y)
    const caster = new THREE.Raycaster();
    caster.setFromCamera(new THREE.Vector2(((x + 0.5) / width) * 2 - 1, 1 - ((y + 0.5) / height) * 2), camera);
    const i = pick(records, caster.ray, +ui.radius.value, spacings, levelMask);
    record.textContent = i < 0 ? 'no probe sphere under the cursor' : describeRecord(records.record(i), spacings);
    return i < 0 ? null : records.record(i);
  };

  const bg = background.material.uniforms, gl = renderer.getContext();
  function frame() {
    if (!dirty || state.error) return;
    dirty = false;
    const f = new THREE.Vector3(), r = new THREE.Vector3(1, 0, 0), u = new THREE.Vector3(0, 1, 0);
    camera.getWorldDirection(f);
    r.applyQuaternion(camera.quaternion), u.applyQuaternion(camera.quaternion);
    bg.u_forward.value.copy(f), bg.u_right.value.copy(r), bg.u_up.value.copy(u);
    bg.u_tan_half.value = Math.tan((camera.fov * Math.PI) / 360);
    bg.u_resolution.value.set(width, height);
    renderer.render(scene, camera);
    ++state.frames;
    if (!state.ready && !state.error) {
      const px = new Uint8Array(4);
      gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px); // waits for the frame
      const err = gl.getError();
      if (err !== gl.NO_ERROR) return fail(`WebGL error ${err} while drawing the first frame`);
      state.firstFrameMs = performance.now();
      state.ready = true;
      status.textContent = `${records.count} probes, ${triangles} triangles, first frame at ${(state.firstFrameMs / 1000).toFixed(2)} s`;
      document.body.dataset.ready = '1';
    }
  }
  renderer.setAnimationLoop(frame);
  if (!fixed)
    window.addEventListener('resize', () => location.reload());
  document.getElementById('stats').textContent = `${records.count} probes in ${desc.levels.length} level(s); ${triangles} triangles`;
}

main().catch((e) => fail(e.message || String(e)));
