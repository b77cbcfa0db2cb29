#!/usr/bin/env node
// Checks a report.html in a real browser: Debian's headless Chromium, driven over the DevTools
// protocol through a pipe (--remote-debugging-pipe; no npm package, no downloaded browser).
//   node check-report.js REPORT.html... [--screenshots DIR] [--chromium PATH]
// Each report is checked in a fresh tab of one browser; prints `FAIL <report>: <why>` per failure
// and `OK <report>` per report that passes; exit 1 when any failed. A report fails on: any console error or uncaught exception, a missing
// section of the report, a 3D view that never gets ready, a blank WebGL canvas (pixel check of a
// screenshot of the canvas), a click on a waypoint that shows no photos, layer toggles that leave
// the canvas drawn. With --screenshots, writes summary.png, view3d.png and sorties.png into DIR.
'use strict';
const { spawn } = require('child_process');
const fs = require('fs');
const os = require('os');
const path = require('path');
const zlib = require('zlib');

const args = process.argv.slice(2);
const reports = [];
let shots = null, chromium = '/usr/bin/chromium';
for (let i = 0; i < args.length; ++i) {
  if (args[i] === '--screenshots') shots = args[++i];
  else if (args[i] === '--chromium') chromium = args[++i];
  else reports.push(path.resolve(args[i]));
}
if (!reports.length) { console.error('usage: check-report.js REPORT.html... [--screenshots DIR] [--chromium PATH]'); process.exit(2); }
for (const r of reports) {
  if (!fs.existsSync(r)) { console.error(r + ': no such file'); process.exit(3); }
}

// ---- PNG decoding (8-bit RGB/RGBA, not interlaced: what Chromium writes) ----
function decodePng(buf) {
  let p = 8, width = 0, height = 0, type = 0;
  const idat = [];
  while (p < buf.length) {
    const len = buf.readUInt32BE(p), name = buf.toString('latin1', p + 4, p + 8);
    const body = buf.subarray(p + 8, p + 8 + len);
    if (name === 'IHDR') {
      width = body.readUInt32BE(0); height = body.readUInt32BE(4); type = body[9];
      if (body[8] !== 8 || (type !== 2 && type !== 6) || body[12] !== 0) throw new Error('unsupported PNG');
    } else if (name === 'IDAT') idat.push(body);
    p += 12 + len;
  }
  const bpp = type === 6 ? 4 : 3, stride = width * bpp;
  const raw = zlib.inflateSync(Buffer.concat(idat));
  const px = Buffer.alloc(stride * height);
  for (let y = 0; y < height; ++y) {
    const f = raw[y * (stride + 1)], src = y * (stride + 1) + 1, dst = y * stride;
    for (let x = 0; x < stride; ++x) {
      const a = x >= bpp ? px[dst + x - bpp] : 0, b = y > 0 ? px[dst - stride + x] : 0;
      const c = x >= bpp && y > 0 ? px[dst - stride + x - bpp] : 0;
      let v = raw[src + x];
      if (f === 1) v += a; else if (f === 2) v += b; else if (f === 3) v += (a + b) >> 1;
      else if (f === 4) { const q = a + b - c, pa = Math.abs(q - a), pb = Math.abs(q - b), pc = Math.abs(q - c); v += pa <= pb && pa <= pc ? a : (pb <= pc ? b : c); }
      px[dst + x] = v & 255;
    }
  }
  return { width, height, bpp, px };
}

// Share of pixels that differ from the view's background, and distinct colours (4 bits/channel).
function pixelStats(png, bg) {
  let drawn = 0;
  const colours = new Set();
  const n = png.width * png.height;
  for (let i = 0; i < n; ++i) {
    const r = png.px[i * png.bpp], g = png.px[i * png.bpp + 1], b = png.px[i * png.bpp + 2];
    if (Math.abs(r - bg[0]) + Math.abs(g - bg[1]) + Math.abs(b - bg[2]) > 24) ++drawn;
    colours.add((r >> 4) << 8 | (g >> 4) << 4 | (b >> 4));
  }
  return { share: n ? drawn / n : 0, colours: colours.size };
}

