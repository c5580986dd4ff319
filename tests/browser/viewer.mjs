// Drive `bonefrac view DATASET` in headless Chromium (Debian's chromium
// package, through playwright-core) and check what the page shows.
//
//   node tests/browser/viewer.mjs BONEFRAC_BIN DATASET_DIR SHOTS_DIR [--runs N] [--url URL]
//
// With --url, the page at URL is driven instead (a `bonefrac view --static`
// folder behind a static file server) and the raw-path checks are skipped.
//
// 1. Starts the viewer on a free port, reads its address from the first line.
// 2. Raw HTTP: paths outside the dataset are refused (`..`, `%2e%2e`, a
//    symlink out of the dataset), files inside are served.
// 3. The page: the table has one row per cases.parquet row (read here with
//    pyarrow, not the viewer's polars); filter by type, then split, then
//    status, each count equal to the manifest's; open a case: the WebGL
//    canvas drew non-background pixels; colour by label changes them;
//    exploded and displaced toggles; no console errors. Screenshots go to
//    SHOTS_DIR. Prints the times to the table and to a case (ms), medians
//    over --runs page loads.
import { chromium } from 'playwright-core';
import { spawn, execFileSync } from 'node:child_process';
import http from 'node:http';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';

const [bin, dataset, shots] = process.argv.slice(2);
const runsArg = process.argv.indexOf('--runs');
const runs = runsArg > 0 ? Number(process.argv[runsArg + 1]) : 1;
const urlArg = process.argv.indexOf('--url');
const staticUrl = urlArg > 0 ? process.argv[urlArg + 1] : null;
if (!bin || !dataset || !shots) {
  console.error('usage: viewer.mjs BONEFRAC_BIN DATASET_DIR SHOTS_DIR [--runs N]');
  process.exit(2);
}
fs.mkdirSync(shots, { recursive: true });
const failures = [];
function check(ok, what) {
  console.log(`${ok ? 'ok  ' : 'FAIL'} ${what}`);
  if (!ok) failures.push(what);
}
const median = (xs) => { const s = [...xs].sort((a, b) => a - b); return s[Math.floor((s.length - 1) / 2)]; };

// The manifest, read independently (pyarrow).
const manifest = JSON.parse(execFileSync('python3', ['-c', `
import json, sys, pyarrow.parquet as pq
cols = ["case_id", "status", "split", "ao_type", "bone", "path"]
print(json.dumps(pq.read_table(sys.argv[1], columns=cols).to_pylist()))
`, path.join(dataset, 'cases.parquet')], { maxBuffer: 1 << 28 }).toString());

// 1. The server (or the static folder's).
let server = null;
let base = staticUrl;
if (!staticUrl) {
  server = spawn(bin, ['view', dataset, '--port', '0'], { stdio: ['ignore', 'pipe', 'inherit'] });
  base = await new Promise((resolve, reject) => {
    let buf = '';
    server.stdout.on('data', (d) => {
      buf += d;
      const m = buf.match(/at (http:\/\/[^\s]+)/);
      if (m) resolve(m[1]);
    });
    server.on('exit', (code) => reject(new Error(`bonefrac view exited with ${code}`)));
    setTimeout(() => reject(new Error('bonefrac view did not print its address')), 20000);
  });
}
console.log(`viewer at ${base}`);

// 2. Raw requests (no URL normalisation: node's http sends the path as given).
function rawGet(p) {
  const u = new URL(base);
  return new Promise((resolve, reject) => {
    const req = http.request({ host: u.hostname, port: u.port, path: p, method: 'GET' }, (res) => {
      let body = '';
      res.on('data', (d) => { body += d; });
      res.on('end', () => resolve({ status: res.statusCode, body }));
    });
    req.on('error', reject);
    req.end();
  });
}
if (!staticUrl) {
const outside = path.join(os.tmpdir(), `bonefrac-outside-${process.pid}.txt`);
fs.writeFileSync(outside, 'secret outside the dataset\n');
const link = path.join(dataset, `leak-${process.pid}.txt`);
fs.symlinkSync(outside, link);
try {
  for (const p of ['/data/../cases.parquet', '/data/cases/../../etc/passwd', '/data/%2e%2e/%2e%2e/etc/passwd',
    '/data/%2E%2E%2F%2E%2E%2Fetc%2Fpasswd', '/glb/..%2f..%2fetc%2fpasswd', `/data/${path.basename(link)}`,
    '/data//etc/passwd']) {
    const r = await rawGet(p);
    check((r.status === 403 || r.status === 404 || r.status === 400) && !r.body.includes('secret') && !r.body.includes('root:'),
      `refused ${p} (${r.status})`);
  }
  const ok = manifest.find((c) => c.status === 'ok');
  const r = await rawGet(`/data/${ok.path}/case.json`);
  check(r.status === 200 && JSON.parse(r.body).case_id === ok.case_id, `served /data/${ok.path}/case.json`);
} finally {
  fs.unlinkSync(link);
  fs.unlinkSync(outside);
}
}

