// The web HMI in headless Chromium against the real rovisd: what an operator does with it.
// Screenshots of each state are written to tests/artifacts/browser/.

import { after, before, describe, test } from "node:test";
import assert from "node:assert/strict";
import { writeFileSync } from "node:fs";
import { join } from "node:path";
import { chromium } from "playwright-core";
import { ARGS, CHROMIUM, artifacts, dragOnImage, json, openPage, pagePoint, shot } from "./page.mjs";
import { ready, startRovisd } from "./server.mjs";

/** The server's open streams (rovis_streams_open), from its metrics. */
async function streamsOpen(base) {
  const text = await (await fetch(`${base}/metrics`)).text();
  return Number(/^rovis_streams_open (\S+)$/m.exec(text)?.[1] ?? NaN);
}

/**
 * Waits until the server has fewer open streams than `while` (the page's stream closed: no
 * more updates can come); fails after 30 s.
 */
async function streamClosed(base, whileOpen) {
  const deadline = Date.now() + 30000;
  while ((await streamsOpen(base)) >= whileOpen) {
    assert.ok(Date.now() < deadline, `the page's stream stayed open (${whileOpen} open)`);
    await new Promise((done) => setTimeout(done, 50));
  }
}

const centre = (rect) => ({ x: (rect.x || 0) + rect.width / 2, y: (rect.y || 0) + rect.height / 2 });

