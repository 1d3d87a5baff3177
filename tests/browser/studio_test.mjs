// The studio in a real browser (Debian's chromium, headless, driven by playwright-core): open the
// page, load the example, move a slider and see the relief change, paint a raise stroke and check
// the relief rose under it and stayed put far from it, undo it exactly, download a closed STL.
//
//   node studio_test.mjs --cli build/basrelief --modules build/web/node_modules
//        [--chromium /usr/bin/chromium] [--screenshots docs/] [--latency IMAGE.png [--strokes N]]
//
// Exit 0 passed, 1 failed, 77 skipped (no chromium or no playwright-core). --screenshots writes
// the README's pictures; --latency measures the time from the end of a stroke to the updated
// relief on screen on IMAGE (a measurement, printed, not asserted: speed goals are benchmarks).
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { pathToFileURL } from 'node:url';

const args = Object.fromEntries(
  process.argv.slice(2).reduce((pairs, a, i, all) => (a.startsWith('--') ? [...pairs, [a.slice(2), all[i + 1]]] : pairs), []),
);
const chromiumPath = args.chromium ?? '/usr/bin/chromium';
const modules = args.modules;
if (!fs.existsSync(chromiumPath) || !modules || !fs.existsSync(path.join(modules, 'playwright-core'))) {
  console.log(`skipped: needs ${chromiumPath} and playwright-core under --modules (npm ci in web/)`);
  process.exit(77);
}
const { chromium } = await import(pathToFileURL(path.join(modules, 'playwright-core', 'index.mjs')).href);

let failures = 0;
function check(ok, what) {
  console.log(`${ok ? 'ok  ' : 'FAIL'} ${what}`);
  if (!ok) failures++;
}

// ------------------------------------------------------------------ the server
function startStudio(extra = []) {
  return new Promise((resolve, reject) => {
    const child = spawn(args.cli, ['studio', '--port', '0', ...extra], { stdio: ['ignore', 'pipe', 'inherit'] });
    let out = '';
    child.stdout.on('data', (d) => {
      out += d;
      const m = out.match(/http:\/\/[^\s]+/);
      if (m) resolve({ child, url: m[0] });
    });
    child.on('exit', (code) => reject(new Error(`studio exited (${code}) before printing its URL`)));
  });
}

// GET with one retry: a kept-alive connection the server closed just as a request went out
// fails in Node's fetch without a retry of its own.
async function get(address) {
  try {
    return await fetch(address);
  } catch (e) {
    return await fetch(address);
  }
}

// The relief binary ("BRR1"): vertices (x, y, z) as floats.
async function relief(url, id) {
  const buffer = await (await get(`${url}api/session/${id}/relief`)).arrayBuffer();
  const nv = new Uint32Array(buffer, 4, 1)[0];
  return { bytes: Buffer.from(buffer), vertices: new Float32Array(buffer.slice(12, 12 + 12 * nv)) };
}

// Binary STL closed: vertices joined by their exact coordinates, every directed edge used once and
// its reverse once (a closed, consistently oriented surface).
function stlIsClosed(buffer) {
  const n = buffer.readUInt32LE(80);
  if (buffer.length !== 84 + 50 * n || n === 0) return false;
  const ids = new Map();
  const id = (o) => {
    const key = `${buffer.readFloatLE(o)},${buffer.readFloatLE(o + 4)},${buffer.readFloatLE(o + 8)}`;
    if (!ids.has(key)) ids.set(key, ids.size);
    return ids.get(key);
  };
  const edges = new Map();
  for (let f = 0; f < n; f++) {
    const o = 84 + 50 * f + 12;
    const v = [id(o), id(o + 12), id(o + 24)];
    for (let k = 0; k < 3; k++) {
      const key = `${v[k]}>${v[(k + 1) % 3]}`;
      edges.set(key, (edges.get(key) ?? 0) + 1);
    }
  }
  for (const [key, count] of edges) {
    const [a, b] = key.split('>');
    if (count !== 1 || edges.get(`${b}>${a}`) !== 1) return false;
  }
  return true;
}

// ------------------------------------------------------------------ the browser
const profile = fs.mkdtempSync(path.join(os.tmpdir(), 'basrelief-chromium-'));
const context = await chromium.launchPersistentContext(profile, {
  executablePath: chromiumPath,
  headless: true,
  viewport: { width: 1440, height: args.screenshots ? 1000 : 800 },
  acceptDownloads: true,
  // Without the background-networking switches Chromium keeps calling home, which a closed
  // network answers slowly; no proxy: the studio is on loopback.
  args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
    '--disable-component-update', '--disable-sync', '--no-proxy-server'],
});
const { child, url } = await startStudio();
const page = context.pages()[0] ?? (await context.newPage());
page.on('pageerror', (e) => check(false, `page error: ${e.message}`));

