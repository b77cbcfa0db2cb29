#!/usr/bin/env node
// Breaks a good report.html on purpose in several ways and checks that check-report.js fails on
// each, for the expected reason; the unbroken report must pass. Exit 0 when every case behaves.
//   node break-report.js REPORT.html
'use strict';
const { spawnSync } = require('child_process');
const fs = require('fs');
const os = require('os');
const path = require('path');

const report = path.resolve(process.argv[2] || '');
if (!fs.existsSync(report)) { console.error('usage: break-report.js REPORT.html'); process.exit(2); }
const html = fs.readFileSync(report, 'utf8');
const checker = path.join(__dirname, 'check-report.js');
const dir = fs.mkdtempSync(path.join(os.tmpdir(), 'viewtour-broken-'));

// Each case: what to replace (must occur exactly once), by what, and a word the failure names.
const cases = [
  { name: 'no-render', why: 'the scene is never drawn (no console error): only the pixel check sees it',
    from: 'renderer.render(scene, camera);', to: '/* broken on purpose */', expect: 'blank' },
  { name: 'empty-scene', why: 'no layer is added to the scene (rendered, but nothing to draw)',
    from: "scene.add(layers[name]);", to: "void layers[name];", expect: 'blank' },
  { name: 'exception', why: 'the viewer throws',
    from: "if (typeof THREE === 'undefined')", to: "null.broken; if (typeof THREE === 'undefined')", expect: '3D view' },
  { name: 'no-three', why: 'the three.js bundle is missing',
    from: 'var THREE=', to: 'var NOT_THREE=', expect: 'three.js' },
  { name: 'console-error', why: 'a console error after an otherwise good start',
    from: 'container.dataset.ready = \'1\';', to: 'container.dataset.ready = \'1\'; console.error(\'broken on purpose\');', expect: 'console.error' },
  { name: 'no-sorties', why: 'the sorties section is missing',
    from: '<section id="sorties">', to: '<section id="sorties-gone">', expect: '#sorties' },
];

let bad = 0;
const files = [report];
const ready = [];
for (const c of cases) {
  const parts = html.split(c.from);
  if (parts.length !== 2) {
    console.log('FAIL ' + c.name + ': "' + c.from + '" occurs ' + (parts.length - 1) + ' times in the report, expected once');
    bad++;
    continue;
  }
  c.file = path.join(dir, c.name + '.html');
  fs.writeFileSync(c.file, parts.join(c.to));
  files.push(c.file);
  ready.push(c);
}
// One browser for all of them (check-report.js opens a fresh tab per report).
const r = spawnSync('node', [checker, ...files], { encoding: 'utf8', timeout: 150000 * files.length });
const out = (r.stdout || '') + (r.stderr || '');
const linesOf = (file) => out.split('\n').filter((l) => l.startsWith('FAIL ' + file + ':') || l.startsWith('OK ' + file + ' '));
if (r.status !== 1) { console.log('FAIL the check exited ' + r.status + ', expected 1 (broken reports)\n' + out); bad++; }
const good = linesOf(report);
if (good.length !== 1 || !good[0].startsWith('OK')) { console.log('FAIL the unbroken report does not pass:\n' + good.join('\n')); bad++; }
else console.log('ok   unbroken report passes');
for (const c of ready) {
  const lines = linesOf(c.file);
  if (!lines.length || lines.some((l) => l.startsWith('OK'))) { console.log('FAIL ' + c.name + ' (' + c.why + '): the check passed it'); bad++; }
  else if (!lines.some((l) => l.includes(c.expect))) { console.log('FAIL ' + c.name + ': the check failed, but not naming "' + c.expect + '":\n' + lines.join('\n')); bad++; }
  else console.log('ok   ' + c.name + ' (' + c.why + '): ' + lines[0].slice(lines[0].indexOf(': ') + 2));
}
fs.rmSync(dir, { recursive: true, force: true });
process.exit(bad ? 1 : 0);