describe("the web HMI", () => {
  let server;
  let browser;
  let page;
  let camera;
  let bottles;

  before(async () => {
    server = await startRovisd();
    await ready(server.base);
    browser = await chromium.launch({ executablePath: CHROMIUM, args: ARGS });
    camera = await json(server.base, "/v1/cameras/bumblebee");
    const truth = await json(server.base, "/v1/debug/cameras/bumblebee/ground-truth");
    bottles = truth.objects.filter((object) => object.objectClass === "OBJECT_CLASS_BOTTLE");
    assert.ok(bottles.length >= 1, "the fridge scene has a bottle");
    page = await openPage(browser, server.base);
    await page.waitForSelector("body[data-ready=true]");
    await page.waitForFunction(() => /frame \d+/.test(document.getElementById("frame-info").textContent));
  });

  after(async () => {
    await browser?.close();
    await server?.stop();
  });

  test("loads every module and stylesheet it refers to, without errors", async () => {
    const files = [...page.assets.keys()].sort();
    assert.ok(files.includes("/hmi/main.js") && files.includes("/hmi/hmi.css"), files.join(" "));
    assert.ok(files.length >= 7, `the page's modules: ${files.join(" ")}`);
    for (const [path, status] of page.assets) assert.equal(status, 200, path);
    assert.deepEqual(page.problems, []);
  });

  test("opens on the stereo camera's live view with its light controls", async () => {
    assert.equal(await page.locator("#camera").inputValue(), "bumblebee");
    assert.ok(await page.locator("#light").isVisible(), "light controls for the synthetic camera");
    assert.equal(await page.locator("#illuminance").inputValue(), "570");
    const first = Number(/frame (\d+)/.exec(await page.locator("#frame-info").textContent())[1]);
    await page.waitForFunction(
      (before) => Number(/frame (\d+)/.exec(document.getElementById("frame-info").textContent)?.[1]) > before,
      first,
    );
    await shot(page, "01-live-view");
  });

  test("a click on a bottle draws its ROI and recognises it as a bottle, in 3D too", async () => {
    const bottle = bottles[0];
    const target = await pagePoint(page, camera, centre(bottle.leftBbox));
    await page.mouse.click(target.x, target.y);
    await page.waitForSelector("#overlay g.roi rect");
    await page.waitForSelector("#overlay g.object.bottle text");
    const labels = await page.locator("#overlay g.object text").allTextContents();
    assert.ok(labels.some((label) => label.startsWith("bottle")), `labels ${labels}`);
    // The ROI contains the clicked bottle.
    const roi = await page.locator("#overlay g.roi rect").evaluate((rect) => ({
      x: Number(rect.getAttribute("x")),
      y: Number(rect.getAttribute("y")),
      width: Number(rect.getAttribute("width")),
      height: Number(rect.getAttribute("height")),
    }));
    const box = bottle.leftBbox;
    assert.ok(roi.x <= (box.x || 0) && roi.y <= (box.y || 0), `ROI ${JSON.stringify(roi)} vs bottle ${JSON.stringify(box)}`);
    assert.ok(roi.x + roi.width >= box.x + box.width && roi.y + roi.height >= box.y + box.height);
    // Feature points and the curve with a marked minimum.
    assert.ok((await page.locator("#overlay g.feature").count()) >= 1);
    await page.waitForSelector("#curve g.minimum");
    assert.match(await page.locator("#curve g.minimum text").first().textContent(), /bottle \(i=\d+\)/);
    // Stereo: the bottle's 3D position, in front of the camera.
    await page.waitForSelector("#stereo:not([hidden]) #reconstructed tbody tr");
    const cells = await page.locator("#reconstructed tbody tr").first().locator("td").allTextContents();
    assert.equal(cells[0], "bottle");
    const depth = Number(cells[3]);
    const truthDepth = bottle.positionM.z * 1000;
    assert.ok(Math.abs(depth - truthDepth) < 0.05 * truthDepth, `depth ${depth} mm vs truth ${truthDepth} mm`);
    assert.ok((await page.locator("#right-overlay g.object").count()) >= 1, "the match drawn on the right eye");
    await shot(page, "02-bottle-found");
  });

  test("at 15 lx (candle light) the interval fixed at 570 lx loses the bottle, the closed loop finds it", async () => {
    const segmented = async (action) => {
      const before = await page.locator("#segment-info").textContent();
      await action();
      await page.waitForFunction((text) => document.getElementById("segment-info").textContent !== text, before);
      return page.locator("#segment-info").textContent();
    };
    const bottleRows = () => page.locator("#objects tbody tr", { hasText: "bottle" }).count();
    // Open loop, with the interval the closed loop chose under office light.
    const interval = [await page.locator("#open-lo").inputValue(), await page.locator("#open-hi").inputValue()];
    // Office light: no dim-light retry to report.
    assert.match(await segmented(() => page.locator("input[name=loop][value=open]").check()), /1 recognised · open loop · frame/);
    assert.equal(await bottleRows(), 1);
    assert.deepEqual([await page.locator("#open-lo").inputValue(), await page.locator("#open-hi").inputValue()], interval);
    // Candle light: the page segments a frame taken under the new light.
    assert.match(await segmented(() => page.locator("#illuminance").fill("15")), /0 recognised · open loop/);
    const truth = await json(server.base, "/v1/debug/cameras/bumblebee/ground-truth");
    assert.equal(truth.illumination.illuminanceLux, 15);
    assert.equal(await bottleRows(), 0);
    await shot(page, "03-open-loop-at-15-lux");
    // The closed loop moves the interval and finds the bottle again.
    assert.match(await segmented(() => page.locator("input[name=loop][value=closed]").check()), /closed loop/);
    await page.waitForSelector("#overlay g.object.bottle text");
    assert.match(await page.locator("#objects tbody tr").first().textContent(), /^bottle/);
    assert.notDeepEqual([await page.locator("#open-lo").inputValue(), await page.locator("#open-hi").inputValue()], interval);
    await shot(page, "04-closed-loop-at-15-lux");
  });

  test("the crosshair finds an object from the keyboard", async () => {
    const bottle = bottles[bottles.length - 1];
    await page.locator("#view").focus();
    // The crosshair starts at the image's centre and moves 2 % of the width per arrow press.
    const step = 0.02 * camera.width;
    const goal = centre(bottle.leftBbox);
    const here = { x: camera.width / 2, y: camera.height / 2 };
    const presses = (delta) => Math.round(delta / step);
    for (const [key, count] of [
      [goal.x > here.x ? "ArrowRight" : "ArrowLeft", Math.abs(presses(goal.x - here.x))],
      [goal.y > here.y ? "ArrowDown" : "ArrowUp", Math.abs(presses(goal.y - here.y))],
    ]) {
      for (let i = 0; i < count; i++) await page.keyboard.press(key);
    }
    const before = await page.locator("#segment-info").textContent();
    await page.keyboard.press("Enter");
    await page.waitForFunction((text) => document.getElementById("segment-info").textContent !== text, before);
    await page.waitForSelector("#overlay g.object.bottle text");
  });

  test("tracking follows the bottle, with its track id, through a change of light", async () => {
    const bottle = bottles[0];
    const target = await pagePoint(page, camera, centre(bottle.leftBbox));
    const before = await page.locator("#segment-info").textContent();
    await page.mouse.click(target.x, target.y);
    await page.waitForFunction((text) => document.getElementById("segment-info").textContent !== text, before);
    await page.waitForSelector("#stereo:not([hidden]) #reconstructed tbody tr");
    await page.locator("#track").click();
    assert.equal(await page.locator("#track").getAttribute("aria-pressed"), "true");
    await page.waitForFunction(() => /^tracking 1 /.test(document.getElementById("segment-info").textContent));
    const first = await page.locator("#objects tbody tr").first().locator("td").allTextContents();
    const id = /^#(\d+) bottle$/.exec(first[0])?.[1];
    assert.ok(id, `tracked row ${first}`);
    // From candle light back to office light: the interval moves with it.
    await page.locator("#illuminance").fill("570");
    await page.waitForFunction(
      (interval) => {
        const cells = [...document.querySelectorAll("#objects tbody tr:first-child td")].map((cell) => cell.textContent);
        return /bottle$/.test(cells[0] || "") && cells[2] !== interval;
      },
      first[2],
      { timeout: 30000 },
    );
    const now = await page.locator("#objects tbody tr").first().locator("td").allTextContents();
    assert.equal(now[0], `#${id} bottle`, "the same track, its interval moved");
    await shot(page, "05-tracking");
    const tracking = await streamsOpen(server.base);
    await page.locator("#track").click();
    assert.equal(await page.locator("#track").getAttribute("aria-pressed"), "false");
    const stopped = await page.locator("#segment-info").textContent();
    // Stopping closes the tracking stream: the server sees it go, so nothing more can come.
    await streamClosed(server.base, tracking);
    assert.equal(await page.locator("#segment-info").textContent(), stopped, "no updates after stopping");
  });

  test("a click on a bare wall shows the server's error", async () => {
    await page.locator("#illuminance").fill("570");
    const target = await pagePoint(page, camera, { x: 30, y: camera.height - 30 });
    await page.mouse.click(target.x, target.y);
    await page.waitForSelector("#error:not([hidden])");
    assert.equal(await page.locator("#error-code").textContent(), "NOT_FOUND:");
    assert.match(await page.locator("#error-message").textContent(), /click on the object itself/);
    await shot(page, "06-error");
    await page.locator("#error-close").click();
    assert.ok(await page.locator("#error").isHidden());
  });

  test("the ROI of a known container: the fridge's box is projected and what is in it found", async () => {
    await page.waitForSelector("#container-roi:not([hidden])");
    await page.locator("#container").selectOption("fridge");
    const before = await page.locator("#segment-info").textContent();
    await page.locator("#container-find").click();
    await page.waitForFunction((text) => document.getElementById("segment-info").textContent !== text, before, { timeout: 30000 });
    assert.equal(await page.locator("#overlay polygon.container-box").count(), 6, "two faces and four edges");
    // Both bottles and the tray's handle, confidently; the marker's patches only faintly.
    const rows = await page.locator("#objects tbody tr").evaluateAll((trs) =>
      trs.map((tr) => [...tr.cells].map((cell) => cell.textContent)),
    );
    const confident = rows.filter((cells) => Number.parseInt(cells[1], 10) >= 90).map((cells) => cells[0]);
    assert.deepEqual(confident.sort(), ["bottle", "bottle", "handle"], JSON.stringify(rows));
    const labelled = await page.locator("#overlay g.object text").allTextContents();
    assert.equal(labelled.length, 3, `labels ${labelled}`);
    await shot(page, "06b-container-roi");
  });

  test("an inspection run from the keyboard shows the server's verdict, steps and history", async () => {
    await page.locator("#tab-inspection").click();
    await page.waitForFunction(() => document.getElementById("camera").value === "workcell");
    await page.waitForSelector("#task option[value=screw]", { state: "attached" });
    await page.locator("#task").selectOption("screw");
    await page.locator("#task").focus();
    // Tab from the task to the Inspect button, then Enter.
    for (let i = 0; i < 8; i++) {
      if ((await page.evaluate(() => document.activeElement.id)) === "inspect-run") break;
      await page.keyboard.press("Tab");
    }
    assert.equal(await page.evaluate(() => document.activeElement.id), "inspect-run");
    await page.keyboard.press("Enter");
    await page.waitForFunction(() => /^(PASS|FAIL)$/.test(document.getElementById("verdict").textContent), null, { timeout: 60000 });
    const shown = await page.locator("#verdict").textContent();
    const history = await json(server.base, "/v1/tasks/screw/results?limit=1");
    const kept = history.results[0].result;
    assert.equal(shown, kept.passed ? "PASS" : "FAIL", `kept ${JSON.stringify(kept.source)}`);
    const steps = await page.locator("#steps tbody tr").count();
    assert.equal(steps, kept.steps.length);
    assert.match(await page.locator("#verdict-info").textContent(), /ms in rovisd/);
    assert.ok(await page.locator("#still").isVisible(), "the overlay replaces the live view");
    await page.waitForSelector("#filmstrip button img");
    await shot(page, "07-inspection");
  });

  test("an uploaded image is inspected", async () => {
    const frame = await fetch(`${server.base}/v1/cameras/workcell/frame.jpg?quality=95`);
    assert.ok(frame.ok);
    const file = join(artifacts, "upload.jpg");
    writeFileSync(file, Buffer.from(await frame.arrayBuffer()));
    await page.locator("input[name=inspect-source][value=upload]").check();
    await page.locator("#inspect-file").setInputFiles(file);
    await page.locator("#task").selectOption("housing");
    const before = await page.locator("#verdict-info").textContent();
    await page.locator("#inspect-run").click();
    await page.waitForFunction(
      (text) => {
        const info = document.getElementById("verdict-info").textContent;
        return info !== text && /housing v\d+ .* upload/.test(info);
      },
      before,
      { timeout: 60000 },
    );
    assert.match(await page.locator("#verdict").textContent(), /^(PASS|FAIL)$/);
    // A file is offline testing: answered, and said not to be the line's verdict.
    assert.match(await page.locator("#verdict-info").textContent(), /trial, not kept: an uploaded image/);
    const { task } = await json(server.base, "/v1/tasks/housing");
    assert.equal(await page.locator("#steps tbody tr").count(), task.steps.length);
    await shot(page, "08-upload");
    await page.locator("input[name=inspect-source][value=camera]").check();
  });

  test("monitoring follows the camera's parts until it is stopped", async () => {
    await page.locator("#task").selectOption("screw");
    await page.locator("#monitor").click();
    assert.equal(await page.locator("#monitor").getAttribute("aria-pressed"), "true");
    const frameOf = () => page.evaluate(() => Number(/workcell frame (\d+)/.exec(document.getElementById("verdict-info").textContent)?.[1] ?? -1));
    await page.waitForFunction(() => /workcell frame \d+/.test(document.getElementById("verdict-info").textContent), null, { timeout: 30000 });
    const first = await frameOf();
    await page.waitForFunction((seen) => Number(/workcell frame (\d+)/.exec(document.getElementById("verdict-info").textContent)?.[1]) > seen, first, { timeout: 30000 });
    await shot(page, "09-monitor");
    const monitoring = await streamsOpen(server.base);
    await page.locator("#monitor").click();
    assert.equal(await page.locator("#monitor").getAttribute("aria-pressed"), "false");
    // Stopped: the monitor's stream closes on the server, so no more results can arrive.
    const last = await frameOf();
    await streamClosed(server.base, monitoring);
    assert.equal(await frameOf(), last);
  });

  test("a template is cut by dragging a rectangle on a frozen frame", async () => {
    await page.locator("#template-editor summary").click();
    await page.locator("#template-freeze").click();
    await page.waitForFunction(() => /frozen/.test(document.getElementById("frame-info").textContent), null, { timeout: 30000 });
    const workcell = await json(server.base, "/v1/cameras/workcell");
    await dragOnImage(page, workcell, { x: 1000, y: 800 }, { x: 1600, y: 1300 });
    await page.locator("#template-name").fill("browser_cut");
    await page.locator("#template-create").click();
    await page.waitForFunction(() => /Created browser_cut/.test(document.getElementById("template-result").textContent), null, { timeout: 60000 });
    const template = await json(server.base, "/v1/templates/browser_cut");
    // One screen pixel is about 6 image pixels of the 14 MP frame.
    for (const [got, want] of [
      [template.rect.x, 1000],
      [template.rect.y, 800],
      [template.rect.width, 600],
      [template.rect.height, 500],
    ]) {
      assert.ok(Math.abs(got - want) <= 12, `template rect ${JSON.stringify(template.rect)}`);
    }
    assert.equal(template.sourceWidth, workcell.width);
    await shot(page, "10-template");
    assert.deepEqual(page.problems, []);
  });
});

