// Opens rerun's web viewer in headless Chromium and waits (bounded) until the contact-force
// view of the blueprint shows the force line: red pixels inside that view's plot area, where
// the viewer without the blueprint (a 3D view and a text panel) has none.
//
//   NODE_PATH=target/node/node_modules node tests/browser/rerun_view.js URL OUT.png [TIMEOUT_S]
//
// Prints one JSON line: {"ok", "red_pixels", "green_pixels", "blank_red_pixels", "seconds"}.
// Exit 0 when the view showed the force line, 1 otherwise.
const { chromium } = require('playwright-core');
const { PNG } = require('pngjs');
const fs = require('fs');

const [url, out, timeoutArg = '150'] = process.argv.slice(2);
const WIDTH = 1600, HEIGHT = 900;
// The first plot of the blueprint (contact force y and target y_d): top of the left column.
const REGION = { x0: 30, x1: 940, y0: 60, y1: 160 };

// Pixels of the region near an RGB colour (the blueprint's line colours).
function count(png, [r, g, b]) {
  let n = 0;
  for (let y = REGION.y0; y < REGION.y1; y++) {
    for (let x = REGION.x0; x < REGION.x1; x++) {
      const i = (png.width * y + x) << 2;
      const d = Math.abs(png.data[i] - r) + Math.abs(png.data[i + 1] - g) + Math.abs(png.data[i + 2] - b);
      if (d < 60) n++;
    }
  }
  return n;
}

(async () => {
  const started = Date.now();
  const deadline = started + Number(timeoutArg) * 1000;
  const profile = fs.mkdtempSync(require('path').join(require('os').tmpdir(), 'pac-chromium-'));
  const browser = await chromium.launchPersistentContext(profile, {
    executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
    headless: true,
    viewport: { width: WIDTH, height: HEIGHT },
    // Software WebGL (no GPU here); no background traffic (this machine has no internet).
    args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--ignore-gpu-blocklist',
      '--disable-background-networking', '--disable-component-update', '--disable-sync', '--no-first-run',
      '--disable-quic'],
  });
  let result = { ok: false, red_pixels: 0, green_pixels: 0, blank_red_pixels: null, seconds: 0 };
  try {
    const page = browser.pages()[0] || await browser.newPage();
    // The viewer's server may still be starting: retry the page until it answers.
    for (;;) {
      try { await page.goto(url, { timeout: 10000 }); break; } catch (e) {
        if (Date.now() > deadline) throw e;
        await new Promise(r => setTimeout(r, 500));
      }
    }
    let previous = -1;
    while (Date.now() < deadline) {
      const png = PNG.sync.read(await page.screenshot());
      const red = count(png, [220, 50, 40]);
      const green = count(png, [40, 160, 60]);
      if (result.blank_red_pixels === null) result.blank_red_pixels = red;
      result.red_pixels = red;
      result.green_pixels = green;
      // Playback draws the line as simulated time advances: done once it stops growing.
      if (red > 300 && green > 100 && red === previous) {
        fs.writeFileSync(out, PNG.sync.write(png));
        result.ok = true;
        break;
      }
      previous = red;
      await page.waitForTimeout(1000);
    }
    if (!result.ok) await page.screenshot({ path: out });
  } finally {
    result.seconds = (Date.now() - started) / 1000;
    console.log(JSON.stringify(result));
    await browser.close();
    fs.rmSync(profile, { recursive: true, force: true });
  }
  process.exit(result.ok ? 0 : 1);
})().catch(e => { console.error(String(e)); process.exit(1); });
