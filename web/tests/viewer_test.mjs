// The browser viewer in Debian's chromium (headless, playwright-core) against a running `kinmocap view`:
//   node viewer_test.mjs URL SCREENSHOT.png
// Checks: no console errors; for sampled frames, the skeletons the page draws (its state) equal those in
// take.json (fetched here independently); a take played with "every frame" draws every frame sent; a
// screenshot has content: the floor grid and, at each fused pelvis's projected pixel, the pelvis joint in
// its confidence colour. Prints one JSON line (frames, fps) for docs/benchmarks.md.
import { writeFileSync } from 'node:fs';
import { launchChromium, watchErrors, analyzePng } from './chromium.mjs';

const [url, screenshotPath] = process.argv.slice(2);
if (!url || !screenshotPath) {
  console.error('usage: node viewer_test.mjs URL SCREENSHOT.png');
  process.exit(2);
}
const failures = [];
const check = (ok, message) => {
  if (!ok) failures.push(message);
};

const take = await (await fetch(new URL('take.json', url))).json();
const drawnOf = (frame) => {
  const visible = (s) => s.c.some((c) => c > 0);
  return {
    devices: frame.s.filter((s) => s.d >= 0 && visible(s)).length,
    fused: frame.s.filter((s) => s.d < 0 && visible(s)).length,
  };
};

const context = await launchChromium();
const page = await context.newPage();
const errors = watchErrors(page);
await page.goto(url);
await page.waitForFunction(() => window.kinmocapViewer && (window.kinmocapViewer.state.ready || window.kinmocapViewer.state.error), null, { timeout: 60000 });
const ready = await page.evaluate(() => window.kinmocapViewer.state);
check(!ready.error, `viewer error: ${ready.error}`);
check(ready.frameCount === take.frames.length, `frames: page ${ready.frameCount}, take.json ${take.frames.length}`);

// Skeletons drawn per frame (sampled over the take) = skeletons in take.json.
const samples = [...new Set([0, 1, Math.floor(take.frames.length / 3), Math.floor(take.frames.length / 2), take.frames.length - 1])];
for (const index of samples) {
  const drawn = await page.evaluate((i) => {
    window.kinmocapViewer.seek(i);
    return window.kinmocapViewer.state.skeletonsDrawn;
  }, index);
  const expected = drawnOf(take.frames[index]);
  check(drawn.devices === expected.devices && drawn.fused === expected.fused,
    `frame ${index}: drawn ${JSON.stringify(drawn)}, take.json ${JSON.stringify(expected)}`);
}
check(drawnOf(take.frames[samples[2]]).fused > 0, 'the sampled frame has no fused skeleton (fixture)');

// Play the whole take, every frame: frames drawn = frames sent.
const played = await page.evaluate(async () => {
  const viewer = window.kinmocapViewer;
  viewer.seek(0);
  const renders0 = viewer.state.renders;
  const start = performance.now();
  viewer.play({ everyFrame: true, speed: 2 });
  while (!viewer.state.ended) await new Promise((resolve) => setTimeout(resolve, 50));
  const seconds = (performance.now() - start) / 1000;
  return { framesDrawn: viewer.state.framesDrawn, renders: viewer.state.renders - renders0, seconds };
});
check(played.framesDrawn === take.frames.length, `played: ${played.framesDrawn} of ${take.frames.length} frames drawn`);
const fps = played.renders / played.seconds;

// Screenshot of a middle frame, checked for content.
const middle = Math.floor(take.frames.length / 2);
const pelvises = await page.evaluate(async (i) => {
  window.kinmocapViewer.seek(i);
  await new Promise((resolve) => requestAnimationFrame(() => requestAnimationFrame(resolve)));
  return window.kinmocapViewer.fusedPelvisPixels();
}, middle);
const colors = await page.evaluate(() => window.kinmocapViewer.confidenceColors);
const png = await page.screenshot();
writeFileSync(screenshotPath, png);
// In the browser: for each pelvis, the smallest channel difference to its confidence colour within 4 px;
// the fraction of (sampled) background pixels and the number of distinct colours.
const analysis = await analyzePng(context, png, (image, { pelvises, colors, background }) => {
  const hex = (h) => [1, 3, 5].map((k) => parseInt(h.slice(k, k + 2), 16));
  const pixel = (x, y) => {
    const k = 4 * (y * image.width + x);
    return [image.data[k], image.data[k + 1], image.data[k + 2]];
  };
  const distance = (a, b) => Math.max(...a.map((v, c) => Math.abs(v - b[c])));
  const closest = pelvises.map((pelvis) => {
    const want = hex(colors[pelvis.confidence]);
    let best = Infinity;
    for (let dy = -4; dy <= 4; ++dy) {
      for (let dx = -4; dx <= 4; ++dx) {
        const x = Math.round(pelvis.x) + dx;
        const y = Math.round(pelvis.y) + dy;
        if (x >= 0 && y >= 0 && x < image.width && y < image.height) best = Math.min(best, distance(pixel(x, y), want));
      }
    }
    return best;
  });
  const plain = hex(background);
  let plainCount = 0;
  let samples = 0;
  const distinct = new Set();
  for (let y = 0; y < image.height; y += 2) {
    for (let x = 0; x < image.width; x += 2) {
      const p = pixel(x, y);
      if (distance(p, plain) <= 3) ++plainCount;
      distinct.add(p.join(','));
      ++samples;
    }
  }
  return { closest, plainFraction: plainCount / samples, distinct: distinct.size };
}, { pelvises, colors, background: '#1b1d22' });
pelvises.forEach((pelvis, k) => {
  check(analysis.closest[k] <= 24, `person ${pelvis.id}: no pelvis-coloured pixel near (${pelvis.x.toFixed(0)}, ${pelvis.y.toFixed(0)}) (closest channel difference ${analysis.closest[k]})`);
});
check(pelvises.length === drawnOf(take.frames[middle]).fused, `pelvises on screen: ${pelvises.length}`);
const plainFraction = analysis.plainFraction;
check(plainFraction < 0.97, `screenshot is ${(100 * plainFraction).toFixed(1)} % background`);
check(analysis.distinct > 64, `screenshot has only ${analysis.distinct} distinct colours`);
const distinct = { size: analysis.distinct };

check(errors.length === 0, `browser errors:\n  ${errors.join('\n  ')}`);
await context.close();
console.log(JSON.stringify({ frames: take.frames.length, framesDrawn: played.framesDrawn, playSeconds: +played.seconds.toFixed(2), fps: +fps.toFixed(1), pelvisesChecked: pelvises.length, backgroundFraction: +plainFraction.toFixed(3), distinctColours: distinct.size }));
if (failures.length) {
  for (const failure of failures) console.error(`FAIL: ${failure}`);
  process.exit(1);
}
console.log('viewer_test: all checks passed');
