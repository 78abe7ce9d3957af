// The cell view in headless Chromium (node --test; CTest label `browser`, Release tree only).
// Every wait is for a state or an event; time-outs only guard against a hang.
import { test, before, after, afterEach } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { UPSRUN, SRC, GUARD, serve, api, post, until, browser, open } from './harness.mjs';

const tmp = fs.mkdtempSync(path.join(os.tmpdir(), 'ups-view-test-'));
const listing1 = path.join(tmp, 'listing1.ups');
fs.copyFileSync(path.join(SRC, 'examples/listing1.ups'), listing1);
const SCALE = '6';   // the clock 6 times faster than the wall clock: the same set points, sooner

// The final set point of an uninterrupted run, from upsrun --trace (virtual time, same program).
function finalPose(script) {
  const csv = path.join(tmp, 'final.csv');
  execFileSync(UPSRUN, ['--trace', csv, script], { stdio: 'ignore' });
  const lines = fs.readFileSync(csv, 'utf8').trim().split('\n');
  const head = lines[0].split(','), last = lines[lines.length - 1].split(',').map(Number);
  return head.map((h, i) => [h, last[i]]).filter(([h]) => /^q\d+$/.test(h)).map(([, v]) => v);
}
const near = (a, b, tol, what) => a.forEach((v, i) => assert.ok(Math.abs(v - b[i]) <= tol, `${what}: axis ${i + 1}: ${v} vs ${b[i]}`));
const status = (base) => api(base, 'api/status');
const state = (base) => api(base, 'api/state');
const idleAfter = (base, run) => until(() => status(base), (s) => !s.busy && s.run >= run, `run ${run} to end`);

let srv, chrome, main;   // the server, the browser, and one page most tests share
before(async () => {
  srv = await serve(['--time-scale', SCALE, listing1]);
  chrome = await browser();
  main = await open(chrome.b, `${srv.base}?token=${srv.token}`);
});
// The shared page, its errors counted from the start of the test that uses it.
function shared() {
  main.errors.length = 0;
  return main;
}
afterEach(async () => {
  // the shared page takes the pendant back (a page of its own may have held it)
  if (main) await main.page.evaluate(() => window.ups.command('take', { force: true }));
  // no run of one test may reach into the next
  await post(srv.base, { cmd: 'stop', client: 'cleanup' });
  await until(() => status(srv.base), (s) => !s.busy, 'the cell at rest');
});
after(async () => {
  if (chrome) await chrome.close();
  if (srv) assert.equal(await srv.stop(), 0, 'upsrun --serve ends with 0 on SIGINT');
  fs.rmSync(tmp, { recursive: true, force: true });
});

test('the API: /api/robot is --describe-robot, /api/state has the documented fields', async () => {
  const robot = await api(srv.base, 'api/robot');
  const described = JSON.parse(execFileSync(UPSRUN, ['--describe-robot'], { encoding: 'utf8' }));
  assert.deepEqual(robot, described);
  const s = await state(srv.base);
  for (const k of ['tick', 'q', 'phi', 'tcp', 'line', 'running']) assert.ok(k in s, `state has ${k}`);
  assert.equal(s.q.length, 10);
  assert.equal(s.phi.length, 10);
  assert.equal(s.tcp.rxyz.length, 3);
  assert.equal(s.tcp.vect.length, 3);
  assert.equal(s.running, false);
});

test('without the token nothing moves; a second pendant cannot jog while the first holds it', async () => {
  const before = await state(srv.base);
  for (const cmd of ['jog', 'run', 'pause', 'resume', 'teach', 'take']) {
    const r = await post(srv.base, { cmd, client: 'intruder', space: 'actuator', axis: 2, dir: 1, step: 1, name: 'X' });
    assert.equal(r.status, 403, `${cmd} without the token: ${JSON.stringify(r)}`);
    assert.equal(r.ok, false);
  }
  const wrong = await post(srv.base, { cmd: 'jog', token: 'f'.repeat(32), client: 'intruder', axis: 2, dir: 1, step: 1 });
  assert.equal(wrong.status, 403);
  // 'first' takes the pendant over from the shared page (explicitly: force).
  const first = await post(srv.base, { cmd: 'take', token: srv.token, client: 'first', force: true });
  assert.equal(first.ok, true, JSON.stringify(first));
  await main.page.waitForFunction(() => /pendant: first/.test(document.querySelector('#holder').textContent), { timeout: GUARD });
  const second = await post(srv.base, { cmd: 'jog', token: srv.token, client: 'second', space: 'actuator', axis: 2, dir: 1, step: 1 });
  assert.equal(second.status, 409, JSON.stringify(second));
  assert.match(second.error, /held by first/);
  const takeover = await post(srv.base, { cmd: 'take', token: srv.token, client: 'second' });
  assert.equal(takeover.status, 409, 'taking over needs force');
  const st = await status(srv.base);
  assert.equal(st.holder, 'first');
  assert.equal(st.busy, false);
  const after = await state(srv.base);
  assert.deepEqual(after.q, before.q, 'the arm has not moved');
  // stop is open to any client
  assert.equal((await post(srv.base, { cmd: 'stop', client: 'anyone' })).ok, true);
  assert.equal((await post(srv.base, { cmd: 'release', token: srv.token, client: 'first' })).ok, true);
});

