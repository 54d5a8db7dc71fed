// The probe volume as WebGL2 resources: the KTX2 export's 3D textures (docs/ktx2.md), the
// indirection and visibility words as 2D integer textures (WebGL2 has no storage buffers;
// atlas_webgl.glsl reads them), the atlas header as a uniform array, and every probe's record
// (probes.bin, viewer.hpp) for the spheres and the picker.
import * as THREE from 'three';
import { parseKtx2 } from './ktx2.js';

export const WORDS_PER_ROW = 4096; // atlas_webgl.glsl's TPROBE_WEBGL_ROW
const RECORD_FLOATS = 12; // kViewerProbeStride / 4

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

export async function loadProbes(base, descriptorName) {
  const dir = descriptorName.includes('/') ? descriptorName.slice(0, descriptorName.lastIndexOf('/') + 1) : '';
  const desc = await fetchJson(base + descriptorName);
  if (desc.format !== 'tprobe-ktx2') throw new Error(`${descriptorName}: not a tprobe KTX2 descriptor`);
  if (!(desc.version <= 1)) throw new Error(`${descriptorName}: descriptor version ${desc.version}; this page reads version 1`);
  const byName = {};
  for (const t of desc.textures) byName[t.name.replace(/\.ktx2$/, '')] = t;
  const need = ['irradiance_0', 'irradiance_1', 'probes'];
  for (const n of need) if (!byName[n]) throw new Error(`${descriptorName}: names no ${n}.ktx2`);
  const load = async (n) => parseKtx2(dir + n + '.ktx2', await fetchBytes(base + dir + n + '.ktx2'));
  const textures = {};
  for (const n of Object.keys(byName)) {
    if (n.startsWith('indirection_')) continue;
    const k = await load(n);
    const e = desc.atlas_extent;
    if (k.width !== e[0] || k.height !== e[1] || k.depth !== e[2])
      throw new Error(`${dir}${n}.ktx2: extent ${k.width} x ${k.height} x ${k.depth}; volume.json says ${e.join(' x ')}`);
    textures[n] = texture3d(k, n);
  }
  // The indirection section: every level's entries, from entry 0, as the header's indirection_first counts them.
  const parts = [];
  for (const level of desc.levels) {
    const k = await load(level.indirection.replace(/\.ktx2$/, ''));
    const b = level.bricks;
    if (k.width !== b[0] || k.height !== b[1] || k.depth !== b[2]) throw new Error(`${dir}${level.indirection}: extent differs from volume.json's`);
    parts.push(k.data);
  }
  const entries = parts.reduce((n, p) => n + p.length, 0);
  const indirection = new Uint32Array(entries);
  let at = 0;
  for (const p of parts) indirection.set(p, at), (at += p.length);

  const header = new Uint32Array(await fetchBytes(base + dir + desc.header.name));
  if (header.length !== 128) throw new Error(`${dir}${desc.header.name}: ${header.length * 4} bytes; expected 512`);
  for (let l = 0, first = 0; l < desc.levels.length; ++l) {
    const w = 42 + 8 * l, count = header[w + 3] * header[w + 4] * header[w + 5];
    if (header[w + 6] !== first) throw new Error(`${dir}${desc.header.name}: level ${l}'s indirection does not follow the ones before it`);
    first += count;
  }
  const vis = await fetchBytes(base + dir + desc.visibility.name);
  if (vis.byteLength !== desc.visibility.entries * desc.visibility.stride)
    throw new Error(`${dir}${desc.visibility.name}: ${vis.byteLength} bytes; volume.json says ${desc.visibility.entries} entries of ${desc.visibility.stride}`);
  return {
    descriptor: desc,
    header,
    textures,
    indirection: wordTexture(indirection, 'indirection'),
    visibility: wordTexture(new Uint32Array(vis), 'visibility'),
    hasSh1: !!textures.sh1_0,
    hasTl2: !!textures.tl2_0,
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
