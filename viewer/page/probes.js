// The probe volume as WebGL2 resources: the KTX2 export's 3D textures (docs/ktx2.md), the
// indirection and visibility words as 2D integer textures (WebGL2 has no storage buffers;
// atlas_webgl.glsl reads them), the atlas header as a uniform array, and every probe's record
// (probes.bin, viewer.hpp) for the spheres and the picker.
import * as THREE from 'three';
import { KTX2_FORMATS, parseKtx2 } from './ktx2.js';

// Layout constants, each checked against its source by tests/test_viewer.cpp.
export const WORDS_PER_ROW = 4096; // atlas_webgl.glsl's TPROBE_WEBGL_ROW
export const ATLAS_H_SPACING = 11; // TPROBE_ATLAS_H_SPACING
export const ATLAS_H_LEVELS = 12; // TPROBE_ATLAS_H_LEVELS
export const ATLAS_H_LEVEL_RATIO = 13; // TPROBE_ATLAS_H_LEVEL_RATIO
export const ATLAS_H_BRICK_SIZE = 14; // TPROBE_ATLAS_H_BRICK_SIZE
export const ATLAS_H_LEVEL = 42; // runtime_atlas.glsl's TPROBE_ATLAS_H_LEVEL: AtlasLevel[0]'s first word
export const ATLAS_H_LEVEL_WORDS = 8; // TPROBE_ATLAS_H_LEVEL_WORDS: origin[3], bricks[3], indirection_first, reserved
export const ATLAS_HEADER_WORDS = 128; // sizeof(AtlasHeader) / 4
export const RECORD_FLOATS = 12; // kViewerProbeStride / 4

async function fetchBytes(url) {
  let response;
  try {
    response = await fetch(url);
  } catch (e) {
    throw new Error(`${url}: cannot be fetched (${e.message})`);
  }
  if (!response.ok) throw new Error(`${url}: the server answered ${response.status} ${response.statusText}`);
  return response.arrayBuffer();
}

export async function fetchJson(url) {
  const text = new TextDecoder().decode(await fetchBytes(url));
  try {
    return JSON.parse(text);
  } catch (e) {
    throw new Error(`${url}: not valid JSON (${e.message})`);
  }
}

function texture3d(ktx, name) {
  const f = ktx.format;
  let tex;
  if (f.name === 'RGBA16F' || f.name === 'RGBA32F') {
    tex = new THREE.Data3DTexture(ktx.data, ktx.width, ktx.height, ktx.depth);
    tex.format = THREE.RGBAFormat;
    tex.type = f.name === 'RGBA16F' ? THREE.HalfFloatType : THREE.FloatType;
    tex.internalFormat = f.name === 'RGBA16F' ? 'RGBA16F' : 'RGBA32F';
  } else {
    tex = new THREE.Data3DTexture(ktx.data, ktx.width, ktx.height, ktx.depth);
    tex.format = f.channels === 1 ? THREE.RedIntegerFormat : f.channels === 2 ? THREE.RGIntegerFormat : THREE.RGBAIntegerFormat;
    tex.type = THREE.UnsignedIntType;
    tex.internalFormat = f.name;
  }
  tex.name = name;
  tex.minFilter = tex.magFilter = THREE.NearestFilter;
  tex.generateMipmaps = false;
  tex.unpackAlignment = 1;
  tex.needsUpdate = true;
  return tex;
}

// One texel of zeros in RG32UI (VkFormat 101) or RGBA32UI (107).
function placeholderTexture(vkFormat) {
  const format = KTX2_FORMATS[vkFormat];
  return texture3d({ format, data: new Uint32Array(format.channels), width: 1, height: 1, depth: 1 }, `placeholder ${format.name}`);
}

// uint32 words as an R32UI 2D texture of WORDS_PER_ROW columns.
function wordTexture(words, name) {
  const rows = Math.max(1, Math.ceil(words.length / WORDS_PER_ROW));
  const data = new Uint32Array(rows * WORDS_PER_ROW);
  data.set(words);
  const tex = new THREE.DataTexture(data, WORDS_PER_ROW, rows, THREE.RedIntegerFormat, THREE.UnsignedIntType);
  tex.internalFormat = 'R32UI';
  tex.name = name;
  tex.minFilter = tex.magFilter = THREE.NearestFilter;
  tex.generateMipmaps = false;
  tex.needsUpdate = true;
  return tex;
}

