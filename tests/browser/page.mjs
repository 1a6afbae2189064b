// What every browser test does with a page: Chromium's flags on a closed network, a page that
// records its own problems (errors, failed module loads), screenshots and JSON requests.

import assert from "node:assert/strict";
import { mkdirSync } from "node:fs";
import { dirname, join, resolve } from "node:path";
import { fileURLToPath } from "node:url";

export const artifacts = resolve(dirname(fileURLToPath(import.meta.url)), "../artifacts/browser");
mkdirSync(artifacts, { recursive: true });

export const CHROMIUM = process.env.CHROMIUM || "/usr/bin/chromium";
// Without the background-networking flags Chromium keeps dialling Google on a closed network.
export const ARGS = [
  "--no-sandbox",
  "--disable-gpu",
  "--disable-quic",
  "--no-first-run",
  "--disable-background-networking",
  "--disable-component-update",
  "--disable-sync",
];

export async function openPage(browser, base) {
  const page = await browser.newPage({ viewport: { width: 1280, height: 800 } });
  const problems = [];
  page.on("pageerror", (error) => problems.push(`page error: ${error.message}`));
  page.on("console", (message) => {
    // Failed requests are logged too; the tests provoke some (a click on a wall) on purpose.
    if (message.type() === "error" && !message.text().startsWith("Failed to load resource")) {
      problems.push(`console: ${message.text()}`);
    }
  });
  // Every file of the page (its modules, imported transitively, and the stylesheet), as the
  // browser asked for it: a module the server lacks would leave the page dead.
  const assets = new Map();
  page.on("response", (response) => {
    const path = new URL(response.url()).pathname;
    if (path.startsWith("/hmi/")) assets.set(path, response.status());
  });
  // The page's own files only: it aborts its streams on purpose (stop tracking, stop a monitor).
  page.on("requestfailed", (request) => {
    if (new URL(request.url()).pathname.startsWith("/hmi/")) problems.push(`request failed: ${request.url()}`);
  });
  page.problems = problems;
  page.assets = assets;
  // The live view never finishes loading, so wait for the DOM, then for the page's own signal.
  await page.goto(`${base}/`, { waitUntil: "domcontentloaded" });
  return page;
}

export async function shot(page, name) {
  await page.screenshot({ path: join(artifacts, `${name}.png`) });
}

export async function json(base, path, init) {
  const response = await fetch(`${base}${path}`, init);
  assert.ok(response.ok, `${path}: ${response.status} ${await response.clone().text()}`);
  return response.json();
}


/** Where a point of the camera image lies on the page. */
export async function pagePoint(page, camera, point) {
  const box = await page.locator("#view").boundingBox();
  return { x: box.x + (point.x * box.width) / camera.width, y: box.y + (point.y * box.height) / camera.height };
}

/** Drags the mouse over the view from one image point to another (through their middle). */
export async function dragOnImage(page, camera, fromPoint, toPoint) {
  const from = await pagePoint(page, camera, fromPoint);
  const to = await pagePoint(page, camera, toPoint);
  await page.mouse.move(from.x, from.y);
  await page.mouse.down();
  await page.mouse.move((from.x + to.x) / 2, (from.y + to.y) / 2);
  await page.mouse.move(to.x, to.y);
  await page.mouse.up();
}