// ---- DevTools protocol over the pipe (fd 3: to the browser, fd 4: from it; messages end in \0) ----
const profile = fs.mkdtempSync(path.join(os.tmpdir(), 'viewtour-chromium-'));
const browser = spawn(chromium, [
  '--headless', '--no-sandbox', '--remote-debugging-pipe', '--use-angle=swiftshader',
  '--enable-unsafe-swiftshader', '--disable-quic', '--no-first-run', '--disable-background-networking',
  '--disable-component-update', '--disable-sync', '--disable-dev-shm-usage', '--disable-extensions',
  '--hide-scrollbars', '--user-data-dir=' + profile, '--window-size=1280,1000', 'about:blank',
], { stdio: ['ignore', 'ignore', 'pipe', 'pipe', 'pipe'] });
let stderr = '';
browser.stdio[2].on('data', (d) => { stderr = (stderr + d).slice(-4000); });
const pending = new Map(), listeners = [];
let nextId = 0, inbox = Buffer.alloc(0);
browser.stdio[4].on('data', (chunk) => {
  inbox = Buffer.concat([inbox, chunk]);
  let end;
  while ((end = inbox.indexOf(0)) >= 0) {
    const msg = JSON.parse(inbox.toString('utf8', 0, end));
    inbox = inbox.subarray(end + 1);
    if (msg.id !== undefined && pending.has(msg.id)) {
      const { resolve, reject, method } = pending.get(msg.id);
      pending.delete(msg.id);
      if (msg.error) reject(new Error(method + ': ' + msg.error.message)); else resolve(msg.result);
    } else {
      for (const l of listeners) l(msg);
    }
  }
});
let session = undefined;
function send(method, params = {}) {
  const id = ++nextId;
  const msg = { id, method, params };
  if (session && !method.startsWith('Target.')) msg.sessionId = session;
  browser.stdio[3].write(JSON.stringify(msg) + '\0');
  return new Promise((resolve, reject) => pending.set(id, { resolve, reject, method }));
}
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
async function evaluate(expression) {
  const r = await send('Runtime.evaluate', { expression, returnByValue: true, awaitPromise: true });
  if (r.exceptionDetails) throw new Error('evaluate: ' + (r.exceptionDetails.exception?.description || r.exceptionDetails.text));
  return r.result.value;
}
function waitFor(method, ms) {
  return new Promise((resolve, reject) => {
    const t = setTimeout(() => reject(new Error('timed out waiting for ' + method)), ms);
    listeners.push((m) => { if (m.method === method && m.sessionId === session) { clearTimeout(t); resolve(m.params); } });
  });
}

let failures = [];
let consoleErrors = [];
let current = '';
const failed = [];
function fail(text) { failures.push(text); }

async function screenshot(selector, scale = 1) {
  const rect = await evaluate(`(() => { const e = document.querySelector(${JSON.stringify(selector)});
    if (!e) return null; e.scrollIntoView({block: 'center'}); const r = e.getBoundingClientRect();
    return {x: r.left + window.scrollX, y: r.top + window.scrollY, width: r.width, height: r.height}; })()`);
  if (!rect || rect.width < 10 || rect.height < 10) return null;
  await sleep(300);
  const r = await send('Page.captureScreenshot', { format: 'png', captureBeyondViewport: true,
    clip: { x: rect.x, y: rect.y, width: rect.width, height: rect.height, scale } });
  return Buffer.from(r.data, 'base64');
}

async function main() {
  for (const report of reports) {
    failures = [];
    consoleErrors = [];
    current = report;
    const t0 = Date.now();
    try {
      await checkReport(report);
    } catch (e) {
      fail(e.message);
    }
    for (const f of failures) console.log('FAIL ' + report + ': ' + f);
    if (failures.length) failed.push(report);
    else console.log('OK ' + report + ' (' + ((Date.now() - t0) / 1000).toFixed(1) + ' s)');
  }
}

async function checkReport(report) {
  session = undefined;
  const { targetId } = await send('Target.createTarget', { url: 'about:blank' });
  session = (await send('Target.attachToTarget', { targetId, flatten: true })).sessionId;
  try {
    await checkPage(report);
  } finally {
    session = undefined;
    await send('Target.closeTarget', { targetId });
  }
}

