// What the browser tests share: checks that print and count, waiting for a
// page state (bounded), relume-view on a free port, headless chromium.
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import path from 'node:path';
import puppeteer from 'puppeteer-core';

export const results = { failures: 0 };
export function check(ok, what) {
  console.log(`${ok ? 'ok  ' : 'FAIL'} ${what}`);
  if (!ok) results.failures++;
}
export const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
// f() until it is truthy, polled every `step` ms; a failed check after `ms`.
export async function until(f, what, ms = 20000, step = 50) {
  const end = Date.now() + ms;
  for (;;) {
    let v;
    try { v = await f(); } catch (e) { v = false; }
    if (v) return v;
    if (Date.now() > end) { check(false, `timed out waiting for ${what}`); return v; }
    await sleep(step);
  }
}

// relume-view ARGS on a free port; its first stdout line is the URL.
export async function startServer(binDir, args) {
  const proc = spawn(path.join(binDir, 'relume-view'), [...args, '--port', '0', '--quiet'],
                     { stdio: ['ignore', 'pipe', 'inherit'] });
  const address = await new Promise((resolve, reject) => {
    let out = '';
    proc.stdout.on('data', (d) => { out += d; const l = out.split('\n'); if (l.length > 1) resolve(l[0].trim()); });
    proc.on('exit', (code) => reject(new Error(`relume-view exited with ${code}`)));
    setTimeout(() => reject(new Error('relume-view printed no URL in 30 s')), 30000);
  });
  return [proc, address];
}

// Debian's chromium, headless (RELUME_CHROMIUM overrides the path); exits 1
// with a line naming it when it is not there.
export async function launchBrowser(name) {
  const chromium = process.env.RELUME_CHROMIUM || '/usr/bin/chromium';
  if (!fs.existsSync(chromium)) {
    console.error(`${name}: ${chromium} not found (scripts/install-deps.sh installs Debian's chromium)`);
    process.exit(1);
  }
  return puppeteer.launch({
    executablePath: chromium,
    headless: true,
    args: ['--no-sandbox', '--disable-gpu', '--disable-dev-shm-usage'],
  });
}

// A page of `browser` at 1280 × `height`, its errors collected (uncaught
// exceptions and console errors), and a CDP session to it.
export async function openPage(browser, height) {
  const page = await browser.newPage();
  await page.setViewport({ width: 1280, height });
  const pageErrors = [];
  page.on('pageerror', (e) => pageErrors.push(e.message));
  page.on('console', (m) => { if (m.type() === 'error') pageErrors.push(m.text()); });
  const cdp = await page.createCDPSession();
  return { page, pageErrors, cdp };
}

// WORK emptied, with WORK/exports (relume-view --export-dir) and
// WORK/downloads (the page's downloads) made.
export function freshWorkDirs(work) {
  fs.rmSync(work, { recursive: true, force: true });
  const exportDir = path.join(work, 'exports'), downloads = path.join(work, 'downloads');
  fs.mkdirSync(exportDir, { recursive: true });
  fs.mkdirSync(downloads, { recursive: true });
  return { exportDir, downloads };
}

// The sum of the page's #image canvas' RGB bytes (0: nothing drawn yet).
export function imageSum(page) {
  return page.evaluate(() => {
    const c = document.getElementById('image');
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let s = 0;
    for (let i = 0; i < d.length; i += 4) s += d[i] + d[i + 1] + d[i + 2];
    return s;
  });
}
