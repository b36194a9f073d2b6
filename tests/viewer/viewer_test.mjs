// Browser test of `mocap view`: runs `mocap demo`, opens its session, markers and motion
// in the viewer, drives Debian's Chromium (headless, through playwright-core from
// viewer/node_modules) and checks what the page shows against the files themselves:
// the frame counter advances when playing, the drawn markers are the file's present
// markers, the camera view shows the file's detections, no console error appears, and
// the screenshot has markers and bones where the page says it drew them.
//
// Usage: node viewer_test.mjs --mocap PATH/mocap --work DIR [--seconds S] [--docs DIR]
// Exits 77 (ctest's skip code) when Chromium or playwright-core is absent.
import { spawn, spawnSync } from 'node:child_process';
import { existsSync, mkdirSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { createRequire } from 'node:module';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { decodePng, pixel } from './png.mjs';

const here = path.dirname(fileURLToPath(import.meta.url));
const SKIP = 77;

function arg(name, def) {
  const i = process.argv.indexOf(name);
  return i >= 0 ? process.argv[i + 1] : def;
}
const mocap = arg('--mocap');
const work = path.resolve(arg('--work', path.join(os.tmpdir(), 'mocap-viewer-test')));
const seconds = arg('--seconds', '2');
const docsDir = arg('--docs');
const chromiumPath = process.env.MOCAP_CHROMIUM || '/usr/bin/chromium';

// Tolerances of the screenshot comparison.
const MIN_MARKER_HIT = 0.9;   // fraction of in-view markers with a marker-coloured pixel under them
const MIN_JOINT_HIT = 0.8;    // fraction of in-view joints with a bright pixel under them
const PLAY_MS = 1500;          // playing this long at 1x must advance the counter

let failures = 0;
function check(ok, what) {
  console.log(`${ok ? 'ok  ' : 'FAIL'} ${what}`);
  if (!ok) ++failures;
}

if (!mocap || !existsSync(mocap)) {
  console.error('usage: node viewer_test.mjs --mocap PATH/mocap --work DIR');
  process.exit(2);
}
if (!existsSync(chromiumPath)) {
  console.log(`SKIP: ${chromiumPath} not found (apt-get install chromium chromium-driver)`);
  process.exit(SKIP);
}
let chromium;
try {
  const require = createRequire(path.join(here, '..', '..', 'viewer', 'package.json'));
  ({ chromium } = require('playwright-core'));
} catch {
  console.log('SKIP: playwright-core not installed (run `npm ci` in viewer/, or scripts/install-deps.sh)');
  process.exit(SKIP);
}

// ---- what the files hold, read independently of the suite ----

function readTrc(file) {
  const lines = readFileSync(file, 'utf8').split(/\r?\n/);
  const keys = lines[1].split('\t'), vals = lines[2].split('\t');
  const header = Object.fromEntries(keys.map((k, i) => [k.trim(), vals[i]]));
  const nMarkers = Number(header.NumMarkers), nFrames = Number(header.NumFrames);
  const present = [];
  for (const l of lines.slice(5)) {
    if (!/^\d/.test(l)) continue;
    const c = l.split('\t');
    let n = 0;
    for (let k = 0; k < nMarkers; ++k) if ((c[2 + 3 * k] ?? '').trim() !== '') ++n;
    present.push(n);
  }
  return { nMarkers, nFrames, present, rate: Number(header.DataRate) };
}

// C3D as the suite writes it (Intel, float data): points per frame, present when the
// residual word is not negative.
function readC3d(file) {
  const b = readFileSync(file);
  if (b[1] !== 0x50) throw new Error(`${file}: not a C3D file`);
  const paramStart = (b[0] - 1) * 512;
  if (b[paramStart + 3] !== 84) throw new Error(`${file}: only Intel C3D files are read by this test`);
  const nPoints = b.readUInt16LE(2), nAnalog = b.readUInt16LE(4);
  const first = b.readUInt16LE(6), last = b.readUInt16LE(8);
  const scale = b.readFloatLE(12), dataStart = (b.readUInt16LE(16) - 1) * 512, rate = b.readFloatLE(20);
  if (scale >= 0) throw new Error(`${file}: integer C3D data are not read by this test`);
  const nFrames = last - first + 1, frameBytes = (nPoints * 4 + nAnalog) * 4;
  const present = [];
  for (let f = 0; f < nFrames; ++f) {
    let n = 0;
    for (let k = 0; k < nPoints; ++k) {
      const o = dataStart + f * frameBytes + k * 16;
      const x = b.readFloatLE(o), w = b.readFloatLE(o + 12);
      if (Number.isFinite(x) && w >= 0) ++n;
    }
    present.push(n);
  }
  return { nMarkers: nPoints, nFrames, present, rate };
}

function readMarkers(file) {
  return file.toLowerCase().endsWith('.c3d') ? readC3d(file) : readTrc(file);
}

function countDetections(file, frame, camera) {
  let n = 0;
  for (const l of readFileSync(file, 'utf8').split(/\r?\n/).slice(1)) {
    const c = l.split(',');
    if (Number(c[0]) === frame && c[1] === camera) ++n;
  }
  return n;
}

// ---- the processes this test starts (all stopped in the end) ----

let viewer = null, context = null, userDir = null;

async function startViewer(paths) {
  const p = spawn(mocap, ['view', ...paths, '--port', '0', '--no-browser'], { stdio: ['ignore', 'pipe', 'pipe'] });
  let err = '';
  p.stderr.on('data', (d) => (err += d));
  const url = await new Promise((resolve, reject) => {
    let out = '';
    const t = setTimeout(() => reject(new Error(`mocap view printed no URL in 60 s; stderr: ${err}`)), 60000);
    p.stdout.on('data', (d) => {
      out += d;
      const m = out.match(/http:\/\/127\.0\.0\.1:\d+\//);
      if (m) clearTimeout(t), resolve(m[0]);
    });
    p.on('exit', (code) => reject(new Error(`mocap view exited (${code}): ${err}`)));
  });
  return { p, url };
}

async function stopViewer(p) {
  if (p.exitCode !== null) return p.exitCode;
  const done = new Promise((r) => p.on('exit', (code, sig) => r(code ?? sig)));
  p.kill('SIGTERM');
  const t = setTimeout(() => p.kill('SIGKILL'), 10000);
  const code = await done;
  clearTimeout(t);
  return code;
}

async function main() {
  mkdirSync(work, { recursive: true });
  const demo = path.join(work, 'demo');
  console.log(`running mocap demo --out ${demo} --seconds ${seconds}`);
  const d = spawnSync(mocap, ['demo', '--out', demo, '--seconds', seconds, '--threads', '2'], { encoding: 'utf8' });
  if (d.status !== 0) throw new Error(`mocap demo failed (${d.status}): ${d.stderr}`);
  // The demo says where it put the markers (TRC or C3D).
  const said = d.stdout.match(/^markers:\s*(\S+)/m);
  const markersFile = said ? said[1] : path.join(demo, 'markers.trc');
  const trc = readMarkers(markersFile);
  console.log(`markers: ${markersFile} (${trc.nMarkers} markers, ${trc.nFrames} frames)`);
  const session = path.join(demo, 'session');
  const sessionInfo = JSON.parse(readFileSync(path.join(session, 'session.json'), 'utf8'));

  const started = await startViewer([session, markersFile, path.join(demo, 'motion.bvh')]);
  viewer = started.p;
  console.log(`viewer at ${started.url}`);

  userDir = mkdtempSync(path.join(os.tmpdir(), 'mocap-chromium-'));
  context = await chromium.launchPersistentContext(userDir, {
    executablePath: chromiumPath,
    headless: true,
    viewport: { width: 1280, height: 800 },
    deviceScaleFactor: 1,
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
      '--disable-background-networking', '--disable-component-update', '--disable-sync',
      // WebGL through the software rasteriser, as there is no GPU.
      '--use-angle=swiftshader', '--enable-unsafe-swiftshader'],
  });
  const page = context.pages()[0] ?? (await context.newPage());
  const errors = [];
  const offsite = [];
  page.on('console', (m) => m.type() === 'error' && errors.push(m.text()));
  page.on('pageerror', (e) => errors.push(String(e)));
  page.on('request', (r) => !r.url().startsWith(started.url) && !r.url().startsWith('data:') && offsite.push(r.url()));

  await page.goto(started.url);
  await page.waitForFunction(() => window.mocapViewer && window.mocapViewer.ready, null, { timeout: 60000 });
  const v = () => page.evaluate(() => ({
    frame: window.mocapViewer.frame, numFrames: window.mocapViewer.numFrames,
    drawn: window.mocapViewer.drawnMarkers, joints: window.mocapViewer.drawnJoints,
    playing: window.mocapViewer.playing,
    counter: document.getElementById('frame-counter').dataset.frame,
    seen: document.getElementById('info-markers').dataset.seen,
  }));

  let s = await v();
  check(s.numFrames === trc.nFrames, `timeline length ${s.numFrames} = the file's ${trc.nFrames} frames`);
  check(s.drawn === trc.present[0], `frame 0: ${s.drawn} markers drawn = ${trc.present[0]} present in the file`);
  check(s.joints > 10, `skeleton drawn (${s.joints} joints)`);

  // Play with the keyboard from the 3D view, as a user would.
  await page.focus('#view3d');
  await page.keyboard.press('Space');
  await page.waitForTimeout(PLAY_MS);
  const during = await v();
  await page.keyboard.press('Space');
  s = await v();
  check(during.playing, 'Space starts playback');
  check(!s.playing, 'Space pauses playback');
  check(s.frame > 10 && Number(s.counter) === s.frame, `frame counter advanced while playing (now ${s.frame})`);
  check(s.drawn === trc.present[s.frame], `frame ${s.frame}: ${s.drawn} markers drawn = ${trc.present[s.frame]} in the file`);
  check(Number(s.seen) === trc.present[s.frame], 'the info panel counts the same markers');
  const before = s.frame;
  await page.keyboard.press('ArrowRight');
  s = await v();
  check(s.frame === before + 1, 'ArrowRight steps one frame');
  await page.click('#back');
  s = await v();
  check(s.frame === before, 'the step-back button steps one frame back');

  // Every frame of the file against the page, through its own frame setter.
  let mismatch = -1;
  for (let f = 0; f < trc.nFrames && mismatch < 0; f += 7) {
    const n = await page.evaluate((f) => (window.mocapViewer.setFrame(f), window.mocapViewer.drawnMarkers), f);
    if (n !== trc.present[f]) mismatch = f;
  }
  check(mismatch < 0, mismatch < 0 ? 'drawn markers match the file on every 7th frame' : `frame ${mismatch}: drawn markers differ from the file`);

  // The camera view against detections.csv.
  const frame = Math.min(60, trc.nFrames - 1);
  await page.evaluate((f) => window.mocapViewer.setFrame(f), frame);
  const cam0 = sessionInfo.cameras[0];
  const want = countDetections(path.join(session, 'detections.csv'), frame, cam0);
  await page.waitForFunction((n) => document.getElementById('cam-canvas').dataset.detections === String(n), want, { timeout: 10000 })
    .catch(() => {});
  const camDet = await page.evaluate(() => Number(document.getElementById('cam-canvas').dataset.detections));
  const camProj = await page.evaluate(() => Number(document.getElementById('cam-canvas').dataset.projected));
  check(camDet === want, `camera view of ${cam0}, frame ${frame}: ${camDet} detections = ${want} in detections.csv`);
  check(camProj > 0 && camProj <= trc.present[Math.round(frame / sessionInfo.fps * trc.rate)],
        `camera view reprojects ${camProj} markers`);
  // Every camera of the rig in view has its name drawn.
  const cams = await page.evaluate(() => window.mocapViewer.cameraScreenPoints());
  const shown = await page.evaluate(() => [...document.querySelectorAll('.label2d.cam')]
    .filter((e) => e.style.display !== 'none').map((e) => e.textContent));
  const camsInView = cams.filter((c) => c.inView);
  check(cams.length === sessionInfo.cameras.length && camsInView.length > 0 &&
        camsInView.every((c) => shown.includes(c.name)),
        `${camsInView.length} of ${cams.length} cameras in view, each with its name drawn`);

  // The screenshot against what the page says it drew.
  await page.evaluate(() => window.mocapViewer.setFrame(Math.floor(window.mocapViewer.numFrames / 2)));
  await page.waitForTimeout(300);
  const shot = path.join(work, 'viewer.png');
  await page.screenshot({ path: shot });
  const img = decodePng(readFileSync(shot));
  const pts = await page.evaluate(() => window.mocapViewer.markerScreenPoints());
  const joints = await page.evaluate(() => window.mocapViewer.jointScreenPoints());
  const saturated = (p) => p && Math.max(...p) - Math.min(...p) > 60;
  const bright = (p) => p && 0.3 * p[0] + 0.59 * p[1] + 0.11 * p[2] > 120;
  const near = (x, y, ok) => {
    for (let dy = -2; dy <= 2; ++dy) for (let dx = -2; dx <= 2; ++dx) if (ok(pixel(img, x + dx, y + dy))) return true;
    return false;
  };
  const inView = pts.filter((p) => p.inView);
  const hit = inView.filter((p) => near(p.x, p.y, saturated)).length;
  check(inView.length > 0 && hit / inView.length >= MIN_MARKER_HIT,
        `screenshot: ${hit} of ${inView.length} markers show as coloured dots where the page drew them`);
  // Frusta are drawn in amber; their lines meet at each camera's centre.
  const amber = (p) => p && p[0] > 150 && p[1] > 90 && p[2] < 140 && p[0] - p[2] > 80;
  const camShot = await page.evaluate(() => window.mocapViewer.cameraScreenPoints());
  const cin = camShot.filter((p) => p.inView);
  const chit = cin.filter((p) => near(p.x, p.y, amber)).length;
  check(cin.length > 0 && chit === cin.length, `screenshot: ${chit} of ${cin.length} cameras in view drawn as frusta`);
  const jin = joints.filter((p) => p.inView);
  const jhit = jin.filter((p) => near(p.x, p.y, bright)).length;
  check(jin.length > 0 && jhit / jin.length >= MIN_JOINT_HIT, `screenshot: ${jhit} of ${jin.length} joints show`);
  // Away from the markers the view is mostly background: a blank or washed-out
  // render fails this.
  const box = await page.evaluate(() => document.getElementById('view3d').getBoundingClientRect().toJSON());
  let bg = 0, n = 0;
  for (let y = box.top + 5; y < box.bottom - 5; y += 7) {
    for (let x = box.left + 5; x < box.right - 5; x += 7) {
      const p = pixel(img, x, y);
      if (!p) continue;
      ++n;
      if (Math.abs(p[0] - 0x14) + Math.abs(p[1] - 0x17) + Math.abs(p[2] - 0x1c) < 30) ++bg;
    }
  }
  check(n > 0 && bg / n > 0.4 && bg / n < 0.995, `screenshot: ${(100 * bg / n).toFixed(1)} % background in the 3D view`);

  if (docsDir) {
    mkdirSync(docsDir, { recursive: true });
    await page.screenshot({ path: path.join(docsDir, 'viewer.png') });
    await page.check('#cam-large');
    await page.check('#show-labels');
    await page.waitForTimeout(500);
    await page.screenshot({ path: path.join(docsDir, 'viewer-camera.png') });
    console.log(`screenshots written to ${docsDir}`);
  }

  check(errors.length === 0, `no console errors${errors.length ? ': ' + errors.join(' | ') : ''}`);
  check(offsite.length === 0, `no request left 127.0.0.1${offsite.length ? ': ' + offsite.join(' ') : ''}`);

  await context.close();
  context = null;
  const code = await stopViewer(viewer);
  viewer = null;
  check(code === 0, `mocap view stops cleanly on SIGTERM (exit ${code})`);
}

try {
  await main();
} catch (e) {
  console.log(`FAIL ${e.stack || e}`);
  ++failures;
} finally {
  if (context) await context.close().catch(() => {});
  if (viewer) await stopViewer(viewer);
  if (userDir) rmSync(userDir, { recursive: true, force: true });
}
console.log(failures ? `${failures} check(s) failed` : 'all checks passed');
process.exit(failures ? 1 : 0);