test('the page loads without errors, draws the arm, and the picture changes when the arm moves', async () => {
  const { page, errors } = shared();
  const shot0 = await page.$eval('#scene canvas', (c) => c.toDataURL());
  const blank = await page.evaluate(() => {   // the canvas is not one colour: something is drawn
    const c = document.querySelector('#scene canvas');
    const gl = c.getContext('webgl2') || c.getContext('webgl');
    const px = new Uint8Array(c.width * c.height * 4);
    gl.readPixels(0, 0, c.width, c.height, gl.RGBA, gl.UNSIGNED_BYTE, px);
    const colours = new Set();
    for (let i = 0; i < px.length; i += 4 * 97) colours.add((px[i] << 16) | (px[i + 1] << 8) | px[i + 2]);
    return colours.size;
  });
  assert.ok(blank > 10, `the scene has ${blank} colours`);
  // A step jog of actuator 3 from the page: the arm and the readout move.
  await page.click('input[name=space][value=actuator]');
  await page.$eval('#step', (e) => { e.value = '10'; });
  const q0 = (await state(srv.base)).q[2];
  const run0 = (await status(srv.base)).run;
  await page.click('.jog-2-plus');
  await idleAfter(srv.base, run0 + 1);
  const s1 = await state(srv.base);
  assert.ok(Math.abs(s1.q[2] - (q0 + 10)) < 1e-9, `q3 ${q0} + 10 = ${s1.q[2]}`);
  await page.waitForFunction((v) => document.querySelector('#ax-2').textContent === v.toFixed(3), { timeout: GUARD }, s1.q[2]);
  await page.waitForFunction((t) => window.ups.state && window.ups.state.tick >= t, { timeout: GUARD }, s1.tick);
  const shot1 = await page.$eval('#scene canvas', (c) => c.toDataURL());
  assert.notEqual(shot1, shot0, 'the picture changed');
  assert.deepEqual(errors, []);
});

test('a program started from the page ends at its target; its plots show its segments', async () => {
  const { page, errors } = shared();
  const run0 = (await status(srv.base)).run;
  await page.click('#run');
  await until(() => status(srv.base), (s) => s.busy && s.job === 'run', 'the run to start');
  await page.waitForSelector('#program li.current', { timeout: GUARD });
  const st = await idleAfter(srv.base, run0 + 1);
  assert.equal(st.exit, 0, st.outcome);
  const want = finalPose(listing1);
  near((await state(srv.base)).q, want, 1e-9, 'final pose');
  // Listing 1 from where the jogs left the arm: two segments, one boundary between them.
  const marks = await page.evaluate(() => window.ups.marks());
  const segs = (await api(srv.base, 'api/segments')).segments;
  assert.equal(segs.length, 2);
  assert.ok(marks.some((m) => m.kind === 'segment' && m.seg === segs[1].index), JSON.stringify(marks));
  const plotted = await page.evaluate(() => window.ups.plots().map((u) => u.data[0].length));
  assert.ok(plotted.every((n) => n > 100), `every plot has the run's ticks: ${plotted}`);
  assert.deepEqual(errors, []);
});

test('pause and resume through the page give the final pose of an uninterrupted run', async () => {
  const { page, errors } = shared();
  const want = finalPose(listing1);
  // Back to the start of listing 1 is not needed: it moves to absolute targets.
  const run0 = (await status(srv.base)).run;
  await page.click('#run');
  await until(() => state(srv.base), (s) => s.running && s.segment > 0 && s.qd.some((v) => v !== 0), 'motion');
  await page.click('#pause');
  await until(() => status(srv.base), (s) => s.paused, 'the feed hold');
  await until(() => state(srv.base), (s) => s.qd.every((v) => v === 0), 'the arm to rest in the hold');
  await page.click('#resume');
  const st = await idleAfter(srv.base, run0 + 1);
  assert.equal(st.exit, 0, st.outcome);
  near((await state(srv.base)).q, want, 1e-9, 'final pose after a pause');
  assert.deepEqual(errors, []);
});

