// The visual report (`kinmocap report`) in Debian's chromium (headless, playwright-core), opened from the file:
//   node report_test.mjs REPORT.html SCREENSHOT.png FRAMES DEVICES PLOTS
// Checks: the page loads nothing but itself (no request beyond the file), no console errors; every plot is a
// figure with one rendered SVG (a real size on the page, drawn elements inside) and a caption; the summary shows
// the take's frames and devices; a full-page screenshot has content.
import { pathToFileURL } from 'node:url';
import { resolve } from 'node:path';
import { writeFileSync } from 'node:fs';
import { launchChromium, watchErrors, analyzePng } from './chromium.mjs';

const [file, screenshotPath, frames, devices, plots] = process.argv.slice(2);
if (!file || !screenshotPath || !frames || !devices || !plots) {
  console.error('usage: node report_test.mjs REPORT.html SCREENSHOT.png FRAMES DEVICES PLOTS');
  process.exit(2);
}
const failures = [];
const check = (ok, message) => {
  if (!ok) failures.push(message);
};

const url = pathToFileURL(resolve(file)).href;
const context = await launchChromium();
const page = await context.newPage();
const errors = watchErrors(page);
const requests = [];
page.on('request', (request) => requests.push(request.url()));
await page.goto(url, { waitUntil: 'load' });

check(requests.length === 1 && requests[0] === url, `the page requested more than itself: ${requests.join(', ')}`);
const figures = await page.evaluate(() =>
  Array.from(document.querySelectorAll('figure.plot')).map((figure) => {
    const svgs = figure.querySelectorAll('svg');
    const box = svgs.length ? svgs[0].getBoundingClientRect() : { width: 0, height: 0 };
    return {
      id: figure.id,
      svgs: svgs.length,
      width: box.width,
      height: box.height,
      drawn: svgs.length ? svgs[0].querySelectorAll('path, polyline, rect, circle, line').length : 0,
      caption: (figure.querySelector('figcaption')?.textContent || '').trim().length,
    };
  }),
);
check(figures.length === Number(plots), `${figures.length} plots, expected ${plots}`);
for (const figure of figures) {
  check(figure.svgs === 1 && figure.width > 200 && figure.height > 80 && figure.drawn > 5 && figure.caption > 20,
    `plot ${figure.id}: ${JSON.stringify(figure)}`);
}
const summary = await page.evaluate(() => ({
  frames: document.getElementById('summary-frames')?.textContent.trim(),
  devices: document.getElementById('summary-devices')?.textContent.trim(),
}));
check(summary.frames === frames, `summary frames '${summary.frames}', expected ${frames}`);
check(summary.devices === devices, `summary devices '${summary.devices}', expected ${devices}`);

const png = await page.screenshot({ fullPage: true });
writeFileSync(screenshotPath, png);
const analysis = await analyzePng(context, png, (image) => {
  let white = 0;
  let samples = 0;
  const distinct = new Set();
  for (let k = 0; k < image.data.length; k += 4 * 7) {
    const [r, g, b] = [image.data[k], image.data[k + 1], image.data[k + 2]];
    if (r > 250 && g > 250 && b > 250) ++white;
    distinct.add(`${r >> 3},${g >> 3},${b >> 3}`);
    ++samples;
  }
  return { height: image.height, whiteFraction: white / samples, distinct: distinct.size };
});
check(analysis.whiteFraction < 0.95, `screenshot is ${(100 * analysis.whiteFraction).toFixed(1)} % white`);
check(analysis.distinct > 40, `screenshot has only ${analysis.distinct} distinct colours`);
check(errors.length === 0, `browser errors:\n  ${errors.join('\n  ')}`);
await context.close();
console.log(JSON.stringify({ plots: figures.length, pageHeightPx: analysis.height, whiteFraction: +analysis.whiteFraction.toFixed(3), distinctColours: analysis.distinct }));
if (failures.length) {
  for (const failure of failures) console.error(`FAIL: ${failure}`);
  process.exit(1);
}
console.log('report_test: all checks passed');
