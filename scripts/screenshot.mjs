// A screenshot of the cell view for the docs: Listing 2 served, run from the page, held in
// the middle of its second straight line. Usage: UPSRUN=... UPS_SOURCE_DIR=... node
// scripts/screenshot.mjs OUT.png
import path from 'node:path';
import { serve, browser, open, api, until } from '../tests/view/harness.mjs';

const out = process.argv[2] || 'cell-view.png';
const srv = await serve(['--time-scale', '2', path.join(process.env.UPS_SOURCE_DIR, 'examples/listing2.ups')]);
const { b, close } = await browser();
try {
  const { page } = await open(b, `${srv.base}?token=${srv.token}`);
  await page.evaluate(() => window.ups.command('run'));
  await until(() => api(srv.base, 'api/segments'), (s) => s.segments.length >= 3, 'the third segment planned');
  const third = (await api(srv.base, 'api/segments')).segments[2];
  const at = third.start_tick + Math.round((third.end_tick - third.start_tick) * 0.55);
  await until(() => api(srv.base, 'api/state'), (s) => s.tick >= at, 'the middle of the third segment');
  await page.evaluate(() => window.ups.command('pause'));
  await until(() => api(srv.base, 'api/state'), (s) => s.qd.every((v) => v === 0), 'the hold');
  await new Promise((r) => setTimeout(r, 500));
  await page.screenshot({ path: out });
  console.log(`wrote ${out}`);
} finally {
  await close();
  await srv.stop();
}