describe("the web HMI with auth on", () => {
  let server;
  let browser;

  before(async () => {
    server = await startRovisd({ env: { ROVIS_AUTH__TOKEN: "s3cret" } });
    await ready(server.base);
    browser = await chromium.launch({ executablePath: CHROMIUM, args: ARGS });
  });

  after(async () => {
    await browser?.close();
    await server?.stop();
  });

  test("asks for the token, says when it is wrong, and works with the right one", async () => {
    const page = await openPage(browser, server.base);
    await page.waitForSelector("#token-dialog[open]");
    await page.locator("#token-input").fill("wrong");
    await page.locator("#token-ok").click();
    await page.waitForSelector("#error:not([hidden])");
    assert.equal(await page.locator("#error-code").textContent(), "UNAUTHENTICATED:");
    assert.match(await page.locator("#error-message").textContent(), /bearer token/);
    await page.locator("#token-button").click();
    await page.waitForSelector("#token-dialog[open]");
    await page.locator("#token-input").fill("s3cret");
    await page.locator("#token-input").press("Enter");
    await page.waitForSelector("body[data-ready=true]");
    await page.waitForFunction(() => /frame \d+/.test(document.getElementById("frame-info").textContent));
    assert.ok(await page.locator("#error").isHidden());
    await shot(page, "11-token");
  });
});
