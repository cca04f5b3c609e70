// relume-view's page in Debian's chromium (headless), driven by puppeteer-core:
// the page shows frames, follows a dragged light, places a light on a clicked
// surface, changes exposure and layer, adds lights, saves and compares
// alternatives, exports the EXR and the light set, and records a trajectory
// that relume-player reads; on a second server with --grow (a copy of the
// cache), online (paper) mode: a dragged and released light's frame gets
// trees shot where it is, its status line showing them and the estimated
// error. Usage:
//   node view.test.mjs BIN_DIR CACHE WORK_DIR
// Exits 0 when every check holds, 1 with one line per failed check otherwise.
import { execFileSync } from 'node:child_process';
import fs from 'node:fs';
import path from 'node:path';
import { check, freshWorkDirs, imageSum as pageImageSum, launchBrowser, openPage, results, sleep,
         startServer, until } from './harness.mjs';

const [binDir, cache, work] = process.argv.slice(2);
if (!binDir || !cache || !work) {
  console.error('usage: node view.test.mjs BIN_DIR CACHE WORK_DIR');
  process.exit(2);
}
const { exportDir, downloads } = freshWorkDirs(work);

const [server, url] = await startServer(binDir, [cache, '--export-dir', exportDir]);
let grower = null;
check(/^http:\/\/127\.0\.0\.1:\d+\/$/.test(url), `relume-view prints its URL (${url})`);

