// relume-view's frame stream as a user sees it, in Debian's chromium
// (headless, puppeteer-core): a drag whose mouse moves go through CDP
// Input.dispatchMouseEvent at a fixed rate (60 moves/s unless --rate says
// otherwise; not puppeteer's paced mouse), each move a light change the page
// sends on its WebSocket. The page times each change to the moment the image
// of a state that includes it is painted (the requestAnimationFrame after the
// image was drawn, view.js painted()); this prints p50 / p95 latency, frames
// painted per second while dragging, and the time from the last move to the
// final frame on screen. Checked (never the times): frames arrive, JPEG while
// moving, PNG when still, the final pass shown.
//
// Usage: node stream.test.mjs BIN_DIR CACHE WORK_DIR [options]
//   --build SCENE      CACHE missing: build it first, the README's job
//                      (relume-precompute SCENE -o CACHE --trees-per-key 8 --spp 4)
//   --rate HZ          mouse moves per second (default 60)
//   --seconds S        the drag's length (default 2)
//   --screenshots DIR  also writes stream-drag.png (mid-drag) and stream-final.png
//   --json FILE        the figures as JSON
//   --args "A B"       more relume-view arguments (e.g. "--threads 2")
// Exits 0 when every check holds, 1 with one line per failed check otherwise.
import { execFileSync } from 'node:child_process';
import fs from 'node:fs';
import path from 'node:path';
import { check, launchBrowser, openPage, results, sleep, startServer, until } from './harness.mjs';

const argv = process.argv.slice(2);
const [binDir, cache, work] = argv;
const option = (name, fallback) => {
  const i = argv.indexOf(name);
  return i > 0 && i + 1 < argv.length ? argv[i + 1] : fallback;
};
if (!binDir || !cache || !work) {
  console.error('usage: node stream.test.mjs BIN_DIR CACHE WORK_DIR [--build SCENE] [--rate HZ] ' +
                '[--seconds S] [--screenshots DIR] [--json FILE] [--args "A B"]');
  process.exit(2);
}
const rate = Number(option('--rate', '60'));
const seconds = Number(option('--seconds', '2'));
const screenshots = option('--screenshots', '');
const jsonOut = option('--json', '');
const extraArgs = option('--args', '').split(' ').filter((a) => a);
if (!(rate > 0) || !(seconds > 0)) {
  console.error('stream.test: --rate and --seconds: expected positive numbers');
  process.exit(2);
}
fs.mkdirSync(work, { recursive: true });
const scene = option('--build', '');
if (!fs.existsSync(path.join(cache, 'manifest.rlm'))) {
  if (!scene) {
    console.error(`stream.test: ${cache}: not a cache (give --build SCENE to build one)`);
    process.exit(1);
  }
  execFileSync(path.join(binDir, 'relume-precompute'),
               [scene, '-o', cache, '--trees-per-key', '8', '--spp', '4', '--force', '--quiet', '--no-sync'],
               { stdio: 'inherit' });
}

