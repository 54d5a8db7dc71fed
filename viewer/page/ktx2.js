// A reader for the KTX 2.0 files tprobe exports (docs/ktx2.md): one level, one face, uncompressed
// or Zstandard-supercompressed (inflated by three's zstddec in zstd_worker.js, two workers taking
// files in turn). It checks what it relies on (identifier, format, extent, level bounds and size,
// the inflated size) and throws an Error naming the file otherwise, so a corrupt volume is a
// message, not a blank page.

const IDENTIFIER = [0xab, 0x4b, 0x54, 0x58, 0x20, 0x32, 0x30, 0xbb, 0x0d, 0x0a, 0x1a, 0x0a];

// VkFormat -> bytes per texel and the typed array its texels are read as.
export const KTX2_FORMATS = {
  97: { name: 'RGBA16F', bytes: 8, channels: 4, array: Uint16Array },
  109: { name: 'RGBA32F', bytes: 16, channels: 4, array: Float32Array },
  98: { name: 'R32UI', bytes: 4, channels: 1, array: Uint32Array },
  101: { name: 'RG32UI', bytes: 8, channels: 2, array: Uint32Array },
  107: { name: 'RGBA32UI', bytes: 16, channels: 4, array: Uint32Array },
};

const SUPERCOMPRESSION_ZSTD = 2;
const workers = [];
let nextJob = 0;
const jobs = new Map();
// The frame's bytes inflated to `size` (an ArrayBuffer; shorter where the frame is corrupt).
function inflate(frame, size) {
  if (!workers.length)
    for (let i = 0; i < 2; ++i) {
      const w = new Worker(new URL('./zstd_worker.js', import.meta.url), { type: 'module' });
      w.onmessage = ({ data }) => {
        const job = jobs.get(data.id);
        jobs.delete(data.id);
        if (data.error) job.reject(new Error(data.error));
        else job.resolve(data.bytes);
      };
      w.onerror = (e) => {
        for (const job of jobs.values()) job.reject(new Error(`zstd_worker.js: ${e.message || 'did not start'}`));
        jobs.clear();
      };
      workers.push(w);
    }
  const id = nextJob++;
  const bytes = frame.slice().buffer; // its own buffer, moved to the worker
  return new Promise((resolve, reject) => {
    jobs.set(id, { resolve, reject });
    workers[id % workers.length].postMessage({ id, bytes, size }, [bytes]);
  });
}

export async function parseKtx2(name, buffer) {
  const fail = (what) => {
    throw new Error(`${name}: ${what}`);
  };
  if (buffer.byteLength < 80 + 24) fail(`${buffer.byteLength} bytes, too short for a KTX 2.0 file`);
  const bytes = new Uint8Array(buffer);
  for (let i = 0; i < IDENTIFIER.length; ++i)
    if (bytes[i] !== IDENTIFIER[i]) fail('not a KTX 2.0 file (its identifier is wrong)');
  const view = new DataView(buffer);
  const u32 = (o) => view.getUint32(o, true);
  const u64 = (o) => {
    const hi = view.getUint32(o + 4, true);
    if (hi !== 0) fail('an offset or size beyond 4 GiB');
    return view.getUint32(o, true);
  };
  const vkFormat = u32(12), width = u32(20), height = u32(24), depth = u32(28);
  const layers = u32(32), faces = u32(36), levels = u32(40), supercompression = u32(44);
  const format = KTX2_FORMATS[vkFormat];
  if (!format) fail(`VkFormat ${vkFormat} is not one tprobe exports (97, 98, 101, 107, 109)`);
  if (layers !== 0 || faces !== 1 || levels > 1) fail('expected one level, one face and no array layers');
  if (supercompression !== 0 && supercompression !== SUPERCOMPRESSION_ZSTD)
    fail(`supercompression scheme ${supercompression}; expected none (0) or Zstandard (2)`);
  if (width === 0 || height === 0) fail('an empty extent');
  const offset = u64(80), length = u64(88), inflated = u64(96);
  const texels = width * height * Math.max(depth, 1), need = texels * format.bytes;
  const extent = `${width} x ${height} x ${Math.max(depth, 1)} ${format.name} texels need ${need}`;
  if (offset + length > buffer.byteLength) fail('level 0 lies outside the file');
  if (supercompression === SUPERCOMPRESSION_ZSTD) {
    if (inflated !== need) fail(`level 0 inflates to ${inflated} bytes; ${extent}`);
    if (need > 0x7fffffff) fail(`level 0 inflates to ${need} bytes, more than this page can hold`);
    const bytes = await inflate(new Uint8Array(buffer, offset, length), need).catch((e) => fail(`level 0 cannot be inflated (${e.message})`));
    // zstddec returns what ZSTD_decompress wrote: anything short of the level is a corrupt frame.
    if (bytes.byteLength !== need) fail(`level 0's Zstandard data are corrupt (they inflate to ${bytes.byteLength} of ${need} bytes)`);
    return { vkFormat, format, width, height, depth: Math.max(depth, 1), data: new format.array(bytes, 0, need / format.array.BYTES_PER_ELEMENT) };
  }
  if (length !== need) fail(`level 0 holds ${length} bytes; ${extent}`);
  // A view, not a copy: KTX 2.0 aligns a level to its texel size (and to 4 bytes).
  if (offset % format.array.BYTES_PER_ELEMENT !== 0) fail(`level 0 at byte ${offset} is not aligned to its ${format.name} texels`);
  const data = new format.array(buffer, offset, length / format.array.BYTES_PER_ELEMENT);
  return { vkFormat, format, width, height, depth: Math.max(depth, 1), data };
}
