// Loads tprobe's viewer in Debian's Chromium, headless (WebGL2 on SwiftShader), once per shot,
// waits for its ready (or error) flag and screenshots the canvas. Used by tests/test_viewer.cpp
// and bench/bench_viewer.sh.
//   node viewer_shots.mjs SITE OUT_DIR SHOTS_JSON
// SITE is a URL (a running `tprobe view`) or a folder (`tprobe view --out`), served here on a
// free loopback port. SHOTS_JSON: [{"name": "front", "query": "camera=front&width=160&height=160",
// "pick": [x, y], "spheres": true, "ktx2": [FILES of the site], "site": FOLDER (this shot's own)}]. Prints one JSON array:
// per shot ready, error, the status line, the first frame's time since navigation (ms), the picked record, the spheres
// drawn (centres, levels, valid flags), what three's KTX2Loader made of the files, and every request that left the site.
import { chromium } from 'playwright-core';
import http from 'node:http';
import fs from 'node:fs';
import path from 'node:path';

const [site, outDir, shotsJson] = process.argv.slice(2);
const shots = JSON.parse(shotsJson);

const TYPES = { '.html': 'text/html', '.js': 'text/javascript', '.json': 'application/json', '.css': 'text/css', '.glsl': 'text/plain' };
async function serveFolder(root) {
  const server = http.createServer((req, res) => {
    const rel = decodeURIComponent(new URL(req.url, 'http://x').pathname);
    const file = path.join(root, rel.endsWith('/') ? rel + 'index.html' : rel);
    if (!file.startsWith(path.resolve(root)) || !fs.existsSync(file) || !fs.statSync(file).isFile()) {
      res.writeHead(404).end('not found');
      return;
    }
    res.writeHead(200, { 'Content-Type': TYPES[path.extname(file)] || 'application/octet-stream' });
    fs.createReadStream(file).pipe(res);
  });
  await new Promise((ok) => server.listen(0, '127.0.0.1', ok));
  return { server, url: `http://127.0.0.1:${server.address().port}/` };
}

// SITE, and any shot's own "site" (a folder), each served once.
const servers = new Map();
async function baseOf(where) {
  if (/^https?:/.test(where)) return where;
  const root = path.resolve(where);
  if (!servers.has(root)) servers.set(root, await serveFolder(root));
  return servers.get(root).url;
}
const browser = await chromium.launch({
  executablePath: process.env.TPROBE_CHROMIUM || '/usr/bin/chromium',
  args: ['--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--ignore-gpu-blocklist', '--no-sandbox'],
});
const results = [];
for (const shot of shots) {
  const base = await baseOf(shot.site || site), origin = new URL(base).origin;
  const q = new URLSearchParams(shot.query || '');
  const viewport = { width: +(q.get('width') || 640), height: +(q.get('height') || 480) };
  const page = await browser.newPage({ viewport, deviceScaleFactor: 1 });
  const offsite = [], logs = [];
  // Nothing may leave the site: such requests are recorded and refused.
  await page.route('**/*', (route) => {
    const u = route.request().url();
    if (u.startsWith(origin)) return route.continue();
    offsite.push(u);
    return route.abort();
  });
  page.on('console', (m) => logs.push(`${m.type()}: ${m.text()}`));
  page.on('pageerror', (e) => logs.push(`pageerror: ${e.message}`));
  const started = Date.now();
  await page.goto(base + (shot.query ? '?' + shot.query : ''));
  let state;
  try {
    await page.waitForFunction(() => window.tprobeViewer && (window.tprobeViewer.ready || window.tprobeViewer.error), null, {
      timeout: shot.timeout_ms || 120000,
    });
    state = await page.evaluate(() => ({
      ready: window.tprobeViewer.ready,
      error: window.tprobeViewer.error,
      firstFrameMs: window.tprobeViewer.firstFrameMs,
      spheresDrawn: window.tprobeViewer.spheresDrawn,
      timings: window.tprobeViewer.timings,
      status: document.getElementById('status').textContent,
      statusShown: getComputedStyle(document.getElementById('status')).display !== 'none',
    }));
  } catch (e) {
    state = { ready: false, error: `no ready or error flag: ${e.message}`, status: await page.evaluate(() => document.getElementById('status')?.textContent) };
  }
  state.wallMs = Date.now() - started;
  if (state.ready) {
    if (shot.pick) state.picked = await page.evaluate(([x, y]) => window.tprobeViewer.pickAt(x, y), shot.pick);
    if (shot.spheres) state.spheres = await page.evaluate(() => (window.tprobeViewer.sphereData ? window.tprobeViewer.sphereData() : null));
    // three.js's KTX2Loader in the page, on files of the site: what it built, and an FNV-1a 32 of
    // the texel bytes it holds.
    if (shot.ktx2)
      state.ktx2 = await page.evaluate(async (names) => {
        const { KTX2Loader } = await import('three/addons/loaders/KTX2Loader.js');
        const THREE = await import('three');
        const loader = new KTX2Loader().detectSupport(new THREE.WebGLRenderer());
        const out = [];
        for (const name of names) {
          try {
            const t = await loader.loadAsync(name);
            const d = t.image.data, bytes = new Uint8Array(d.buffer, d.byteOffset, d.byteLength);
            let h = 0x811c9dc5;
            for (let i = 0; i < bytes.length; ++i) h = Math.imul(h ^ bytes[i], 0x01000193) >>> 0;
            out.push({ name, isData3DTexture: t.isData3DTexture === true, type: t.type, format: t.format, width: t.image.width,
              height: t.image.height, depth: t.image.depth, bytes: bytes.length, fnv1a32: h });
          } catch (e) {
            out.push({ name, error: String(e.message || e) });
          }
        }
        return out;
      }, shot.ktx2);
    await page.locator('#view').screenshot({ path: path.join(outDir, `${shot.name}.png`) });
  }
  if (shot.full) await page.screenshot({ path: path.join(outDir, `${shot.name}-page.png`) });
  results.push({ name: shot.name, ...state, offsite, logs });
  await page.close();
}
await browser.close();
for (const { server } of servers.values()) server.close();
console.log(JSON.stringify(results));
