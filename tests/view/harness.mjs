// Shared by the cell view's browser tests and scripts/screenshot.mjs: start `upsrun --serve`
// on a free loopback port, read the URL it prints, and drive Debian's Chromium headless with
// puppeteer-core (installed by scripts/setup.sh into view/page/node_modules). No test here
// waits for a fixed time: each waits for a state or an event, with generous time-outs that
// only guard against a hang.
import { spawn } from 'node:child_process';
import { createRequire } from 'node:module';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';

export const UPSRUN = process.env.UPSRUN;
export const SRC = process.env.UPS_SOURCE_DIR;
export const PAGE = process.env.UPS_PAGE_DIR || path.join(SRC, 'view/page');
const require = createRequire(path.join(PAGE, 'package.json'));
export const puppeteer = require('puppeteer-core');

export const GUARD = 60000;   // a failure guard, never a pace

export async function serve(args, opts = {}) {
  const child = spawn(UPSRUN, ['--serve', '127.0.0.1:0', ...args], { stdio: ['ignore', 'pipe', 'pipe'], ...opts });
  let out = '', err = '';
  child.stderr.on('data', (d) => { err += d; });
  const url = await new Promise((resolve, reject) => {
    const t = setTimeout(() => reject(new Error(`no URL from upsrun --serve: ${out} ${err}`)), GUARD);
    child.stdout.on('data', (d) => {
      out += d;
      const m = out.match(/cell view: (http:\/\/127\.0\.0\.1:\d+\/)\?token=([0-9a-f]+)/);
      if (m) { clearTimeout(t); resolve({ base: m[1], token: m[2] }); }
    });
    child.on('exit', (code) => reject(new Error(`upsrun --serve exited ${code}: ${out} ${err}`)));
  });
  const stop = () => new Promise((resolve) => {
    if (child.exitCode !== null) return resolve(child.exitCode);
    child.on('exit', (code) => resolve(code));
    child.kill('SIGINT');
  });
  return { ...url, child, stop, stderr: () => err };
}

export async function api(base, p) {
  const r = await fetch(base + p.replace(/^\//, ''));
  return r.json();
}
export async function post(base, body) {
  const r = await fetch(base + 'api/command', { method: 'POST', body: JSON.stringify(body) });
  return { status: r.status, ...(await r.json()) };
}
// Polls the API until pred holds (the server is on loopback: a poll is cheap).
export async function until(fn, pred, what) {
  const t0 = Date.now();
  for (;;) {
    const v = await fn();
    if (pred(v)) return v;
    if (Date.now() - t0 > GUARD) throw new Error(`timed out waiting for ${what}: ${JSON.stringify(v).slice(0, 400)}`);
    await new Promise((r) => setTimeout(r, 50));
  }
}

export async function browser() {
  const dir = fs.mkdtempSync(path.join(os.tmpdir(), 'ups-chromium-'));
  const b = await puppeteer.launch({
    executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
    headless: true,
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
      '--disable-background-networking', '--disable-component-update', '--disable-sync',
      '--use-angle=swiftshader', '--enable-unsafe-swiftshader', `--user-data-dir=${dir}`,
      '--window-size=1400,1000'],
    defaultViewport: { width: 1400, height: 1000 },
    protocolTimeout: GUARD,
  });
  const close = async () => { await b.close(); fs.rmSync(dir, { recursive: true, force: true }); };
  return { b, close };
}

// A page on the cell view that records every console error and page error.
export async function open(b, url) {
  const page = await b.newPage();
  const errors = [];
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  page.on('pageerror', (e) => errors.push(String(e)));
  page.on('requestfailed', (r) => errors.push(`request failed: ${r.url()}`));
  await page.goto(url, { waitUntil: 'load', timeout: GUARD });
  await page.waitForFunction(() => window.ups && window.ups.ready && window.ups.connected && window.ups.frames > 2, { timeout: GUARD });
  return { page, errors };
}