// 3. The page in Chromium.
const userDir = fs.mkdtempSync(path.join(os.tmpdir(), 'bonefrac-chromium-'));
const browser = await chromium.launchPersistentContext(userDir, {
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  headless: true,
  viewport: { width: 1400, height: 900 },
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
    '--disable-background-networking', '--disable-component-update', '--disable-sync',
    '--use-angle=swiftshader', '--enable-unsafe-swiftshader'],
});
const page = browser.pages()[0] || await browser.newPage();
const consoleErrors = [];
page.on('console', (m) => { if (m.type() === 'error') consoleErrors.push(m.text()); });
page.on('pageerror', (e) => consoleErrors.push(String(e)));
// A request the page's own code saw fail is a console error (app.js reports
// every failed load there). Chromium also reports net::ERR_ABORTED now and
// then for a GLB whose body the page read in full (the case still draws);
// those are listed, not failed.
const aborted = [];
page.on('requestfailed', (r) => {
  const why = r.failure()?.errorText || '';
  if (why === 'net::ERR_ABORTED') aborted.push(r.url());
  else consoleErrors.push(`request failed: ${r.url()} (${why})`);
});

const rowCount = () => page.locator('#cases tbody tr').count();
const canvasStats = () => page.evaluate(() => {
  const c = document.getElementById('canvas');
  const o = document.createElement('canvas');
  o.width = c.width; o.height = c.height;
  const g = o.getContext('2d');
  g.drawImage(c, 0, 0);
  const d = g.getImageData(0, 0, o.width, o.height).data;
  const bg = window.bonefrac.background;
  const br = (bg >> 16) & 255, bgg = (bg >> 8) & 255, bb = bg & 255;
  let drawn = 0;
  const colours = new Map();
  for (let i = 0; i < d.length; i += 4) {
    if (Math.abs(d[i] - br) + Math.abs(d[i + 1] - bgg) + Math.abs(d[i + 2] - bb) > 24) {
      drawn++;
      const key = (d[i] >> 5) << 6 | (d[i + 1] >> 5) << 3 | (d[i + 2] >> 5);
      colours.set(key, (colours.get(key) || 0) + 1);
    }
  }
  return { drawn, total: d.length / 4, colours: Object.fromEntries(colours) };
});
const colourDistance = (a, b) => {
  const keys = new Set([...Object.keys(a.colours), ...Object.keys(b.colours)]);
  let diff = 0;
  for (const k of keys) diff += Math.abs((a.colours[k] || 0) - (b.colours[k] || 0));
  return diff / Math.max(1, a.drawn + b.drawn);
};

const tableTimes = [], caseTimes = [];
for (let run = 0; run < runs; run++) {
  const t0 = Date.now();
  await page.goto(base, { waitUntil: 'load' });
  await page.waitForSelector('body[data-ready=table]', { timeout: 120000 });
  tableTimes.push(Date.now() - t0);
  if (run === 0) {
    check(await rowCount() === manifest.length, `table rows ${await rowCount()} = cases.parquet rows ${manifest.length}`);
    const gl = await page.evaluate(() => !!document.createElement('canvas').getContext('webgl2'));
    check(gl, 'WebGL2 is available');
  }
  // Open the first ok case, by clicking its row.
  const first = manifest.find((c) => c.status === 'ok');
  const t1 = Date.now();
  await page.click(`#cases tbody tr[data-case-id="${first.case_id}"]`);
  await page.waitForSelector(`body[data-ready=case][data-case-id="${first.case_id}"]`, { timeout: 120000 });
  caseTimes.push(Date.now() - t1);
}
console.log(`page to table: ${JSON.stringify(tableTimes)} ms; click to case drawn: ${JSON.stringify(caseTimes)} ms`);

// Filters: type, then split, then status; each count from the manifest.
await page.goto(base, { waitUntil: 'load' });
await page.waitForSelector('body[data-ready=table]');
const byCount = (key) => {
  const n = new Map();
  for (const c of manifest) n.set(c[key], (n.get(c[key]) || 0) + 1);
  return [...n.entries()].sort((a, b) => b[1] - a[1]);
};
const type = byCount('ao_type')[0][0];
await page.selectOption('#f-type', type);
let want = manifest.filter((c) => c.ao_type === type);
check(await rowCount() === want.length, `type ${type}: ${await rowCount()} rows = manifest ${want.length}`);
const split = byCount('split').find(([s]) => s !== '')[0];
await page.selectOption('#f-split', split);
want = want.filter((c) => c.split === split);
check(await rowCount() === want.length, `type ${type}, split ${split}: ${await rowCount()} rows = manifest ${want.length}`);
await page.selectOption('#f-status', 'ok');
want = want.filter((c) => c.status === 'ok');
check(await rowCount() === want.length, `… status ok: ${await rowCount()} rows = manifest ${want.length}`);
const bone = byCount('bone')[0][0];
await page.selectOption('#f-bone', bone);
want = want.filter((c) => c.bone === bone);
check(await rowCount() === want.length, `… bone ${bone}: ${await rowCount()} rows = manifest ${want.length}`);
await page.screenshot({ path: path.join(shots, '1-filtered.png') });

