// Inflates Zstandard-supercompressed KTX2 levels off the page's main thread (ktx2.js), so that a
// large volume's textures are inflated while the main thread uploads the ones before them.
// Message in: { id, bytes (ArrayBuffer of the frame), size (its inflated size) }; out: { id, bytes }
// (the inflated ArrayBuffer, shorter than `size` where the frame is corrupt) or { id, error }.
// Workers do not see the page's import map: the path is the folder's own.
import { ZSTDDecoder } from './three/examples/jsm/libs/zstddec.module.js';

const decoder = new ZSTDDecoder();
const ready = decoder.init();
self.onmessage = async ({ data: { id, bytes, size } }) => {
  try {
    await ready;
    const out = decoder.decode(new Uint8Array(bytes), size);
    self.postMessage({ id, bytes: out.buffer }, [out.buffer]);
  } catch (e) {
    self.postMessage({ id, error: String(e.message || e) });
  }
};