// `uploaded(texture)` is called for each 3D texture as soon as it is made (the page uploads it then).
// `withTl2(descriptor)`: whether the first frame decodes tl2, whose arrays are then fetched with
// the rest (loadTl2 returns them) rather than when asked for.
export async function loadProbes(base, descriptorName, uploaded = () => {}, withTl2 = () => false) {
  const dir = descriptorName.includes('/') ? descriptorName.slice(0, descriptorName.lastIndexOf('/') + 1) : '';
  const desc = await fetchJson(base + descriptorName);
  if (desc.format !== 'tprobe-ktx2') throw new Error(`${descriptorName}: not a tprobe KTX2 descriptor`);
  if (!(desc.version <= 1)) throw new Error(`${descriptorName}: descriptor version ${desc.version}; this page reads version 1`);
  const byName = {};
  for (const t of desc.textures) byName[t.name.replace(/\.ktx2$/, '')] = t;
  const need = ['irradiance_0', 'irradiance_1', 'probes'];
  for (const n of need) if (!byName[n]) throw new Error(`${descriptorName}: names no ${n}.ktx2`);
  const load = async (n) => parseKtx2(dir + n + '.ktx2', await fetchBytes(base + dir + n + '.ktx2'));
  const atlasTexture = async (n) => {
    const k = await load(n), e = desc.atlas_extent;
    if (k.width !== e[0] || k.height !== e[1] || k.depth !== e[2])
      throw new Error(`${dir}${n}.ktx2: extent ${k.width} x ${k.height} x ${k.depth}; volume.json says ${e.join(' x ')}`);
    const t = texture3d(k, n);
    uploaded(t);
    return t;
  };
  // Everything the lookup reads, fetched at once; SH L1's and tl2's arrays (half of a large
  // volume's bytes) only when a decode asks for them (loadSh1, loadTl2).
  // The light-group layers' textures (layerG_*) are not shown: the page lights with their sum.
  const names = Object.keys(byName).filter(
    (n) => !n.startsWith('indirection_') && !n.startsWith('sh1_') && !n.startsWith('tl2_') && !n.startsWith('layer'),
  );
  const indirectionParts = Promise.all(
    desc.levels.map(async (level) => {
      const k = await load(level.indirection.replace(/\.ktx2$/, ''));
      const b = level.bricks;
      if (k.width !== b[0] || k.height !== b[1] || k.depth !== b[2]) throw new Error(`${dir}${level.indirection}: extent differs from volume.json's`);
      return k.data;
    }),
  );
  const hasTl2 = !!byName.tl2_0 && !!byName.tl2_1;
  let tl2 = null;
  const loadTl2 = () => (tl2 = tl2 || Promise.all(['tl2_0', 'tl2_1'].map(atlasTexture)));
  if (hasTl2 && withTl2(desc)) loadTl2().catch(() => {}); // its error surfaces where it is awaited
  const [loaded, parts, headerBytes, vis] = await Promise.all([
    Promise.all(names.map(atlasTexture)),
    indirectionParts,
    fetchBytes(base + dir + desc.header.name),
    fetchBytes(base + dir + desc.visibility.name),
  ]);
  const textures = {};
  names.forEach((n, i) => (textures[n] = loaded[i]));
  const entries = parts.reduce((n, p) => n + p.length, 0);
  const indirection = new Uint32Array(entries);
  let at = 0;
  for (const p of parts) indirection.set(p, at), (at += p.length);

  if (headerBytes.byteLength !== 4 * ATLAS_HEADER_WORDS)
    throw new Error(`${dir}${desc.header.name}: ${headerBytes.byteLength} bytes; expected ${4 * ATLAS_HEADER_WORDS}`);
  const header = new Uint32Array(headerBytes);
  for (let l = 0, first = 0; l < desc.levels.length; ++l) {
    const w = ATLAS_H_LEVEL + ATLAS_H_LEVEL_WORDS * l, count = header[w + 3] * header[w + 4] * header[w + 5];
    if (header[w + 6] !== first) throw new Error(`${dir}${desc.header.name}: level ${l}'s indirection does not follow the ones before it`);
    first += count;
  }
  if (vis.byteLength !== desc.visibility.entries * desc.visibility.stride)
    throw new Error(`${dir}${desc.visibility.name}: ${vis.byteLength} bytes; volume.json says ${desc.visibility.entries} entries of ${desc.visibility.stride}`);
  return {
    descriptor: desc,
    header,
    textures,
    indirection: wordTexture(indirection, 'indirection'),
    indirectionWords: indirection,
    visibility: wordTexture(new Uint32Array(vis), 'visibility'),
    hasSh1: !!byName.sh1_0,
    hasTl2,
    // SH L1's three arrays and tl2's two, fetched the first time the page shows that rung.
    loadSh1: () => Promise.all(['sh1_0', 'sh1_1', 'sh1_2'].map(atlasTexture)),
    loadTl2,
    // What tl2's samplers hold until then: WebGL2 checks every sampler's texture type at each draw,
    // read or not.
    tl2Placeholders: [placeholderTexture(107), placeholderTexture(101)],
  };
}

// probes.bin: N records of 12 words (viewer.hpp): position, T-vector, variance as float32, then
// samples and flags as uint32.
export async function loadRecords(base, info) {
  const buffer = await fetchBytes(base + info.name);
  if (info.stride !== RECORD_FLOATS * 4 || buffer.byteLength !== info.count * info.stride)
    throw new Error(`${info.name}: ${buffer.byteLength} bytes; viewer.json says ${info.count} records of ${info.stride}`);
  const f = new Float32Array(buffer), u = new Uint32Array(buffer);
  return {
    count: info.count,
    record(i) {
      const o = i * RECORD_FLOATS;
      const flags = u[o + 11];
      return {
        index: i,
        position: [f[o], f[o + 1], f[o + 2]],
        v: [f[o + 3], f[o + 4], f[o + 5]],
        Y: f[o + 6], Co: f[o + 7], Cg: f[o + 8],
        variance: f[o + 9],
        samples: u[o + 10],
        valid: (flags & 1) !== 0, relocated: (flags & 2) !== 0, filled: (flags & 4) !== 0, refined: (flags & 8) !== 0,
        level: (flags >> 8) & 255,
      };
    },
    floats: f,
    words: u,
  };
}