const browser = await launchBrowser('view.test');
let exitCode = 1;
try {
  const { page, pageErrors, cdp } = await openPage(browser, 1000);
  await cdp.send('Browser.setDownloadBehavior', { behavior: 'allow', downloadPath: downloads });
  await page.goto(url);

  // Frames: the canvas fills with the rendered image.
  const imageSum = () => pageImageSum(page);
  // Frames come through the frame stream once its socket is open, else
  // through POST /api/frame and /api/passes (view.js): count and wait for both.
  const frameCount = () => page.evaluate(() => token + stream.counts.frames);
  const idle = () => page.evaluate(() => inflight === null && !dirty &&
    (!streamUsable() || (stream.sent.length === 0 && !stream.drawing && stream.next === null &&
                         stream.last !== null && stream.last.final && stream.last.seq === stream.seq)));
  await until(async () => (await page.$eval('#status', (e) => e.textContent)) === 'ready', 'the first frame');
  const info = await page.evaluate(() => state.info);
  check(info.width > 0 && info.keys.length > 0, `info: ${info.width}×${info.height}, ${info.keys.length} keys, ${info.trees} trees`);
  // 'ready' comes with the frame's statistics, a moment before its PNG is
  // decoded and drawn (view.js): wait for the drawing, bounded, rather than
  // race it (on a slow machine the canvas was still blank here).
  const first = await until(async () => await imageSum(), 'the first frame drawn');
  check(first > 0, 'the first frame is drawn (not black)');
  check(/ms/.test(await page.$eval('#frameMs', (e) => e.textContent)), 'the frame time is shown');
  check(/coverage \d/.test(await page.$eval('#coverage', (e) => e.textContent)), 'the coverage is shown');
  await until(async () => /exact|final/.test(await page.$eval('#passInfo', (e) => e.textContent)), 'the exact pass');

  // Drag the light's handle: the light moves, a new frame comes.
  let box = await (await page.$('#overlay')).boundingBox();
  const toScreen = (p) => [box.x + p.x * box.width / info.width, box.y + p.y * box.height / info.height];
  const handle = await page.evaluate(() => project(state.lights[0].pos));
  const before = await page.evaluate(() => state.lights[0].pos.slice());
  const framesBefore = await frameCount();
  const [hx, hy] = toScreen(handle);
  await page.mouse.move(hx, hy);
  await page.mouse.down();
  // A few pixels left and down: the light stays inside the room.
  for (let i = 1; i <= 6; ++i) { await page.mouse.move(hx - 0.5 * i * box.width / info.width, hy + 0.3 * i * box.height / info.height); await sleep(30); }
  await page.mouse.up();
  await until(idle, 'the frames after the drag');
  const after = await page.evaluate(() => state.lights[0].pos.slice());
  const moved = Math.hypot(after[0] - before[0], after[1] - before[1], after[2] - before[2]);
  check(moved > 1e-3, `dragging the handle moves the light (by ${moved.toFixed(4)})`);
  const dragged = await page.evaluate(() => project(state.lights[0].pos));
  check(Math.abs(dragged.depth - handle.depth) < 1e-3 * handle.depth, 'the drag keeps the light at its view depth');
  check((await frameCount()) > framesBefore, `the drag rendered new frames (${(await frameCount()) - framesBefore})`);
  const afterDrag = await imageSum();
  check(afterDrag !== first, 'the image changed with the light');

  // A drag as a hand makes it: 60 mouse moves 16 ms apart (a 60 Hz mouse),
  // a light change each. Measured, not asserted (tests never assert on time):
  // from a light change to its frame on screen (performance.now() in the
  // page, view.js noteShown), and the frames shown per second while dragging.
  {
    const h = toScreen(await page.evaluate(() => project(state.lights[0].pos)));
    await page.evaluate(() => { state.shown = []; });
    await page.mouse.move(h[0], h[1]);
    await page.mouse.down();
    const t0 = await page.evaluate(() => performance.now());
    for (let i = 1; i <= 60; ++i) {
      const a = (2 * Math.PI * i) / 60;  // a small circle around the handle, in the room
      await page.mouse.move(h[0] + 4 * Math.sin(a) * box.width / info.width,
                            h[1] + 3 * (1 - Math.cos(a)) * box.height / info.height);
      await sleep(16);
    }
    const t1 = await page.evaluate(() => performance.now());
    await page.mouse.up();
    await until(idle, 'the frames after the measured drag');
    const shown = await page.evaluate(() => state.shown.slice());
    const during = shown.filter((f) => f.at <= t1);
    const latencies = shown.map((f) => f.latency).sort((x, y) => x - y);
    const pct = (q) => latencies[Math.min(latencies.length - 1, Math.floor(q * latencies.length))];
    const measure = { frames: shown.length, dragMs: t1 - t0, framesPerSecond: (1000 * during.length) / (t1 - t0),
                      latencyP50: pct(0.5), latencyP95: pct(0.95), latencyMax: latencies[latencies.length - 1],
                      compact: info.playsCompact, width: info.width, height: info.height };
    fs.writeFileSync(path.join(work, 'latency.json'), JSON.stringify(measure, null, 1));
    console.log(`measure: ${info.width}×${info.height}${info.playsCompact ? ', compact' : ''}: light change to frame ` +
                `on screen p50 ${measure.latencyP50.toFixed(1)} ms, p95 ${measure.latencyP95.toFixed(1)} ms, ` +
                `max ${measure.latencyMax.toFixed(1)} ms over ${shown.length} frames; ` +
                `${measure.framesPerSecond.toFixed(1)} frames/s shown while dragging (${measure.dragMs.toFixed(0)} ms)`);
    check(during.length >= 2, `frames were shown while dragging (${during.length})`);
    check(/light to screen \d+ ms/.test(await page.$eval('#latency', (e) => e.textContent)), 'the page shows its latency');
  }

  // Exposure and layer.
  await page.$eval('#exposure', (e) => { e.value = '2'; e.dispatchEvent(new Event('input')); });
  await until(idle, 'the frame at +2 stops');
  const brighter = await imageSum();
  check(brighter > afterDrag, `+2 stops is brighter (${brighter} > ${afterDrag})`);
  await page.select('#layer', 'indirect');
  await until(idle, 'the indirect layer');
  const indirect = await imageSum();
  check(indirect < brighter && indirect > 0, 'the indirect layer alone is darker than combined');
  await page.select('#layer', 'combined');
  await page.$eval('#exposure', (e) => { e.value = '0'; e.dispatchEvent(new Event('input')); });
  await until(idle, 'back to combined');

  // Place: click the middle of the image, the light goes onto that surface.
  await page.click('#placeMode');
  const pick = await page.evaluate(async (x, y) => (await fetch('api/pick', { method: 'POST', body: JSON.stringify({ x, y }) })).json(),
                                   info.width / 2, info.height * 0.8);
  const [px, py] = toScreen({ x: info.width / 2, y: info.height * 0.8 });
  const offset = Number(await page.$eval('#placeOffset', (e) => e.value));
  const expected = pick.pos.map((c, i) => c + offset * pick.normal[i]);
  const placedError = async () => {
    const placed = await page.evaluate(() => state.lights[0].pos.slice());
    return Math.hypot(...placed.map((c, i) => c - expected[i]));
  };
  await page.mouse.click(px, py);
  await until(async () => (await placedError()) < 1e-2, 'the placed light', 5000);
  await until(idle, 'the frame of the placed light');
  const error = await placedError();
  check(pick.hit && error < 1e-2, `Place puts the light ${offset} along the clicked surface's normal (off by ${error.toExponential(2)})`);
  await page.click('#placeMode');

  // A second light, coloured: two coverages, two handles.
  await page.click('#addLight');
  await until(idle, 'the frame with two lights');
  check((await page.evaluate(() => state.lights.length)) === 2, 'Add light gives two lights');
  check((await page.$eval('#coverage', (e) => e.textContent)).split(',').length === 2, 'two coverages shown');
  await page.$$eval('.light.selected input[type=color]', (els) => { els[0].value = '#ff4000'; els[0].dispatchEvent(new Event('input')); });
  await until(idle, 'the coloured light');
  const colour = await page.evaluate(() => state.lights[1].color);
  check(colour[0] === 1 && colour[2] === 0 && colour[1] > 0 && colour[1] < 0.1, `the picker sets a linear colour (${colour.map((c) => c.toFixed(3))})`);

  // Alternatives: save, change, compare A | B.
  await page.$eval('#setName', (e) => { e.value = 'warm'; });
  await page.click('#saveSet');
  check((await page.$$eval('#sets li', (l) => l.length)) === 1, 'Save set lists the set');
  await page.click('.light.selected button'); // Remove the second light
  await until(idle, 'one light again');
  await page.evaluate(() => { state.compareB = 'warm'; renderSets(); });
  await page.select('#compare', 'split');
  await until(idle, 'the A | B frames');
  const bShown = await page.evaluate(() => {
    const b = document.getElementById('imageB');
    const d = b.getContext('2d').getImageData(0, 0, b.width, b.height).data;
    return !b.hidden && d.some((v, i) => i % 4 !== 3 && v > 0);
  });
  check(bShown, 'the split view shows B beside A');
  await page.select('#compare', 'off');
  await page.evaluate(() => { state.lights = cloneLights(state.sets.warm.map(lightFromJson)); refresh(true); });
  await until(idle, 'the loaded set');
  check((await page.evaluate(() => state.lights.length)) === 2, 'a saved set loads back');

  // Export: the EXR on the server, the light set as trajectory JSON.
  await page.click('#exportExr');
  await until(async () => /wrote/.test(await page.$eval('#exportInfo', (e) => e.textContent)), 'the export');
  check(fs.existsSync(path.join(exportDir, 'warm.exr')), 'Export EXR writes warm.exr into --export-dir');
  await page.click('#exportJson');
  const setJson = path.join(downloads, 'warm.json');
  await until(() => fs.existsSync(setJson), 'the light set download');
  const play = (trajectory, out) => {
    try {
      execFileSync(path.join(binDir, 'relume-player'), [cache, '--trajectory', trajectory, '-o', out, '--quiet'], { stdio: 'pipe' });
      return true;
    } catch (e) { console.log(String(e.stderr)); return false; }
  };
  check(play(setJson, path.join(work, 'set.exr')), 'relume-player --trajectory plays the exported light set');

  // Record a drag: a trajectory relume-player plays frame by frame.
  await page.click('#record');
  box = await (await page.$('#overlay')).boundingBox();  // clicking may have scrolled the page
  const h2 = toScreen(await page.evaluate(() => project(state.lights[0].pos)));
  await page.mouse.move(h2[0], h2[1]);
  await page.mouse.down();
  for (let i = 1; i <= 5; ++i) { await page.mouse.move(h2[0] + 0.5 * i * box.width / info.width, h2[1]); await sleep(40); }
  await page.mouse.up();
  await until(idle, 'the recorded frames');
  await page.click('#record');
  const trajectory = path.join(downloads, 'warm-trajectory.json');
  await until(() => fs.existsSync(trajectory), 'the trajectory download');
  const frames = JSON.parse(fs.readFileSync(trajectory, 'utf8')).frames;
  check(frames.length >= 3, `the recording holds the drag (${frames.length} frames)`);
  check(play(trajectory, path.join(work, 'rec_%04d.exr')) &&
        fs.readdirSync(work).filter((f) => /^rec_\d+\.exr$/.test(f)).length === frames.length,
        'relume-player plays the recorded trajectory, one EXR per frame');

  await page.screenshot({ path: path.join(work, 'relume-view.png'), fullPage: true });

  // Online (paper) mode, on a --grow server of a copy of the cache (it grows).
  {
    const growCache = path.join(work, 'grow-cache');
    fs.cpSync(cache, growCache, { recursive: true });
    let growUrl;
    [grower, growUrl] = await startServer(binDir, [growCache, '--grow', '--grow-threads', '1', '--window', '8', '--converge-trees', '96']);
    const p2 = await browser.newPage();
    await p2.setViewport({ width: 1280, height: 1000 });
    p2.on('pageerror', (e) => pageErrors.push(e.message));
    p2.on('console', (m) => { if (m.type() === 'error') pageErrors.push(m.text()); });
    await p2.goto(growUrl);
    await until(async () => /^ready/.test(await p2.$eval('#status', (e) => e.textContent)), 'the --grow page\'s first frame');
    const modes = await p2.$$eval('#mode option', (os) => os.map((o) => o.value));
    check(modes.join() === 'view,online,grow', `with --grow the page offers the live modes (${modes.join(', ')})`);
    await p2.select('#mode', 'online');
    const status = () => p2.$eval('#status', (e) => e.textContent);
    const online = /online \(paper\): (\d+) trees, estimated error (unknown|[\d.]+ %)/;
    await until(async () => online.test(await status()), 'an online frame');
    const b2 = await (await p2.$('#overlay')).boundingBox();
    const info2 = await p2.evaluate(() => state.info);
    const at = await p2.evaluate(() => project(state.lights[0].pos));
    const [gx, gy] = [b2.x + at.x * b2.width / info2.width, b2.y + at.y * b2.height / info2.height];
    await p2.mouse.move(gx, gy);
    await p2.mouse.down();
    for (let i = 1; i <= 8; ++i) { await p2.mouse.move(gx - 0.4 * i * b2.width / info2.width, gy + 0.2 * i * b2.height / info2.height); await sleep(40); }
    await p2.mouse.up();
    // Released: the page asks for the still light's frame again as trees
    // arrive. The window of 8 shots holds the drag's last; the still light's
    // keys go beyond it, to 96.
    const seen = [];
    await until(async () => {
      const m = online.exec(await status());
      if (m) seen.push({ trees: Number(m[1]), error: m[2] });
      return m && Number(m[1]) >= 64 && m[2] !== 'unknown';
    }, 'the still light\'s trees', 60000);
    const last = seen[seen.length - 1] || { trees: 0, error: 'unknown' };
    check(seen.length > 0 && last.trees > seen[0].trees,
          `online (paper): the still light's trees rise (${seen.length ? seen[0].trees : '–'} → ${last.trees})`);
    check(/^[\d.]+ %$/.test(last.error), `the status line shows the estimated error (${last.error}): ${await status()}`);
    await p2.screenshot({ path: path.join(work, 'relume-view-online.png'), fullPage: true });
    await p2.close();
  }
  check(pageErrors.length === 0, `no errors in the page${pageErrors.length ? ': ' + pageErrors.join(' | ') : ''}`);
  exitCode = results.failures ? 1 : 0;
} catch (e) {
  console.log(`FAIL ${e.stack || e}`);
} finally {
  await browser.close();
  server.kill('SIGTERM');
  if (grower) grower.kill('SIGTERM');
}
console.log(results.failures || exitCode ? `view.test: ${results.failures} check(s) failed` : 'view.test: all checks passed');
process.exit(exitCode);
