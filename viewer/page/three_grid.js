// The scene lit by three.js itself: the volume exported as three's LightProbeGrid (`tprobe view
// --three-grid`, export_three_grid: a dense SH L2 grid, docs/engines.md), its texture read by
// three's KTX2Loader and the surfaces drawn with MeshLambertMaterial, so that three's own shader
// takes every step from the stored coefficients to the pixel. Next to the page's own lighting
// (runtime_atlas.glsl) it shows what an engine's dense grid without a visibility test loses.
import * as THREE from 'three';
import { KTX2Loader } from 'three/addons/loaders/KTX2Loader.js';
import { LightProbeGridWebGL } from 'three/addons/lighting/LightProbeGridWebGL.js';
import { fetchJson } from './probes.js';

const SUB_VOLUMES = 7; // three's packing of 27 SH L2 floats, four to a texel

// The grid described by `url` (light_probe_grid.json), its texture loaded; throws an Error naming
// the file that is missing or does not match its descriptor.
export async function loadThreeGrid(url, renderer) {
  const desc = await fetchJson(url);
  if (desc.format !== 'tprobe-three-light-probe-grid') throw new Error(`${url}: not a tprobe three.js grid descriptor`);
  if (!(desc.version <= 1)) throw new Error(`${url}: version ${desc.version}; this page reads version 1`);
  const name = url.slice(0, url.lastIndexOf('/') + 1) + desc.texture.name;
  const loader = new KTX2Loader().detectSupport(renderer);
  const texture = await loader.loadAsync(name).catch((e) => {
    throw new Error(`${name}: ${e.message || e}`);
  });
  loader.dispose();
  const [nx, ny, nz] = desc.resolution, img = texture.image;
  if (!texture.isData3DTexture || img.width !== nx || img.height !== ny || img.depth !== SUB_VOLUMES * (nz + 2))
    throw new Error(`${name}: ${img.width} x ${img.height} x ${img.depth} texels; ${url} says a ${nx} x ${ny} x ${nz} grid`);
  texture.minFilter = texture.magFilter = THREE.LinearFilter;
  const grid = new LightProbeGridWebGL(desc.size[0], desc.size[1], desc.size[2], nx, ny, nz);
  grid.position.set(...desc.position);
  grid.updateBoundingBox();
  grid.texture = texture;
  grid.userData.intensity = desc.intensity; // stored = value / intensity
  grid.userData.descriptor = desc;
  return grid;
}

// A surface (viewer.js's surfaceOf) as three's Lambertian material: albedo (linear) or its map,
// and its emission, which setExposure scales with the lighting.
export function lambertMaterial(m) {
  const mat = new THREE.MeshLambertMaterial({ side: THREE.DoubleSide });
  mat.color.setRGB(m.albedo[0], m.albedo[1], m.albedo[2], THREE.LinearSRGBColorSpace);
  if (m.map) mat.map = m.map;
  mat.userData.emission = m.emission;
  return mat;
}

// The page's exposure applied to three's lighting: the grid's intensity and each emission.
export function setExposure(grid, materials, exposure) {
  grid.intensity = grid.userData.intensity * exposure;
  for (const mat of materials) {
    const e = mat.userData.emission;
    mat.emissive.setRGB(e[0] * exposure, e[1] * exposure, e[2] * exposure, THREE.LinearSRGBColorSpace);
  }
}
