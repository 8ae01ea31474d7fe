// The page test: serve www/ on 127.0.0.1, load it in Debian's headless Chromium (no browser
// download: playwright-core drives /usr/bin/chromium with the flags of web/webdriver.json),
// run C30S20 at top speed, and check the results table, the console and the screenshot.
// Also drives the "you" ego with the keyboard, and prints the frame rate at 1x.

import { test } from 'node:test';
import assert from 'node:assert/strict';
import { createServer } from 'node:http';
import { readFile, mkdir, access } from 'node:fs/promises';
import { extname, join, normalize, resolve, dirname } from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

const here = dirname(fileURLToPath(import.meta.url));
const root = resolve(here, '../..');
const www = join(root, 'www');
const shots = join(root, 'target', 'page');
const TYPES = {
  '.html': 'text/html', '.js': 'text/javascript', '.mjs': 'text/javascript', '.css': 'text/css',
  '.wasm': 'application/wasm', '.json': 'application/json', '.png': 'image/png',
  '.safetensors': 'application/octet-stream',
};

const exists = (p) => access(p).then(() => true, () => false);

/** A static server for www/ on a free loopback port. */
function serve() {
  const server = createServer(async (req, res) => {
    const path = normalize(decodeURIComponent(new URL(req.url, 'http://x').pathname));
    const file = join(www, path.endsWith('/') ? `${path}index.html` : path);
    if (!file.startsWith(www)) {
      res.writeHead(403).end();
      return;
    }
    try {
      const body = await readFile(file);
      res.writeHead(200, { 'content-type': TYPES[extname(file)] ?? 'application/octet-stream' });
      res.end(body);
    } catch {
      res.writeHead(404).end('not found');
    }
  });
  return new Promise((ok) => server.listen(0, '127.0.0.1', () => ok(server)));
}

async function launch() {
  const caps = JSON.parse(await readFile(join(root, 'web', 'webdriver.json'), 'utf8'));
  const args = caps['goog:chromeOptions'].args.filter((a) => a !== '--headless');
  return chromium.launch({ executablePath: '/usr/bin/chromium', headless: true, args });
}

/** Opens the page and collects every console error and uncaught exception. */
async function open(browser, url) {
  const page = await browser.newPage({ viewport: { width: 1400, height: 1000 } });
  const errors = [];
  page.on('console', (m) => {
    if (m.type() === 'error') errors.push(`console: ${m.text()} (${m.location().url})`);
  });
  page.on('pageerror', (e) => errors.push(`exception: ${e.message}`));
  await page.goto(url);
  await page.waitForFunction(() => window.ecodrive && document.getElementById('status').textContent !== 'Loading…');
  return { page, errors };
}

