// relume-view's page on a surface cache (relume-precompute --surface) in
// Debian's chromium (headless), driven by puppeteer-core: the camera orbits
// when the image is dragged, pans with shift, dollies with the wheel and walks
// with W A S D, moving frames coming while it moves and a final one when it
// stops, the lights staying where they are; a light placed by a click lands on
// the surface that the moved camera sees there; Export writes the lightmap EXR
// and the lit glb; a recorded walk (lights and camera per frame) plays in
// relume-player. While it walks it measures the frames shown per second
// (printed, never asserted). Usage:
//   node surface.test.mjs BIN_DIR SURFACE_CACHE WORK_DIR [--resolution WxH] [--walk-seconds S]
// Exits 0 when every check holds, 1 with one line per failed check otherwise.
import { execFileSync } from 'node:child_process';
import fs from 'node:fs';
import path from 'node:path';
import { check, freshWorkDirs, imageSum as pageImageSum, launchBrowser, openPage, results, sleep,
         startServer, until } from './harness.mjs';

const [binDir, cache, work, ...rest] = process.argv.slice(2);
const option = (name, fallback) => { const i = rest.indexOf(name); return i >= 0 ? rest[i + 1] : fallback; };
const resolution = option('--resolution', '160x90');
const walkSeconds = Number(option('--walk-seconds', '0.4'));
const [viewWidth, viewHeight] = resolution.split('x').map(Number);
if (!binDir || !cache || !work) {
  console.error('usage: node surface.test.mjs BIN_DIR SURFACE_CACHE WORK_DIR');
  process.exit(2);
}
const { exportDir, downloads } = freshWorkDirs(work);

const [server, url] = await startServer(binDir, [cache, '--export-dir', exportDir,
                                                 '--resolution', resolution, '--spp', '2']);
