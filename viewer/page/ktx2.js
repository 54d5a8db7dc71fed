// A reader for the uncompressed KTX 2.0 files tprobe exports (docs/ktx2.md): one level, one face,
// no supercompression. It checks what it relies on (identifier, format, extent, level bounds and
// size) and throws an Error naming the file otherwise, so a corrupt volume is a message, not a
// blank page.

const IDENTIFIER = [0xab, 0x4b, 0x54, 0x58, 0x20, 0x32, 0x30, 0xbb, 0x0d, 0x0a, 0x1a, 0x0a];

// VkFormat -> bytes per texel and the typed array its texels are read as.
export const KTX2_FORMATS = {
  97: { name: 'RGBA16F', bytes: 8, channels: 4, array: Uint16Array },
  109: { name: 'RGBA32F', bytes: 16, channels: 4, array: Float32Array },
  98: { name: 'R32UI', bytes: 4, channels: 1, array: Uint32Array },
  101: { name: 'RG32UI', bytes: 8, channels: 2, array: Uint32Array },
  107: { name: 'RGBA32UI', bytes: 16, channels: 4, array: Uint32Array },
};

export function parseKtx2(name, buffer) {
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
  if (supercompression !== 0) fail(`supercompression scheme ${supercompression}; expected none (0)`);
  if (width === 0 || height === 0) fail('an empty extent');
  const offset = u64(80), length = u64(88);
  const texels = width * height * Math.max(depth, 1);
  if (length !== texels * format.bytes) fail(`level 0 holds ${length} bytes; ${width} x ${height} x ${Math.max(depth, 1)} ${format.name} texels need ${texels * format.bytes}`);
  if (offset + length > buffer.byteLength) fail('level 0 lies outside the file');
  // A view, not a copy: KTX 2.0 aligns a level to its texel size (and to 4 bytes).
  if (offset % format.array.BYTES_PER_ELEMENT !== 0) fail(`level 0 at byte ${offset} is not aligned to its ${format.name} texels`);
  const data = new format.array(buffer, offset, length / format.array.BYTES_PER_ELEMENT);
  return { vkFormat, format, width, height, depth: Math.max(depth, 1), data };
}
