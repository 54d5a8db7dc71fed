// Loads every texture of a tprobe KTX2 export with three.js, as a three.js application would, and
// prints what three made of it as one JSON array (tests/test_ktx2.cpp compares it with the files):
//   node ktx2_three.mjs DIR [SAMPLES]
// Each texture goes through three's KTX2 container parser (ktx-parse, bundled with three) and
// its KTX2Loader. The loader is initialised for a WebGL renderer with no compressed-texture
// extension (Node has no GPU; uncompressed textures need none). For textures the loader builds,
// SAMPLES texels (default 64), spread evenly, are printed as three holds them: half floats as
// their 16-bit patterns, floats as numbers.
import { KTX2Loader } from 'three/examples/jsm/loaders/KTX2Loader.js';
import { read } from 'three/examples/jsm/libs/ktx-parse.module.js';
import { readFileSync } from 'node:fs';

const dir = process.argv[2];
const samples = Number(process.argv[3] ?? 64);
const descriptor = JSON.parse(readFileSync(`${dir}/volume.json`, 'utf8'));
const loader = new KTX2Loader();
loader.detectSupport({ extensions: { has: () => false } });

const parse = (buffer) => new Promise((resolve, reject) => loader.parse(buffer, resolve, reject));
const out = [];
for (const t of descriptor.textures) {
  const bytes = readFileSync(`${dir}/${t.name}`);
  const buffer = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength);
  const c = read(new Uint8Array(buffer));
  const row = {
    name: t.name, vkFormat: c.vkFormat, width: c.pixelWidth, height: c.pixelHeight, depth: c.pixelDepth,
    levels: c.levels.length, colorModel: c.dataFormatDescriptor[0].colorModel, writer: c.keyValue.KTXwriter,
  };
  try {
    const tex = await parse(buffer.slice(0));
    const data = tex.image.data;
    const texels = [];
    const count = data.length / 4;
    for (let s = 0; s < samples; ++s) {
      const i = Math.floor((s * count) / samples);
      texels.push([i, Array.from(data.subarray(4 * i, 4 * i + 4))]);
    }
    row.three = {
      isData3DTexture: tex.isData3DTexture === true, type: tex.type, format: tex.format, colorSpace: tex.colorSpace,
      width: tex.image.width, height: tex.image.height, depth: tex.image.depth, length: data.length, texels,
    };
  } catch (e) {
    row.three = { error: String(e.message ?? e) };
  }
  out.push(row);
}
console.log(JSON.stringify(out));