// Open a case of the filtered table.
const target = want[0] || manifest.find((c) => c.status === 'ok');
if (!want.length) {
  await page.selectOption('#f-bone', '*');
}
await page.click(`#cases tbody tr[data-case-id="${target.case_id}"]`);
await page.waitForSelector(`body[data-ready=case][data-case-id="${target.case_id}"]`, { timeout: 120000 });
const byFragment = await canvasStats();
check(byFragment.drawn > 0.01 * byFragment.total, `case ${target.case_id}: the canvas drew ${byFragment.drawn} of ${byFragment.total} pixels`);
const patternOk = await page.evaluate(() => { const i = document.getElementById('pattern'); return i.complete && i.naturalWidth > 0; });
check(patternOk, 'the pattern SVG loaded');
const numbers = await page.locator('#numbers').innerText();
check(/intact .* cm³/.test(numbers) && /role/.test(numbers), 'the case numbers are shown');
await page.screenshot({ path: path.join(shots, '2-case-by-fragment.png') });

// Radiographs (output.radiographs): each drawn, windowed, with the
// fragments' masks outlined in colour.
const views = await page.evaluate(async (p) => (await (await fetch(`data/${p}/case.json`)).json()).volume?.radiographs?.length ?? 0, target.path);
if (views) {
  await page.waitForSelector(`body[data-radiographs="${views}"]`, { timeout: 120000 });
  const drawn = await page.evaluate(() => [...document.querySelectorAll('#images canvas')].map((c) => {
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let bright = 0, coloured = 0;
    for (let i = 0; i < d.length; i += 4) {
      if (d[i] + d[i + 1] + d[i + 2] > 300) bright++;
      if (Math.abs(d[i] - d[i + 1]) > 60 || Math.abs(d[i + 1] - d[i + 2]) > 60) coloured++;
    }
    return { bright, coloured, n: d.length / 4 };
  }));
  check(drawn.length === views, `${drawn.length} radiographs drawn of ${views}`);
  const slices = await page.evaluate(async () => {
    const imgs = [...document.querySelectorAll('#images img.slice')];
    await Promise.all(imgs.map((i) => (i.complete ? null : new Promise((r) => { i.onload = r; i.onerror = r; }))));
    return imgs.map((i) => i.naturalWidth);
  });
  check(slices.length === 3 && slices.every((w) => w > 0), `CT slice previews shown: ${JSON.stringify(slices)}`);
  check(drawn.every((s) => s.bright > 0.01 * s.n && s.coloured > 50), `radiographs windowed with coloured mask outlines: ${JSON.stringify(drawn)}`);
  await page.screenshot({ path: path.join(shots, '2b-case-radiographs.png') });
}

await page.check('input[name=colour][value=label]');
await page.waitForSelector('body[data-colour=label]');
const byLabel = await canvasStats();
check(byLabel.drawn > 0.01 * byLabel.total, `by label: ${byLabel.drawn} pixels drawn`);
check(colourDistance(byFragment, byLabel) > 0.05, `colour by label changed the picture (${colourDistance(byFragment, byLabel).toFixed(3)})`);
const legend = await page.locator('#legend').innerText();
check(/fracture surface/.test(legend) && /outer cortex/.test(legend), `legend by label: ${legend.replace(/\s+/g, ' ')}`);
await page.screenshot({ path: path.join(shots, '3-case-by-label.png') });

await page.check('#exploded');
const exploded = await canvasStats();
check(exploded.drawn > 0 && colourDistance(byLabel, exploded) > 0.01, 'the exploded view moved the fragments');
await page.screenshot({ path: path.join(shots, '4-case-exploded.png') });
if (await page.locator('#displaced').isEnabled()) {
  await page.uncheck('#exploded');
  await page.check('#displaced');
  const displaced = await canvasStats();
  check(displaced.drawn > 0 && colourDistance(byLabel, displaced) > 0.005, 'the displaced pose moved the fragments');
  await page.screenshot({ path: path.join(shots, '5-case-displaced.png') });
}
if (aborted.length) console.log(`note: Chromium reported ${aborted.length} request(s) as aborted after the page read them: ${aborted.join(' ')}`);
check(consoleErrors.length === 0, `no console errors${consoleErrors.length ? ': ' + consoleErrors.join(' | ') : ''}`);

await browser.close();
if (server) server.kill();
fs.rmSync(userDir, { recursive: true, force: true });
const summary = {
  dataset, cases: manifest.length, runs,
  table_ms_median: median(tableTimes), case_ms_median: median(caseTimes),
  screenshots: fs.readdirSync(shots).filter((f) => f.endsWith('.png')).map((f) => path.join(shots, f)),
};
console.log(JSON.stringify(summary));
if (failures.length) {
  console.error(`viewer test: ${failures.length} check(s) failed`);
  process.exit(1);
}