const browser = await launchBrowser('surface.test');
let exitCode = 1;
const distance = (a, b) => Math.hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]);
try {
  const { page, pageErrors, cdp } = await openPage(browser, 1000);
  await cdp.send('Browser.setDownloadBehavior', { behavior: 'allow', downloadPath: downloads });
  await page.goto(url);
  const idle = () => page.evaluate(() => inflight === null && !dirty && walk.keys.size === 0 &&
    (!streamUsable() || (stream.sent.length === 0 && !stream.drawing && stream.next === null &&
                         stream.last !== null && stream.last.final && stream.last.seq === stream.seq)));
  const imageSum = () => pageImageSum(page);
  await until(async () => (await page.$eval('#status', (e) => e.textContent)) === 'ready', 'the first frame');
  const info = await page.evaluate(() => state.info);
  check(info.surface && info.width === viewWidth && info.height === viewHeight,
        `info: a surface cache (atlas ${info.surface && info.surface.atlasWidth}×${info.surface && info.surface.atlasHeight}), frames ${info.width}×${info.height}`);
  check(!(await page.$eval('#cameraBox', (e) => e.hidden)), 'the Camera panel is shown');
  await until(imageSum, 'the first frame drawn');
  await until(idle, 'the first final frame');
  const camera = () => page.evaluate(() => JSON.parse(JSON.stringify(camera())));
  const lightsNow = () => page.evaluate(() => state.lights.map((l) => l.pos.slice()));
  const lightsBefore = await lightsNow();
  const counts = () => page.evaluate(() => Object.assign({}, stream.counts));

  // Orbit: a drag away from the light's handle.
  let box = await (await page.$('#overlay')).boundingBox();
  const handle = await page.evaluate(() => project(state.lights[0].pos));
  // The image's quarter farthest from the light's handle.
  const sx = handle.x < info.width / 2 ? 0.75 : 0.25, sy = handle.y < info.height / 2 ? 0.75 : 0.25;
  const start = [box.x + sx * box.width, box.y + sy * box.height];
  const c0 = await camera(), sum0 = await imageSum(), n0 = await counts();
  await page.mouse.move(...start);
  await page.mouse.down();
  for (let i = 1; i <= 10; ++i) { await page.mouse.move(start[0] - 6 * i, start[1] + 2 * i); await sleep(30); }
  await page.mouse.up();
  await until(idle, 'the frames after the orbit');
  const c1 = await camera(), n1 = await counts();
  const turned = Math.acos(Math.max(-1, Math.min(1,
    c0.worldFromCamera[6] * c1.worldFromCamera[6] + c0.worldFromCamera[7] * c1.worldFromCamera[7] +
    c0.worldFromCamera[8] * c1.worldFromCamera[8]))) * 180 / Math.PI;
  check(turned > 5, `dragging the image orbits the camera (turned ${turned.toFixed(1)}°, eye moved ${distance(c0.eye, c1.eye).toFixed(3)})`);
  check(c1.worldFromCamera[1] === 0, 'the orbit keeps the horizon level (the right axis has no Y)');
  check(n1.jpeg > n0.jpeg, `moving frames came while orbiting (${n1.jpeg - n0.jpeg} JPEG)`);
  check(n1.finals > n0.finals, 'a final frame came when the camera stopped');
  check((await imageSum()) !== sum0, 'the image changed with the camera');
  check(JSON.stringify(await lightsNow()) === JSON.stringify(lightsBefore), 'the lights stayed where they are');
  const spec = await page.$eval('#cameraSpec', (e) => e.value);
  check(/^eye=\S+ target=\S+ up=\S+ fov=\S+$/.test(spec), `the page shows the camera as relume-player --camera takes it (${spec})`);

  // The frame on screen is the server's frame of that camera (POST /api/frame, same spec).
  const same = await page.evaluate(async (specNow) => {
    const body = requestBody(state.lights, { camera: specNow });
    const res = await fetch('api/frame', { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(body) });
    const bitmap = await createImageBitmap(await res.blob());
    const c = document.createElement('canvas'); c.width = bitmap.width; c.height = bitmap.height;
    const ctx = c.getContext('2d'); ctx.drawImage(bitmap, 0, 0);
    const a = ctx.getImageData(0, 0, c.width, c.height).data;
    const img = document.getElementById('image');
    const b = img.getContext('2d').getImageData(0, 0, img.width, img.height).data;
    let diff = 0;
    for (let i = 0; i < a.length; ++i) diff = Math.max(diff, Math.abs(a[i] - b[i]));
    return diff;
  }, spec);
  check(same === 0, `the final frame shown is the server's frame of the page's camera (largest difference ${same})`);

  // Pan (shift-drag): the eye moves in the image plane, the view direction stays.
  {
    const before = await camera();
    await page.keyboard.down('Shift');
    await page.mouse.move(...start);
    await page.mouse.down();
    for (let i = 1; i <= 6; ++i) { await page.mouse.move(start[0] + 5 * i, start[1]); await sleep(30); }
    await page.mouse.up();
    await page.keyboard.up('Shift');
    await until(idle, 'the frames after the pan');
    const after = await camera();
    const sameAxes = after.worldFromCamera.every((v, i) => Math.abs(v - before.worldFromCamera[i]) < 1e-9);
    check(distance(before.eye, after.eye) > 1e-3 && sameAxes, `shift-drag pans (eye moved ${distance(before.eye, after.eye).toFixed(3)}, axes kept)`);
  }

  // Dolly (wheel, away from the handle): the eye moves along its view axis.
  {
    const before = await camera();
    await page.mouse.move(...start);
    for (let i = 0; i < 3; ++i) { await page.mouse.wheel({ deltaY: -100 }); await sleep(40); }
    await until(idle, 'the frames after the dolly');
    const after = await camera();
    const f = [-before.worldFromCamera[6], -before.worldFromCamera[7], -before.worldFromCamera[8]];
    const d = [after.eye[0] - before.eye[0], after.eye[1] - before.eye[1], after.eye[2] - before.eye[2]];
    const along = d[0] * f[0] + d[1] * f[1] + d[2] * f[2];
    check(along > 1e-3 && Math.abs(along - Math.hypot(...d)) < 1e-6, `the wheel dollies forward (${along.toFixed(3)})`);
  }

  // Walk: W held moves the eye forward in the horizontal plane; the frames
  // painted meanwhile, per second, measured.
  {
    const before = await camera(), n = await counts();
    await page.focus('#overlay').catch(() => {});
    const t0 = await page.evaluate(() => performance.now());
    await page.keyboard.down('KeyW');
    await sleep(1000 * walkSeconds);
    const t1 = await page.evaluate(() => performance.now());
    await page.keyboard.up('KeyW');
    const painted = await page.evaluate((a, b) => stream.paints.filter((p) => p.at >= a && p.at <= b), t0, t1);
    const serverMs = painted.map((p) => p.serverMs).sort((x, y) => x - y);
    console.log(`measure: walking at ${info.width}×${info.height}: ${(1000 * painted.length / (t1 - t0)).toFixed(1)} ` +
                `frames/s painted over ${((t1 - t0) / 1000).toFixed(2)} s (server render + encode median ` +
                `${serverMs.length ? serverMs[serverMs.length >> 1].toFixed(1) : '–'} ms)`);
    await until(idle, 'the frames after the walk');
    const after = await camera(), m = await counts();
    const f = [-before.worldFromCamera[6], 0, -before.worldFromCamera[8]];
    const d = [after.eye[0] - before.eye[0], after.eye[1] - before.eye[1], after.eye[2] - before.eye[2]];
    check(d[0] * f[0] + d[2] * f[2] > 0 && Math.abs(d[1]) < 1e-9,
          `W walks forward, level (moved ${Math.hypot(...d).toFixed(3)})`);
    check(m.frames > n.frames, `frames came while walking (${m.frames - n.frames})`);
  }

  // Place from the moved camera: the light lands off the surface seen at the click.
  {
    await page.click('#placeMode');
    box = await (await page.$('#overlay')).boundingBox();
    const at = [box.x + 0.5 * box.width, box.y + 0.5 * box.height];
    const specNow = await page.$eval('#cameraSpec', (e) => e.value);
    const pick = await page.evaluate(async (s) => (await fetch('api/pick', { method: 'POST',
      headers: { 'Content-Type': 'application/json' },
      body: JSON.stringify({ x: 0.5 * state.info.width, y: 0.5 * state.info.height, camera: s }) })).json(), specNow);
    const unplaced = JSON.stringify((await lightsNow())[0]);
    await page.mouse.click(...at);
    // The page picks (POST /api/pick), then moves the light and renders.
    await until(async () => JSON.stringify((await lightsNow())[0]) !== unplaced, 'the placed light');
    await until(idle, 'the placed light\'s frame');
    const placed = (await lightsNow())[0];
    const offset = Number(await page.$eval('#placeOffset', (e) => e.value));
    const expected = pick.hit ? pick.pos.map((p, i) => p + offset * pick.normal[i]) : null;
    check(pick.hit && distance(placed, expected) < 0.02,  // the click is within a pixel of the centre
          `Place puts the light ${offset} along the normal of the surface the moved camera sees (${placed.map((v) => v.toFixed(3))}` +
          (expected ? `, expected ${expected.map((v) => v.toFixed(3))})` : ', the pick missed)'));
    await page.click('#placeMode');
  }

  // Export: the lightmap EXR and the lit glb, into --export-dir.
  for (const [id, pattern] of [['#exportLightmaps', /^view_lightmap_\d+\.exr$/], ['#exportGlb', /^view_lit_\d+\.glb$/]]) {
    await page.$eval('#exportInfo', (e) => { e.textContent = ''; });
    await page.click(id);
    await until(async () => /wrote/.test(await page.$eval('#exportInfo', (e) => e.textContent)), `the export of ${id}`);
    const files = fs.readdirSync(exportDir).filter((f) => pattern.test(f));
    check(files.length === 1 && fs.statSync(path.join(exportDir, files[0])).size > 0,
          `${id} writes ${files[0] || pattern} into --export-dir`);
  }
  const glb = fs.readdirSync(exportDir).find((f) => f.endsWith('.glb'));
  if (glb) check(fs.readFileSync(path.join(exportDir, glb)).subarray(0, 4).toString() === 'glTF', 'the glb starts with glTF\'s magic');

  // Record a walk: each frame carries the camera; relume-player plays it.
  await page.click('#record');
  await page.keyboard.down('KeyD');
  await sleep(300);
  await page.keyboard.up('KeyD');
  await until(idle, 'the recorded walk');
  await page.click('#record');
  const trajectory = (await until(() => fs.readdirSync(downloads).find((f) => f.endsWith('-trajectory.json')), 'the trajectory download'));
  if (trajectory) {
    const frames = JSON.parse(fs.readFileSync(path.join(downloads, trajectory), 'utf8')).frames;
    check(frames.length >= 3 && frames.every((f) => typeof f.camera === 'string'),
          `the recorded walk holds ${frames.length} frames, each with its camera`);
    let played = false;
    try {
      execFileSync(path.join(binDir, 'relume-player'), [cache, '--trajectory', path.join(downloads, trajectory),
        '-o', path.join(work, 'walk_%04d.exr'), '--resolution', '80x45', '--quiet'], { stdio: 'pipe' });
      played = fs.readdirSync(work).filter((f) => /^walk_\d+\.exr$/.test(f)).length === frames.length;
    } catch (e) { console.log(String(e.stderr)); }
    check(played, 'relume-player plays the recorded walk, one EXR per frame');
  }

  // Reset: back to the cache's camera.
  await page.click('#resetCamera');
  await until(idle, 'the reset camera\'s frame');
  const reset = await camera();
  check(distance(reset.eye, info.camera.eye) < 1e-9, 'Reset camera returns to the cache\'s camera');

  await page.screenshot({ path: path.join(work, 'relume-view-surface.png'), fullPage: true });
  check(pageErrors.length === 0, `no errors in the page${pageErrors.length ? ': ' + pageErrors.join(' | ') : ''}`);
  exitCode = results.failures ? 1 : 0;
} catch (e) {
  console.log(`FAIL ${e.stack || e}`);
} finally {
  await browser.close();
  server.kill('SIGTERM');
}
console.log(results.failures || exitCode ? `surface.test: ${results.failures} check(s) failed` : 'surface.test: all checks passed');
process.exit(exitCode);