async function checkPage(report) {
  listeners.push((m) => {
    if (m.sessionId !== session) return;
    if (m.method === 'Runtime.exceptionThrown') {
      const d = m.params.exceptionDetails;
      consoleErrors.push('uncaught exception: ' + (d.exception?.description || d.text).split('\n')[0]);
    } else if (m.method === 'Runtime.consoleAPICalled' && (m.params.type === 'error' || m.params.type === 'assert')) {
      consoleErrors.push('console.' + m.params.type + ': ' + m.params.args.map((a) => a.value ?? a.description ?? '').join(' '));
    } else if (m.method === 'Log.entryAdded' && m.params.entry.level === 'error') {
      consoleErrors.push('browser log error: ' + m.params.entry.text + (m.params.entry.url ? ' (' + m.params.entry.url + ')' : ''));
    }
  });
  await send('Runtime.enable');
  await send('Log.enable');
  await send('Page.enable');
  await send('Emulation.setDeviceMetricsOverride', { width: 1280, height: 1000, deviceScaleFactor: 1, mobile: false });
  const loaded = waitFor('Page.loadEventFired', 60000);
  await send('Page.navigate', { url: 'file://' + report });
  await loaded;

  // The 3D view gets ready (or reports its error) within 60 s.
  let state = null;
  for (let t = 0; t < 600; ++t) {
    state = await evaluate('window.viewtour ? {ready: window.viewtour.ready, error: window.viewtour.error, stats: window.viewtour.stats, renders: window.viewtour.renders} : null');
    if (state && (state.ready || state.error)) break;
    await sleep(100);
  }
  if (!state) fail('the 3D view script did not run (window.viewtour missing)');
  else if (state.error) fail('the 3D view failed: ' + state.error);
  else if (!state.ready) fail('the 3D view was not ready after 60 s');

  // Sections.
  const doc = await evaluate(`(() => {
    const text = (s) => { const e = document.querySelector(s); return e ? e.textContent.trim() : null; };
    return {
      sections: ['summary', 'warnings', 'view3d', 'sorties', 'plots', 'details'].map((id) => [id, text('#' + id)]),
      facts: [...document.querySelectorAll('#summary dl.facts dt')].map((e) => e.textContent),
      firstSection: document.querySelector('section') ? document.querySelector('section').id : null,
      canvas: !!document.querySelector('#viewer-canvas canvas'),
      sortieRows: document.querySelectorAll('#sorties table tr').length - 1,
      sortieBars: document.querySelectorAll('#sorties svg rect.sortie-bar').length,
      svgs: document.querySelectorAll('svg').length,
      detailsRows: document.querySelectorAll('#details table tr').length,
      detailsOpen: document.querySelector('#details') ? document.querySelector('#details').open : null,
    }; })()`);
  for (const [id, t] of doc.sections) {
    if (t === null) fail('section #' + id + ' is missing');
    else if (t.length < 10) fail('section #' + id + ' is empty');
  }
  if (doc.firstSection !== 'summary') fail('the first section is ' + doc.firstSection + ', expected the plain summary');
  for (const label of ['Dataset', 'Photos', 'Flights', 'Flight time', 'Distance', 'Coverage']) {
    if (!doc.facts.includes(label)) fail('the summary has no "' + label + '" line');
  }
  if (!doc.facts.some((f) => f.startsWith('Takeoff point'))) fail('the summary has no takeoff point');
  if (!doc.canvas) fail('no WebGL canvas in the 3D view');
  if (state && state.stats && state.stats.sorties !== undefined) {
    if (doc.sortieRows !== state.stats.sorties) fail('sorties table has ' + doc.sortieRows + ' rows for ' + state.stats.sorties + ' sorties');
    if (doc.sortieBars !== state.stats.sorties) fail('sorties chart has ' + doc.sortieBars + ' bars for ' + state.stats.sorties + ' sorties');
  }
  if (doc.svgs < 5) fail('expected 5 plots (sorties, coverage map, views per sample, convergence, energy per leg), found ' + doc.svgs);
  // The sections agree with each other and with the 3D data.
  const data = await evaluate(`(() => { const d = JSON.parse(document.getElementById('viewtour-data').textContent);
    const col = [...document.querySelectorAll('#sorties table th')].findIndex((e) => e.textContent === 'photos');
    const rows = [...document.querySelectorAll('#sorties table tr')].slice(1);
    const photosFact = [...document.querySelectorAll('#summary dl.facts dt')].find((e) => e.textContent === 'Photos');
    return { faces: d.mesh.face_count, original: d.mesh.original_face_count, views: atob(d.mesh.views).length,
             photos: d.photos.sequence.length, waypoints: d.waypoints.kind.length,
             tablePhotos: col < 0 ? -1 : rows.reduce((s, r) => s + Number(r.children[col].textContent), 0),
             factPhotos: photosFact ? Number(photosFact.nextElementSibling.textContent.replace(/[^0-9 ]/g, '').trim().split(' ')[0]) : -1 }; })()`);
  if (data.faces > 35000 || data.faces > data.original || (data.original > 0 && data.faces === 0)) {
    fail('the 3D view shows ' + data.faces + ' of ' + data.original + ' triangles (expected 1 to min(35000, all))');
  }
  if (data.views !== data.faces) fail('the mesh has ' + data.views + ' face colours for ' + data.faces + ' triangles');
  if (data.tablePhotos !== data.photos) fail('the sorties table lists ' + data.tablePhotos + ' photos, the 3D view ' + data.photos);
  if (data.factPhotos !== data.photos) fail('the summary says ' + data.factPhotos + ' photos, the 3D view has ' + data.photos);
  if (doc.detailsRows < 20) fail('the details table has ' + doc.detailsRows + ' rows');
  if (doc.detailsOpen) fail('the details section is open: raw figures should be folded');

  if (shots) {
    fs.mkdirSync(shots, { recursive: true });
    await evaluate('window.scrollTo(0, 0)');
    await sleep(200);
    const r = await send('Page.captureScreenshot', { format: 'png', clip: { x: 0, y: 0, width: 1280, height: 860, scale: 0.75 } });
    fs.writeFileSync(path.join(shots, 'summary.png'), Buffer.from(r.data, 'base64'));
  }

  // A non-blank canvas: a screenshot of the 3D view must show the scene over the background.
  const bg = [242, 244, 247];
  if (doc.canvas && state && state.ready) {
    if (shots) {
      const png = await screenshot('#view3d', 0.75);
      if (png) fs.writeFileSync(path.join(shots, 'view3d.png'), png);
      const table = await screenshot('#sorties', 0.75);
      if (table) fs.writeFileSync(path.join(shots, 'sorties.png'), table);
    }
    const canvasPng = await screenshot('#viewer-canvas canvas');
    if (!canvasPng) fail('the 3D canvas has no size');
    else {
      const s = pixelStats(decodePng(canvasPng), bg);
      console.log('3D view: ' + (100 * s.share).toFixed(1) + ' % of the canvas drawn, ' + s.colours + ' colours');
      if (s.share < 0.02 || s.colours < 8) fail('the 3D view is blank: ' + (100 * s.share).toFixed(2) + ' % of the canvas drawn, ' + s.colours + ' colours');
    }

    // Click on a stop with photos: the side panel lists the photos of the waypoint hit.
    const target = await evaluate(`(() => { const d = JSON.parse(document.getElementById('viewtour-data').textContent);
      const w = d.waypoints, c = document.querySelector('#viewer-canvas canvas').getBoundingClientRect();
      for (let i = 0; i < w.kind.length; ++i) { if (w.photo_ptr[i + 1] === w.photo_ptr[i]) continue;
        const p = window.viewtour.screenPosition(i);
        if (p.x > c.left + 5 && p.x < c.right - 5 && p.y > c.top + 5 && p.y < c.bottom - 5) return {i, x: p.x, y: p.y}; }
      return null; })()`);
    if (!target) fail('no waypoint with photos is on the canvas');
    else {
      for (const type of ['mouseMoved', 'mousePressed', 'mouseReleased']) {
        await send('Input.dispatchMouseEvent', { type, x: target.x, y: target.y, button: type === 'mouseMoved' ? 'none' : 'left', clickCount: 1 });
      }
      await sleep(300);
      const panel = await evaluate(`(() => { const h = document.querySelector('#waypoint-info h3');
        const d = JSON.parse(document.getElementById('viewtour-data').textContent);
        const m = h ? /Waypoint (\\d+)/.exec(h.textContent) : null; const i = m ? Number(m[1]) - 1 : -1;
        return {i, expected: i >= 0 ? d.waypoints.photo_ptr[i + 1] - d.waypoints.photo_ptr[i] : -1,
                rows: document.querySelectorAll('#waypoint-info .photo-row').length}; })()`);
      if (panel.i < 0) fail('a click on waypoint ' + (target.i + 1) + ' selected nothing');
      else if (panel.rows !== panel.expected) fail('waypoint ' + (panel.i + 1) + ' shows ' + panel.rows + ' photos, expected ' + panel.expected);
      else console.log('click on waypoint ' + (target.i + 1) + ': waypoint ' + (panel.i + 1) + ' selected, ' + panel.rows + ' photos listed');
    }

    // Every layer off: the canvas shows the background only; back on: drawn again.
    await evaluate(`(() => { document.querySelectorAll('#layers input').forEach((b) => { if (b.checked) b.click(); });
      window.viewtour.select(-1); })()`);
    const off = await screenshot('#viewer-canvas canvas');
    if (off) {
      const s = pixelStats(decodePng(off), bg);
      if (s.share > 0.01) fail('with every layer off the canvas is still ' + (100 * s.share).toFixed(1) + ' % drawn: the layer toggles do not work');
    }
    await evaluate(`document.querySelectorAll('#layers input').forEach((b) => { if (!b.checked) b.click(); })`);
  }
  await sleep(200);
  for (const e of consoleErrors) fail(e);
}

const limit_s = 120 * reports.length;
let finished = false;
function abort(why) {
  if (finished) return;
  finished = true;
  console.log('FAIL ' + (current || reports[0]) + ': ' + why);
  finish(1);
}
const deadline = setTimeout(() => abort('timed out after ' + limit_s + ' s'), limit_s * 1000);
function finish(code) {
  clearTimeout(deadline);
  try { browser.kill('SIGKILL'); } catch (e) { /* gone */ }
  try { fs.rmSync(profile, { recursive: true, force: true }); } catch (e) { /* left in /tmp */ }
  process.exit(code);
}
browser.on('exit', (code) => abort('chromium exited (' + code + '): ' + stderr.split('\n').slice(-3).join(' | ')));
main().then(() => { finished = true; finish(failed.length ? 1 : 0); }, (e) => abort(e.message));