test('C30S20 at top speed ends with a results table of finite numbers, no console errors', async () => {
  if (!(await exists(join(www, 'pkg', 'ecodrive_web.js')))) {
    assert.fail('www/pkg/ is missing: build it first (make page builds it)');
  }
  const shipped = await exists(join(www, 'policy', 'manifest.json'));
  const server = await serve();
  const browser = await launch();
  try {
    const url = `http://127.0.0.1:${server.address().port}/`;
    const { page, errors } = await open(browser, url);
    const policy = await page.evaluate(() => window.ecodrive.stats.policy);
    assert.equal(policy, shipped ? 'loaded' : 'missing', 'the shipped policy loads');
    if (shipped) {
      // The status names the network and what it was trained for, from its manifest.
      const manifest = JSON.parse(await readFile(join(www, 'policy', 'manifest.json'), 'utf8'));
      const status = await page.$eval('#status', (e) => e.textContent);
      const members = manifest.ensemble ?? [];
      const ensemble = members.length ? `an ensemble of ${members.length} networks acting on their mean Q-values, ` : '';
      const each = members.length && members[0].averaged ? `each the mean of ${members[0].averaged.length} snapshots' parameters, ` : '';
      const averaged = manifest.averaged ? `the mean of ${manifest.averaged.length} snapshots' parameters, ` : '';
      assert.ok(
        status.startsWith(`Trained policy loaded: ${ensemble}${each}${averaged}${manifest.preset} preset`),
        status,
      );
      const energy = manifest.reward?.energy ?? 0.1;
      const named = new RegExp(`energy weight ${energy} \\(paper 0\\.1\\)`);
      assert.match(status, energy === 0.1 ? /the paper's reward/ : named);
      // ... and the interval it decides at (physics steps of 0.02 s; the paper's 4).
      const every = Number(((manifest.decision_every ?? 4) * 0.02).toFixed(3));
      assert.match(status, new RegExp(`decisions of ${String(every).replace('.', '\\.')} s`));
      // ... and a rule its training trips ran without.
      if (manifest.learning?.queue_start === false) {
        assert.match(status, /trained without the queue-start rule/);
      }
      if (manifest.recipe) assert.ok(status.includes(`; built from ${manifest.recipe}.`), status);
      const without = members.filter((m) => m.queue_start === false).length;
      if (without > 0) {
        assert.match(status, new RegExp(`${without} of its ${members.length} networks trained without the queue-start rule`));
      }
    }
    await page.selectOption('#scenario', 'C30S20');
    await page.selectOption('#speed', 'max');
    await page.click('#play');
    await page.waitForSelector('#results:not([hidden])', { timeout: 240_000 });

    const rows = await page.$$eval('#results-table tbody tr', (trs) =>
      trs.map((tr) => [...tr.cells].map((td) => td.textContent.trim())));
    const labels = rows.map((r) => r[0]);
    assert.deepEqual(labels, shipped ? ['HRL', 'Graph (GBTPA)', 'IDM'] : ['Graph (GBTPA)', 'IDM']);
    for (const r of rows) {
      // Energy, energy regen, travel time, stops, seconds stood, lane changes, exit speed,
      // energy to the limit.
      for (const k of [1, 3, 5, 7, 8, 9, 10, 11]) {
        assert.ok(Number.isFinite(Number(r[k])) && r[k] !== '', `${r[0]} column ${k}: ${r[k]}`);
      }
      assert.ok(Number(r[5]) > 20 && Number(r[5]) < 300, `${r[0]} travel time ${r[5]}`);
      assert.ok(Number(r[8]) < Number(r[5]), `${r[0]} stood ${r[8]} s of ${r[5]}`);
      assert.ok(Number(r[10]) <= 50 && Number(r[11]) >= Number(r[1]), `${r[0]} exit ${r[10]}, ${r[11]} kJ`);
      assert.match(r[13], /^completed$/, `${r[0]} outcome`);
    }
    // Every row but IDM's shows its improvement vs IDM.
    for (const r of rows.filter((r) => r[0] !== 'IDM')) {
      assert.match(r[2], /^[+-]\d+\.\d%$/);
      assert.match(r[12], /^[+-]\d+\.\d%$/);
    }

    // The results say which run they are.
    const what = await page.$eval('#results-what', (e) => e.textContent);
    assert.match(what, /^C30S20 \(the egos enter at cycle second 30 at 20 km\/h\), traffic seed 7, 360 veh\/h per lane$/);

    const full = await page.evaluate(() => window.ecodrive.stats.decisionMs);
    console.log(`# page: HRL decisions over the whole C30S20 run: ${JSON.stringify(full)}`);
    await mkdir(shots, { recursive: true });
    await page.screenshot({ path: join(shots, 'c30s20.png'), fullPage: true });
    const errs = errors.filter((e) => shipped || !e.includes('/policy/'));
    assert.deepEqual(errs, [], 'console errors');

    // The frame rate at 1x (reported, not asserted: it depends on the machine).
    await page.click('#restart');
    await page.selectOption('#speed', '1');
    await page.click('#play');
    await page.waitForTimeout(4000);
    const stats = await page.evaluate(() => window.ecodrive.stats);
    console.log(`# page: ${stats.fps.toFixed(1)} fps at 1x on ${stats.backend}; work per frame (ms) ${JSON.stringify(stats.workMs)}; decision ${JSON.stringify(stats.decisionMs)}`);
    await page.screenshot({ path: join(shots, 'c30s20-1x.png') });
  } finally {
    await browser.close();
    server.close();
  }
});

test('drive it yourself: the keyboard accelerates the fourth ego', async () => {
  const server = await serve();
  const browser = await launch();
  try {
    const { page, errors } = await open(browser, `http://127.0.0.1:${server.address().port}/`);
    await page.selectOption('#scenario', 'C0S20');
    await page.check('#drive');
    const you = await page.$$eval('#live tbody tr', (trs) => trs.length - 1);
    await page.click('#play');
    await page.keyboard.down('ArrowUp');
    await page.waitForTimeout(2500);
    await page.keyboard.up('ArrowUp');
    const kmh = await page.$eval(`#live tbody tr:nth-child(${you + 1}) td:nth-child(2)`, (td) => Number(td.textContent));
    assert.ok(kmh > 25, `your speed after 2.5 s of throttle: ${kmh} km/h`);
    await page.screenshot({ path: join(shots, 'drive.png') });
    assert.deepEqual(errors.filter((e) => !e.includes('/policy/')), []);
  } finally {
    await browser.close();
    server.close();
  }
});

test('the page names the seed and entry it runs, and refuses a seed or entry it cannot run', async () => {
  const server = await serve();
  const browser = await launch();
  try {
    const { page, errors } = await open(browser, `http://127.0.0.1:${server.address().port}/`);
    const text = (sel) => page.$eval(sel, (e) => e.textContent);
    const status = () => page.$eval('#status', (e) => ({ text: e.textContent, error: e.className === 'error' }));
    const running = /^Running C30S20 \(the egos enter at cycle second 30 at 20 km\/h\), traffic seed 7, 360 veh\/h per lane\.$/;
    assert.match(await text('#running'), running);
    /** Types `value` into the field and commits it, as leaving the field does. */
    const enter = async (sel, value) => {
      await page.fill(sel, value);
      await page.dispatchEvent(sel, 'change');
    };

    // Not a whole number in [0, 2^32 - 1]: refused with the reason, the previous run goes on.
    for (const bad of ['-1', '1e30', '2.5', '4294967296', '']) {
      await enter('#seed', bad);
      const s = await status();
      assert.ok(s.error, `seed "${bad}": ${s.text}`);
      const reason = bad === '' ? 'the field is empty or not a number' : 'it must be a whole number in \\[0, 4294967295\\]';
      assert.match(s.text, new RegExp(`^Cannot start: invalid traffic seed "${bad}": ${reason}$`));
      assert.match(await text('#running'), running, `after seed "${bad}"`);
    }
    await enter('#seed', '4294967295');
    assert.equal((await status()).error, false);
    assert.match(await text('#running'), /^Running C30S20 .*, traffic seed 4294967295, /);

    // An entry out of range gets the scenario parser's reason; an empty one is not run as 0.
    await enter('#entry-c', '70');
    assert.match((await status()).text, /^Cannot start: invalid scenario "C70S20": the cycle second must be in \[0, 64\)$/);
    await enter('#entry-c', '');
    assert.match((await status()).text, /^Cannot start: invalid entry C "": the field is empty or not a number$/);
    await enter('#entry-c', '12.5');
    assert.equal((await status()).error, false);
    assert.equal(await page.$eval('#scenario', (e) => e.value), 'custom');
    assert.match(await text('#running'), /^Running C12\.5S20 \(the egos enter at cycle second 12\.5 at 20 km\/h\), traffic seed 4294967295, /);
    assert.deepEqual(errors.filter((e) => !e.includes('/policy/')), []);
  } finally {
    await browser.close();
    server.close();
  }
});