test('teach writes the position under its name into a file the program can include', async () => {
  // The last page's pendant may not be released yet: take it over, explicitly.
  const took = await post(srv.base, { cmd: 'take', token: srv.token, client: 't', force: true });
  assert.equal(took.ok, true, JSON.stringify(took));
  const taught = await post(srv.base, { cmd: 'teach', token: srv.token, client: 't', name: 'P1' });
  assert.equal(taught.ok, true, JSON.stringify(taught));
  assert.equal((await post(srv.base, { cmd: 'teach', token: srv.token, client: 't', name: 'not a name' })).status, 409);
  const file = path.join(tmp, 'taught.ups');
  const text = fs.readFileSync(file, 'utf8');
  assert.match(text, /^P1 = actuator\(/m);
  const prog = path.join(tmp, 'use.ups');
  fs.writeFileSync(prog, 'include "taught.ups"\nprint P1[3]\n');
  const out = execFileSync(UPSRUN, ['--check', prog], { encoding: 'utf8' });
  const q3 = (await state(srv.base)).q[2];
  assert.ok(Math.abs(parseFloat(out) - q3) < 1e-5, `${out} vs ${q3}`);
  await post(srv.base, { cmd: 'release', token: srv.token, client: 't' });
});

test('replay of the finished run: the slider shows a recorded tick', async () => {
  const { page, errors } = shared();
  await page.waitForFunction(() => window.ups.replayRows > 0, { timeout: GUARD });
  const trace = await api(srv.base, 'api/trace');
  await page.$eval('#replay-slider', (e) => { e.value = '5'; e.dispatchEvent(new Event('input')); });
  await page.waitForFunction((t) => !window.ups.live && window.ups.state && window.ups.state.tick === t
    && /^tick /.test(document.querySelector('#replay-at').textContent), { timeout: GUARD }, trace.rows[5][0]);
  // A trace file of upsrun --trace, replayed on the page: row 100 shows that row's set point.
  const csv = path.join(tmp, 'replay.csv');
  execFileSync(UPSRUN, ['--driver', 'ideal', '--trace', csv, listing1], { stdio: 'ignore' });
  const rows = fs.readFileSync(csv, 'utf8').trim().split('\n');
  const input = await page.$('#replay-file');
  await input.uploadFile(csv);
  await page.waitForFunction((n) => window.ups.replaySource === 'replay.csv' && window.ups.replayRows === n, { timeout: GUARD }, rows.length - 1);
  await page.$eval('#replay-slider', (e) => { e.value = '100'; e.dispatchEvent(new Event('input')); });
  const row = rows[101].split(',').map(Number);
  await page.waitForFunction((t) => window.ups.state.tick === t, { timeout: GUARD }, row[0]);
  const shown = await page.evaluate(() => window.ups.state.q);
  near(shown, row.slice(2, 12), 1e-9, 'the replayed row');
  assert.deepEqual(errors, []);
});

test('a carriage move raises the arm in the scene with the carriage; the readout shows its height', async () => {
  // The script's file holds a carriage move for two runs (up 4 in, back to 0), then Listing 1
  // again. Every state the page shows is recorded as the next one replaces it (the scene then
  // still draws it): the base's height in the scene against the state's carriage.
  const { page, errors } = shared();
  const text = fs.readFileSync(listing1, 'utf8');
  // Back to the live view (the replay before left the page on a recorded tick).
  await page.evaluate(() => { if (!window.ups.live) document.querySelector('#replay-live').click(); });
  await page.waitForFunction(() => window.ups.live && window.ups.state && window.ups.state.carriage === 0, { timeout: GUARD });
  const s0 = await state(srv.base);
  assert.equal(s0.carriage, 0, 'the carriage at home');
  const base0 = await page.evaluate(() => window.ups.scene().base);
  await page.evaluate(() => {
    const v = window.ups;
    let cur = v.state;
    v.seen = [];
    Object.defineProperty(v, 'state', {
      configurable: true, get: () => cur,
      set: (s) => { if (cur) v.seen.push([cur.carriage, v.scene().base, v.scene().carriage]); cur = s; },
    });
  });
  try {
    for (const target of [4, 0]) {
      fs.writeFileSync(listing1, `speed 1\nacceleration 1\ndeceleration 1\ncarriage ${target}\n`);   // 3 s of the clock
      const run0 = (await status(srv.base)).run;
      await page.click('#run');
      const st = await idleAfter(srv.base, run0 + 1);
      assert.equal(st.exit, 0, st.outcome);
      await page.waitForFunction((c) => window.ups.state.carriage === c && !window.ups.state.running
        && document.querySelector('#st-carriage').textContent === `carriage ${c.toFixed(3)} in`, { timeout: GUARD }, target);
      const now = await page.evaluate(() => window.ups.scene());
      assert.ok(Math.abs(now.base[2] - (base0[2] + target)) < 1e-6, `base z ${now.base[2]} = ${base0[2]} + ${target}`);
      assert.ok(Math.abs(now.base[0] - base0[0]) < 1e-9 && Math.abs(now.base[1] - base0[1]) < 1e-9, 'the base rises straight up');
    }
  } finally {
    fs.writeFileSync(listing1, text);
    await page.evaluate(() => {
      const v = window.ups, cur = v.state;
      Object.defineProperty(v, 'state', { configurable: true, writable: true, enumerable: true, value: cur });
    });
  }
  const seen = await page.evaluate(() => window.ups.seen);
  const moving = seen.filter(([c]) => c > 0.1 && c < 3.9);
  assert.ok(moving.length >= 5, `the page showed the carriage moving: ${moving.length} states`);
  for (const [c, base, platform] of seen) {
    assert.ok(Math.abs(base[2] - (base0[2] + c)) < 1e-6, `carriage ${c}: base z ${base[2]}, expected ${base0[2] + c}`);
    assert.ok(platform && platform[2] < base[2] && base[2] - platform[2] < 10, `the platform under the base: ${platform} ${base}`);
  }
  assert.deepEqual(errors, []);
});

test('a continuous jog moves the arm until released, and stops within limits', async () => {
  // The last test: it closes the shared page in the middle of a jog (a page load is most of
  // a browser test's cost, so no test opens a page of its own).
  const { page, errors } = shared();
  await page.click('input[name=jogmode][value=continuous]');
  // Listing 1 left q3 near the top of its travel. At 1 % of the speed (q3: 57.3 in/s, the clock
  // 6 times faster) the travel down takes 20 s of wall time, the inch the test waits for
  // before it releases a third of one.
  await page.$eval('#fraction', (e) => { e.value = '1'; });
  const q0 = (await state(srv.base)).q[2];
  const run0 = (await status(srv.base)).run;
  const btn = await page.$('.jog-2-minus');
  const box = await btn.boundingBox();
  await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
  await page.mouse.down();
  await until(() => state(srv.base), (s) => s.q[2] < q0 - 1, 'the jog to move q3 down');
  await page.mouse.up();
  await idleAfter(srv.base, run0 + 1);
  const st = await status(srv.base);
  assert.match(st.stop, /operator/, `released = a controlled stop: ${JSON.stringify(st)}`);
  // the server shows the run's last set point once it has read it from the clock's ring
  const s = await until(() => state(srv.base), (x) => x.qd.every((v) => v === 0), 'the arm at rest');
  const robot = await api(srv.base, 'api/robot');
  assert.ok(s.q[2] < q0 - 1 && s.q[2] >= robot.actuators[2].min, `q3 ${s.q[2]}`);
  assert.deepEqual(errors, []);
  // The page goes away in the middle of a continuous jog: the jog stops.
  await page.click('input[name=space][value=joint]');
  const run1 = (await status(srv.base)).run;
  const b2 = await page.$('.jog-2-minus');
  const bx = await b2.boundingBox();
  await page.mouse.move(bx.x + bx.width / 2, bx.y + bx.height / 2);
  await page.mouse.down();
  await until(() => status(srv.base), (x) => x.busy && x.run === run1 + 1, 'the second jog to start');
  const phi0 = (await state(srv.base)).phi[2];
  await until(() => state(srv.base), (x) => x.phi[2] < phi0 - 0.5, 'the joint jog to move');
  main = null;   // afterEach: no page to take the pendant back
  await page.close();
  await idleAfter(srv.base, run1 + 1);
  assert.match((await status(srv.base)).stop, /operator/);
  const s2 = await until(() => state(srv.base), (x) => x.qd.every((v) => v === 0), 'the arm at rest after the page closed');
  assert.ok(s2.phi[2] >= robot.joints[2].min, 'within the joint limit');
});