const [server, url] = await startServer(binDir, [cache, ...extraArgs]);
const browser = await launchBrowser('stream.test');
let exitCode = 1;
try {
  const { page, pageErrors, cdp } = await openPage(browser, 900);
  await page.goto(url);
  const final = () => page.evaluate(() => stream.last !== null && stream.last.final && stream.last.seq === stream.seq &&
                                          !stream.drawing && stream.next === null);
  await until(() => page.evaluate(() => stream.open), 'the frame stream to open');
  await until(final, 'the first final frame');
  const info = await page.evaluate(() => state.info);
  check(await page.evaluate(() => stream.counts.frames > 0), 'frames arrive on the socket');
  check((await page.$eval('#passInfo', (e) => e.dataset.final)) === '1', 'the page shows the final pass');

  const box = await (await page.$('#overlay')).boundingBox();
  const toScreen = (p) => [box.x + p.x * box.width / info.width, box.y + p.y * box.height / info.height];
  const mouse = (type, x, y) => cdp.send('Input.dispatchMouseEvent',
    { type, x, y, button: 'left', buttons: type === 'mouseReleased' ? 0 : 1, clickCount: 1 });
  // A drag on a small ellipse around the light's handle (stays in the room):
  // the moves dispatched at absolute times t0 + i / rate, not waiting for
  // the page to take each (a busy page must not slow the hand); their
  // acknowledgements are awaited at the end.
  async function drag(moves, onMove) {
    const [hx, hy] = toScreen(await page.evaluate(() => project(state.lights[0].pos)));
    const rx = 0.05 * box.width, ry = 0.03 * box.height;
    await mouse('mouseMoved', hx, hy);
    await mouse('mousePressed', hx, hy);
    const start = Date.now();
    const t0 = await page.evaluate(() => performance.now());
    let late = 0;
    const sent = [];
    for (let i = 1; i <= moves; ++i) {
      const due = start + (1000 * i) / rate;
      const wait = due - Date.now();
      if (wait > 0) await sleep(wait); else if (wait < -1000 / rate) late++;
      const a = (2 * Math.PI * i) / Math.max(1, moves);
      sent.push(mouse('mouseMoved', hx + rx * Math.sin(a), hy + ry * (1 - Math.cos(a))));
      if (onMove) await onMove(i);
    }
    const dispatchMs = Date.now() - start;
    await Promise.all(sent);
    const t1 = await page.evaluate(() => performance.now());
    await mouse('mouseReleased', hx, hy);
    return { t0, t1, late, dispatchMs };
  }

  // The measured drag.
  const moves = Math.max(2, Math.round(rate * seconds));
  await page.evaluate(() => { state.shown = []; stream.paints = []; });
  const seqBefore = await page.evaluate(() => stream.seq);
  const d = await drag(moves);
  await until(final, 'the final frame after the drag', 30000, 5);
  // Chromium coalesces mouse moves that arrive within one of its frames:
  // the page makes a light change (a state sent) per move event it gets.
  const statesSent = (await page.evaluate(() => stream.seq)) - seqBefore;
  const shown = await page.evaluate(() => state.shown.slice());
  const paints = await page.evaluate(() => stream.paints.slice());
  const changes = shown.filter((s) => s.at >= d.t0);
  const latencies = changes.map((s) => s.latency).sort((x, y) => x - y);
  const pct = (q) => latencies[Math.min(latencies.length - 1, Math.floor(q * latencies.length))];
  const during = paints.filter((p) => p.at >= d.t0 && p.at <= d.t1);
  const finalPaint = paints.filter((p) => p.final).pop();
  const m = {
    width: info.width, height: info.height, trees: info.trees, compact: info.playsCompact,
    movesPerSecond: (1000 * moves) / d.dispatchMs, moves, movesLate: d.late,
    changes: statesSent, changesShown: changes.length, latencyP50: pct(0.5), latencyP95: pct(0.95), latencyMax: latencies[latencies.length - 1],
    framesPerSecond: (1000 * during.length) / (d.t1 - d.t0),
    jpegWhileDragging: during.filter((p) => p.format === 'jpeg').length,
    finalMsAfterLastMove: finalPaint ? finalPaint.at - d.t1 : null,
    finalFormat: finalPaint ? finalPaint.format : null,
    passesAfterDrag: paints.filter((p) => p.at > d.t1).map((p) => `${p.kind}${p.final ? '*' : ''}`).join(' '),
  };
  // Where a moving frame's time goes, medians over the drag's frames painted
  // (page clock): change → message arrived (the server's render and encode,
  // the socket), → decode started (waiting for the decode before it), →
  // decoded, → drawn, → painted (the next animation frame).
  const own = during.filter((p) => p.changedAt !== null && p.changedAt !== undefined);
  const median = (f) => {
    const v = own.map(f).sort((x, y) => x - y);
    return v.length ? v[v.length >> 1] : null;
  };
  m.split = {
    frames: own.length,
    server: median((p) => p.serverMs),
    toArrival: median((p) => p.arrivedAt - p.changedAt),
    waitDecode: median((p) => p.decodeAt - p.arrivedAt),
    decode: median((p) => p.decodedAt - p.decodeAt),
    draw: median((p) => p.drawnAt - p.decodedAt),
    toPaint: median((p) => p.at - p.drawnAt),
    total: median((p) => p.at - p.changedAt),
  };
  // The moving frames' resolution factors (relume-view --moving-budget), frames per factor.
  m.scales = {};
  for (const p of during) m.scales[p.scale] = (m.scales[p.scale] || 0) + 1;
  const f1 = (v) => (v === null || v === undefined ? '–' : v.toFixed(1));
  console.log('| cache | moves/s | light changes shown / moves | p50 ms | p95 ms | max ms | frames/s shown | final after last move, ms |');
  console.log('| --- | --- | --- | --- | --- | --- | --- | --- |');
  console.log(`| ${m.width}×${m.height}, ${m.trees} trees${m.compact ? ', compact' : ''} | ${f1(m.movesPerSecond)} | ` +
              `${m.changesShown} / ${m.moves} | ${f1(m.latencyP50)} | ${f1(m.latencyP95)} | ${f1(m.latencyMax)} | ` +
              `${f1(m.framesPerSecond)} | ${f1(m.finalMsAfterLastMove)} |`);
  console.log(`passes after the drag: ${m.passesAfterDrag}`);
  const sp = m.split;
  console.log(`a moving frame's own state, medians over ${sp.frames} frames (ms): change → arrived ` +
              `${f1(sp.toArrival)} (server render + encode ${f1(sp.server)}), waiting to decode ` +
              `${f1(sp.waitDecode)}, decode ${f1(sp.decode)}, draw ${f1(sp.draw)}, to the paint ` +
              `${f1(sp.toPaint)}; change → paint ${f1(sp.total)}`);
  console.log(`moving frames painted per resolution factor: ${JSON.stringify(m.scales)}`);
  if (jsonOut) fs.writeFileSync(jsonOut, JSON.stringify(m, null, 1));
  check(m.movesPerSecond >= 0.9 * rate, `the input path delivered ${f1(m.movesPerSecond)} moves/s (asked ${rate})`);
  check(changes.length === statesSent && statesSent > 0,
        `every light change reached the screen (${changes.length} of ${statesSent} from ${moves} moves)`);
  check(m.jpegWhileDragging > 0, `JPEG frames while dragging (${m.jpegWhileDragging} of ${during.length})`);
  check(m.finalFormat === 'png', 'the still frame is a PNG');
  check((await page.$eval('#passInfo', (e) => e.dataset.final)) === '1' &&
        /final/.test(await page.$eval('#passInfo', (e) => e.textContent)), 'the page shows the final pass');

  if (screenshots) {
    fs.mkdirSync(screenshots, { recursive: true });
    const stack = await (await page.$('#viewport')).boundingBox();
    const clip = { x: stack.x, y: stack.y, width: Math.min(stack.width, box.width + 8),
                   height: Math.min(stack.height, box.height + 40) };
    await page.evaluate(() => { stream.paints = []; });
    await drag(Math.round(rate), async (i) => {
      if (i === Math.round(rate / 2)) {
        await until(() => page.evaluate(() => stream.last && !stream.last.final), 'a moving frame', 5000);
        await page.screenshot({ path: path.join(screenshots, 'stream-drag.png'), clip });
      }
    });
    await until(final, 'the final frame after the screenshot drag');
    await page.screenshot({ path: path.join(screenshots, 'stream-final.png'), clip });
    console.log(`screenshots: ${path.join(screenshots, 'stream-drag.png')}, stream-final.png`);
  }
  check(pageErrors.length === 0, `no page errors${pageErrors.length ? ': ' + pageErrors.join('; ') : ''}`);
  exitCode = results.failures === 0 ? 0 : 1;
} catch (e) {
  console.log(`FAIL ${e.stack || e}`);
} finally {
  await browser.close();
  server.kill('SIGTERM');
}
process.exit(exitCode);
