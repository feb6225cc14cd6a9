// Debian's chromium, headless, driven by playwright-core (no browser download): the flags this machine's
// closed network needs (no background connections), software WebGL (SwiftShader), a fresh profile.
import { chromium } from 'playwright-core';
import { mkdtempSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';

export async function launchChromium() {
  const executablePath = process.env.KINMOCAP_CHROMIUM || '/usr/bin/chromium';
  const userDataDir = mkdtempSync(join(tmpdir(), 'kinmocap-chromium-'));
  return chromium.launchPersistentContext(userDataDir, {
    executablePath,
    headless: true,
    viewport: { width: 1280, height: 720 },
    args: [
      '--no-sandbox', '--disable-gpu', '--enable-unsafe-swiftshader', '--use-angle=swiftshader',
      '--disable-quic', '--no-first-run', '--disable-background-networking', '--disable-component-update',
      '--disable-sync',
    ],
  });
}

// Collects console errors and uncaught page errors of a page.
export function watchErrors(page) {
  const errors = [];
  page.on('console', (message) => {
    if (message.type() === 'error') errors.push(`console: ${message.text()}`);
  });
  page.on('pageerror', (error) => errors.push(`page error: ${error.message}`));
  return errors;
}

// Decodes a PNG (a screenshot) with the browser's own decoder in a blank page and runs `analyze`
// ({width, height, data: RGBA bytes}, arg) => result there (the pixels stay in the browser).
export async function analyzePng(context, png, analyze, arg) {
  const page = await context.newPage();
  const result = await page.evaluate(async ({ base64, source, arg: a }) => {
    const img = new Image();
    img.src = `data:image/png;base64,${base64}`;
    await img.decode();
    const canvas = document.createElement('canvas');
    canvas.width = img.width;
    canvas.height = img.height;
    const ctx = canvas.getContext('2d');
    ctx.drawImage(img, 0, 0);
    const image = ctx.getImageData(0, 0, img.width, img.height);
    return (0, eval)(`(${source})`)(image, a);
  }, { base64: png.toString('base64'), source: analyze.toString(), arg });
  await page.close();
  return result;
}