const version = () => page.evaluate(() => window.studio.reliefVersion);
// Waits until the page has shown a relief newer than `after` and has nothing queued.
async function settled(after) {
  await page.waitForFunction((v) => window.studio.reliefVersion > v && window.studio.busy === 0, after, { timeout: 30000 });
}
async function setRange(selector, value) {
  await page.evaluate(([s, v]) => {
    const input = document.querySelector(s);
    input.value = v;
    input.dispatchEvent(new Event('input'));
    input.dispatchEvent(new Event('change'));
  }, [selector, String(value)]);
}
// Drags the brush from image pixel a to b (image coordinates, y down).
async function paint(a, b, steps = 12) {
  const box = await page.locator('#overlay').boundingBox();
  const size = await page.evaluate(() => [document.getElementById('overlay').width, document.getElementById('overlay').height]);
  const at = ([x, y]) => [box.x + (x * box.width) / size[0], box.y + (y * box.height) / size[1]];
  await page.mouse.move(...at(a));
  await page.mouse.down();
  for (let i = 1; i <= steps; i++) await page.mouse.move(...at([a[0] + ((b[0] - a[0]) * i) / steps, a[1] + ((b[1] - a[1]) * i) / steps]));
  await page.mouse.up();
}

try {
  const started = Date.now();
  await page.goto(url);
  await page.waitForFunction(() => window.studio?.ready);
  if (args.latency) {
    // ---------------------------------------------------------- latency on a given image
    const bytes = fs.readFileSync(args.latency);
    let v = await version();
    await page.evaluate(async (data) => {
      const file = new File([new Uint8Array(data)], 'input.png');
      const dt = new DataTransfer();
      dt.items.add(file);
      const input = document.getElementById('load-image');
      input.files = dt.files;
      input.dispatchEvent(new Event('change'));
    }, [...bytes]);
    await settled(v);
    const f = await page.evaluate(() => window.studio.figures);
    console.log(`image ${f.width} x ${f.height}, mesh ${f.params.mesh} k = ${f.params.k}: ${f.facets} facets`);
    const strokes = Number(args.strokes ?? 10);
    for (let i = 0; i < strokes; i++) {
      v = await version();
      const y = 200 + ((i * 61) % 600);
      await paint([300, y], [700, y + 40], 8);
      await settled(v);
    }
    const latencies = await page.evaluate(() => window.studio.latencies);
    const sorted = [...latencies].sort((a, b) => a - b);
    const median = sorted[Math.floor(sorted.length / 2)];
    console.log(`stroke end -> relief on screen: median ${median.toFixed(0)} ms, min ${sorted[0].toFixed(0)}, max ${sorted[sorted.length - 1].toFixed(0)} ms over ${sorted.length} strokes`);
    const phases = await page.evaluate(() => window.studio.phases);
    const mid = (key) => [...phases.map((p) => p[key])].sort((a, b) => a - b)[Math.floor(phases.length / 2)].toFixed(0);
    console.log(`medians: server update ${mid('update')} ms, rest of the request ${mid('request')} ms, downloads ${mid('fetch')} ms, drawing ${mid('draw')} ms`);
    console.log(JSON.stringify({ latencies_ms: latencies.map((x) => Math.round(x)), median_ms: Math.round(median) }));
  } else {
    // ---------------------------------------------------------- the issue's list
    let v = await version();
    await page.click('#load-example');
    await settled(v);
    let f = await page.evaluate(() => window.studio.figures);
    check(f.width === 256 && f.facets > 0, `example loaded: ${f.width} x ${f.height}, ${f.facets} facets`);
    const id = await page.evaluate(() => window.studio.id);

    // A slider moves the relief: the view's pixels and the relief's heights change.
    const shot1 = await page.locator('#view').screenshot();
    const relief1 = await relief(url, id);
    v = await version();
    await setRange('#p-delta', 40);
    await settled(v);
    const shot2 = await page.locator('#view').screenshot();
    const relief2 = await relief(url, id);
    f = await page.evaluate(() => window.studio.figures);
    check(f.params.delta === 40, 'the delta slider reached the session');
    check(!relief1.bytes.equals(relief2.bytes), 'moving the slider changed the relief');
    check(!shot1.equals(shot2), 'and what the view shows');

    // The full grid, so that a stroke is seen at full resolution (an adaptive mesh keeps its
    // triangles until a remesh).
    v = await version();
    await page.selectOption('#p-mesh', 'full');
    await settled(v);
    f = await page.evaluate(() => window.studio.figures);
    check(f.params.mesh === 'full', 'mesh mode: full');
    const before = await relief(url, id);

    // A raise stroke across the middle.
    await page.check('input[name=brush][value=raise]');
    await setRange('#brush-radius', 20);
    await setRange('#brush-strength', 0.4);
    v = await version();
    await paint([110, 128], [146, 128]);
    await settled(v);
    f = await page.evaluate(() => window.studio.figures);
    const after = await relief(url, id);
    const s = f.xy_scale, range = f.z_max - f.z_min;
    let rise = 0, far = 0;
    for (let k = 0; k < before.vertices.length; k += 3) {
      const col = before.vertices[k] / s - 0.5, row = f.height - before.vertices[k + 1] / s - 0.5;
      const d = Math.hypot(Math.max(0, Math.abs(col - 128) - 18), row - 128);
      const dz = after.vertices[k + 2] - before.vertices[k + 2];
      if (d < 4) rise = Math.max(rise, dz);
      if (d > 80) far = Math.max(far, Math.abs(dz));
    }
    check(f.undo === 1, 'the stroke is on the undo stack');
    check(rise > 0.1 * 0.4 * 20 * f.z_scale, `the relief rose under the stroke (${rise.toFixed(3)} ${f.units})`);
    check(far <= 1e-6 * range, `and stayed within 1e-6 of its height range far from it (${far.toExponential(2)} vs range ${range.toFixed(3)})`);
    const latency = await page.evaluate(() => window.studio.latencies.at(-1));
    console.log(`     stroke end -> relief on screen: ${latency.toFixed(0)} ms (256 x 256, full grid)`);

    // Undo restores it exactly; redo brings the stroke back.
    v = await version();
    await page.click('#undo');
    await settled(v);
    check((await relief(url, id)).bytes.equals(before.bytes), 'undo restored the relief exactly');
    v = await version();
    await page.keyboard.press('Control+Shift+Z');
    await settled(v);
    check((await relief(url, id)).bytes.equals(after.bytes), 'redo (Ctrl+Shift+Z) brought the stroke back');

    // The heat map of the appearance error.
    await page.check('#heatmap');
    await page.waitForFunction(() => window.studio.appearance && window.studio.busy === 0);
    const appearance = await page.evaluate(() => window.studio.appearance);
    check(appearance.mean_deg > 0 && appearance.mean_deg < 45, `appearance error shown: ${appearance.mean_deg.toFixed(2)} deg mean`);

    if (args.screenshots) {
      await page.locator('#view-oblique').click();
      await page.screenshot({ path: path.join(args.screenshots, 'studio.png') });
    }

    // A solid, downloaded as STL: closed.
    v = await version();
    await page.check('#p-solid');
    await settled(v);
    const [download] = await Promise.all([page.waitForEvent('download'), page.click('#dl-stl')]);
    const file = path.join(profile, 'relief.stl');
    await download.saveAs(file);
    const stl = fs.readFileSync(file);
    check(stlIsClosed(stl), `the downloaded STL is closed (${stl.readUInt32LE(80)} triangles)`);
    const served = Buffer.from(await (await get(`${url}api/session/${id}/mesh?format=stl`)).arrayBuffer());
    check(stl.equals(served), 'and is the mesh the API serves');

    if (args.screenshots) {
      await page.uncheck('#heatmap');
      await page.locator('#view-front').click();
      await page.waitForFunction(() => window.studio.busy === 0);
      await page.screenshot({ path: path.join(args.screenshots, 'studio-solid.png') });
    }
    const errors = await page.evaluate(() => window.studio.errors);
    check(errors.length === 0, `no errors shown (${errors.join('; ')})`);
    console.log(`browser test: ${((Date.now() - started) / 1000).toFixed(1)} s`);
  }
} catch (e) {
  check(false, `${e.stack ?? String(e)}${e.cause ? ` (cause: ${e.cause.stack ?? e.cause})` : ''}`);
} finally {
  await context.close();
  child.kill('SIGTERM');
  fs.rmSync(profile, { recursive: true, force: true });
}
process.exit(failures ? 1 : 0);
