// The HMI's task editor in headless Chromium against the real rovisd: a task built from
// nothing judges frames as the shipped document does, a template is cut on the spot, problems
// land on their fields, a
// preview stores nothing, and the editor works from the keyboard. Each preview's latency (from
// the edit to its verdict on screen) is written to tests/artifacts/browser/preview-timings.json
// (a measurement, not a check).

import { after, before, describe, test } from "node:test";
import assert from "node:assert/strict";
import { writeFileSync } from "node:fs";
import { join } from "node:path";
import { chromium } from "playwright-core";
import { ARGS, CHROMIUM, artifacts, dragOnImage, json, openPage, shot } from "./page.mjs";
import { ready, startRovisd } from "./server.mjs";

/** A field's input by its document path (the editor's ids follow the paths). */
const field = (path) => `#field-${path.replace(/[^A-Za-z0-9_]+/g, "-")}`;

/** Waits for a preview newer than the `count`th, and answers the verdict it showed. */
async function nextPreview(page, count) {
  await page.waitForFunction((seen) => window.rovisPreviewTimings.length > seen, count, { timeout: 60000 });
  await page.waitForFunction(() => /^(PASS|FAIL)$/.test(document.getElementById("editor-verdict").textContent));
  return page.locator("#editor-verdict").textContent();
}

const previews = (page) => page.evaluate(() => window.rovisPreviewTimings.length);

async function put(base, path, body, type = "application/json") {
  const response = await fetch(`${base}${path}`, { method: "PUT", headers: { "content-type": type }, body });
  assert.ok(response.ok, `${path}: ${response.status} ${await response.clone().text()}`);
  return response.json();
}

/** The steps' verdicts and values of `task` on an uploaded PNG. */
async function judged(base, task, png) {
  const result = await json(base, `/v1/inspect/${task}`, {
    method: "POST",
    headers: { "content-type": "application/json" },
    body: JSON.stringify({ source: { image: { encoding: "IMAGE_ENCODING_PNG", data: png.toString("base64") } } }),
  });
  return { passed: result.passed, steps: result.steps.map(({ name, kind, passed, value, margin, region }) => ({ name, kind, passed, value, margin, region })) };
}

describe("the task editor", () => {
  let server;
  let browser;
  let page;

  before(async () => {
    server = await startRovisd();
    await ready(server.base);
    browser = await chromium.launch({ executablePath: CHROMIUM, args: ARGS });
    page = await openPage(browser, server.base);
    await page.waitForSelector("body[data-ready=true]");
    await page.locator("#tab-editor").click();
    await page.waitForFunction(() => document.getElementById("camera").value === "workcell");
    await page.waitForSelector("#editor-kind option[value=height_range]", { state: "attached" });
  });

  after(async () => {
    await browser?.close();
    await server?.stop();
  });

  test("builds the shipped screw task from nothing; the saved document judges frames as screw.toml does", async () => {
    await page.locator("#editor-freeze").click();
    await page.waitForFunction(() => /frozen/.test(document.getElementById("frame-info").textContent), null, { timeout: 30000 });
    await page.locator("#editor-name").fill("screw_editor");

    await page.locator("#editor-kind").selectOption("locate");
    await page.locator("#editor-add").click();
    await page.locator(field("steps[0].name")).fill("base");
    await page.locator(field("steps[0].name")).dispatchEvent("change");
    await page.locator(field("steps[0].template")).selectOption("screw_base");
    await page.locator(field("steps[0].radius_px")).fill("60");
    await page.locator(field("steps[0].min_score")).fill("0.6");

    await page.locator("#editor-kind").selectOption("height_range");
    await page.locator("#editor-add").click();
    await page.locator(field("steps[1].name")).fill("height");
    await page.locator(field("steps[1].name")).dispatchEvent("change");
    // The new step took the locate step as its fixture.
    assert.equal(await page.locator(field("steps[1].fixture")).inputValue(), "base");
    // The region drawn on the frame, then set exactly.
    const workcell = await json(server.base, "/v1/cameras/workcell");
    await page.locator(`${field("steps[1].region")}-draw`).click();
    await dragOnImage(page, workcell, { x: 2934, y: 564 }, { x: 3074, y: 1084 });
    const drawn = await Promise.all(["x", "y", "w", "h"].map((axis) => page.locator(`${field("steps[1].region")}-${axis}`).inputValue()));
    for (const [got, want] of drawn.map(Number).map((value, index) => [value, [2934, 564, 140, 520][index]])) {
      assert.ok(Math.abs(got - want) <= 12, `drawn region ${drawn}`);
    }
    for (const [axis, value] of [["x", 2934], ["y", 564], ["w", 140], ["h", 520]]) {
      await page.locator(`${field("steps[1].region")}-${axis}`).fill(String(value));
    }
    await page.locator(field("steps[1].min")).fill("270");
    let count = await previews(page);
    await page.locator(field("steps[1].max")).fill("320");
    assert.match(await nextPreview(page, count), /^(PASS|FAIL)$/);
    assert.equal(await page.locator("#editor-results tbody tr").count(), 2);
    assert.match(await page.locator("#editor-preview-info").textContent(), /not stored/);
    await shot(page, "12-editor-preview");

    // A range change gives new verdicts: the height's margin follows the new maximum.
    const margin = () => page.locator("#editor-results tbody tr[data-step=height] td:nth-child(5)").textContent();
    const before = await margin();
    count = await previews(page);
    await page.locator(field("steps[1].max")).fill("300");
    await nextPreview(page, count);
    await page.waitForFunction((old) => document.querySelector("#editor-results tbody tr[data-step=height] td:nth-child(5)").textContent !== old, before);

    count = await previews(page);
    await page.locator(field("steps[1].max")).fill("320");
    await nextPreview(page, count);
    await page.locator("#editor-save").click();
    await page.waitForFunction(() => /Saved screw_editor as version 1/.test(document.getElementById("editor-saved").textContent));
    await shot(page, "13-editor-saved");

    // The same task as the shipped one: every step equal, and equal verdicts on the cell's frames.
    const mine = JSON.parse((await json(server.base, "/v1/tasks/screw_editor?format=json")).document);
    const shipped = JSON.parse((await json(server.base, "/v1/tasks/screw?format=json")).document);
    assert.deepEqual(mine.steps, shipped.steps);
    for (let frame = 0; frame < 3; frame++) {
      const png = Buffer.from(await (await fetch(`${server.base}/v1/cameras/workcell/frame.png`)).arrayBuffer());
      assert.deepEqual(await judged(server.base, "screw_editor", png), await judged(server.base, "screw", png));
      await new Promise((done) => setTimeout(done, 600)); // the next frames of the cell
    }
    const timings = await page.evaluate(() => window.rovisPreviewTimings);
    const sorted = timings.map((timing) => timing.ms).sort((a, b) => a - b);
    const summary = { previews: sorted.length, medianMs: sorted[Math.floor(sorted.length / 2)], maxMs: sorted.at(-1), timings };
    writeFileSync(join(artifacts, "preview-timings.json"), JSON.stringify(summary, null, 2));
    console.log(`editor previews on a 14 MP frame: ${summary.previews}, median ${summary.medianMs?.toFixed(0)} ms, max ${summary.maxMs?.toFixed(0)} ms`);
  });

  test("an invalid value shows its message on its field, and nothing is stored", async () => {
    const versionsBefore = (await json(server.base, "/v1/tasks/screw_editor")).versions;
    await page.locator("#editor-task").selectOption("screw_editor");
    await page.locator("#editor-open-button").click();
    await page.waitForFunction(() => document.getElementById("editor-name").value === "screw_editor");
    await page.locator(field("steps[0].min_score")).fill("1.5");
    await page.locator(field("steps[1].max")).fill("100");
    const error = (path) => page.locator(`${field(path)}-error`);
    // Both edits judged: each preview answers for the draft as it stood, so the first may come
    // back before the second edit (a slow machine) with only the first field marked.
    await page.waitForFunction(
      (ids) => /fix the marked fields/.test(document.getElementById("editor-verdict").textContent) && ids.every((id) => document.querySelector(id)?.textContent),
      [`${field("steps[0].min_score")}-error`, `${field("steps[1].max")}-error`],
    );
    assert.match(await error("steps[0].min_score").textContent(), /1.5 is not in 0..1/);
    assert.match(await error("steps[1].max").textContent(), /min <= max/);
    assert.equal(await page.locator(field("steps[0].min_score")).getAttribute("aria-invalid"), "true");
    await page.locator("#editor-save").click();
    await page.waitForFunction(() => /Not saved: 2 problem/.test(document.getElementById("editor-saved").textContent));
    assert.ok(await error("steps[1].max").isVisible());
    await shot(page, "14-editor-invalid");
    assert.deepEqual((await json(server.base, "/v1/tasks/screw_editor")).versions, versionsBefore);
  });

  test("a preview stores, keeps and counts nothing", async () => {
    const kept = async () => (await json(server.base, "/v1/tasks/screw/results?limit=1000")).kept || 0;
    const counted = async () => {
      const text = await (await fetch(`${server.base}/metrics`)).text();
      return [...text.matchAll(/^rovis_inspections_total\{[^}]*task="screw"[^}]*\} (\S+)$/gm)].map((match) => match[0]).join("\n");
    };
    const tasksBefore = await json(server.base, "/v1/tasks");
    const [keptBefore, countedBefore] = [await kept(), await counted()];
    await page.locator("#editor-task").selectOption("screw");
    await page.locator("#editor-open-button").click();
    await page.waitForFunction(() => document.getElementById("editor-name").value === "screw");
    // On the camera's newest frames too: still only a preview.
    await page.locator("input[name=editor-source][value=camera]").check();
    for (const max of ["310", "320"]) {
      const count = await previews(page);
      await page.locator(field("steps[1].max")).fill(max);
      await nextPreview(page, count);
    }
    assert.equal(await kept(), keptBefore);
    assert.equal(await counted(), countedBefore);
    assert.deepEqual(await json(server.base, "/v1/tasks"), tasksBefore);
    await page.locator("input[name=editor-source][value=frozen]").check();
  });

  test("judges the draft over graded images: the table marks an escape, the fields show the limits that keep them right", async () => {
    // A frame the shipped screw task passes, graded twice: rightly as good, wrongly as bad.
    let png;
    for (let attempt = 0; attempt < 20 && !png; attempt++) {
      const frame = Buffer.from(await (await fetch(`${server.base}/v1/cameras/workcell/frame.png`)).arrayBuffer());
      if ((await judged(server.base, "screw", frame)).passed) png = frame;
      else await new Promise((done) => setTimeout(done, 500)); // the cell's next part
    }
    assert.ok(png, "a workcell frame the screw task passes");
    const height = (await judged(server.base, "screw", png)).steps.find((step) => step.name === "height").value;
    const good = join(artifacts, "good.png");
    const bad = join(artifacts, "bad.png");
    writeFileSync(good, png);
    writeFileSync(bad, png);
    await page.locator("#editor-task").selectOption("screw_editor");
    await page.locator("#editor-open-button").click();
    await page.waitForFunction(() => document.getElementById("editor-name").value === "screw_editor");
    const versions = (await json(server.base, "/v1/tasks/screw_editor")).versions;
    for (const [file, expectedPass] of [[good, true], [bad, false]]) {
      await page.locator("#editor-golden-file").setInputFiles(file);
      await page.locator("#editor-golden-pass").setChecked(expectedPass);
      await page.locator("#editor-golden-put").click();
      await page.waitForFunction(() => /image\(s\)/.test(document.getElementById("editor-golden-info").textContent), null, { timeout: 60000 });
      await page.waitForFunction((name) => document.querySelector(`#editor-golden-table tr[data-image=${name}]`), file.endsWith("good.png") ? "good" : "bad");
    }
    assert.equal(await page.locator("#editor-golden-table tbody tr").count(), 2);
    assert.equal(await page.locator("#editor-golden-table tr[data-image=bad]").getAttribute("class"), "escape");
    assert.equal(await page.locator("#editor-golden-table tr[data-image=good]").getAttribute("class"), "");
    assert.match(await page.locator("#editor-golden-info").textContent(), /1 escape/);
    // The good image's height bounds both limits of the height step.
    const keeps = (path) => page.locator(`[data-path="${path}"] .keeps`).textContent();
    assert.equal(await keeps("steps[1].max"), `Keeps every graded image right: ${Number(height.toFixed(3))} ≤ max`);
    assert.equal(await keeps("steps[1].min"), `Keeps every graded image right: min ≤ ${Number(height.toFixed(3))}`);
    await page.locator("#editor-golden-table").scrollIntoViewIfNeeded();
    await shot(page, "16-editor-golden");
    // Judging a draft stores no version.
    assert.deepEqual((await json(server.base, "/v1/tasks/screw_editor")).versions, versions);
  });

  test("cuts a template on the spot from the frozen frame, and the step finds it", async () => {
    await page.locator("#editor-task").selectOption("");
    await page.locator("#editor-open-button").click();
    await page.locator("#editor-name").fill("cut_here");
    await page.locator("#editor-kind").selectOption("locate");
    await page.locator("#editor-add").click();
    await page.locator(`${field("steps[0].template")}-cut`).click();
    const workcell = await json(server.base, "/v1/cameras/workcell");
    await dragOnImage(page, workcell, { x: 2894, y: 1074 }, { x: 3114, y: 1214 });
    await page.waitForFunction((id) => document.getElementById(id)?.value === "locate", field("steps[0].template").slice(1), { timeout: 60000 });
    const template = await json(server.base, "/v1/templates/locate");
    for (const [got, want] of [[template.rect.x || 0, 2894], [template.rect.y || 0, 1074], [template.rect.width, 220], [template.rect.height, 140]]) {
      assert.ok(Math.abs(got - want) <= 12, `cut ${JSON.stringify(template.rect)}`);
    }
    // Cut from this very frame, the template is found where it was cut.
    const count = await previews(page);
    await page.locator(field("steps[0].min_score")).fill("0.9");
    assert.equal(await nextPreview(page, count), "PASS");
    await shot(page, "17-editor-cut");
  });

  test("is usable from the keyboard: add, rename, reorder and remove steps", async () => {
    await page.locator("#editor-task").selectOption("");
    await page.locator("#editor-open-button").focus();
    await page.keyboard.press("Enter");
    await page.waitForFunction(() => document.querySelectorAll("#editor-steps li").length === 0);
    await page.locator("#editor-kind").focus();
    await page.keyboard.press("End"); // the last kind
    const last = await page.locator("#editor-kind").inputValue();
    await page.keyboard.press("Tab");
    assert.equal(await page.evaluate(() => document.activeElement.id), "editor-add");
    await page.keyboard.press("Enter");
    // The new step's name has the focus: type it.
    assert.equal(await page.evaluate(() => document.activeElement.id), field("steps[0].name").slice(1));
    await page.keyboard.press("Control+A");
    await page.keyboard.type("second");
    await page.keyboard.press("Tab");
    await page.locator("#editor-kind").focus();
    await page.keyboard.press("Home");
    const first = await page.locator("#editor-kind").inputValue();
    await page.keyboard.press("Tab");
    await page.keyboard.press("Enter");
    const names = () => page.evaluate(() => [...document.querySelectorAll("#editor-steps li")].map((item) => item.querySelector("input").value));
    const added = await names();
    assert.equal(added.length, 2);
    assert.equal(added[0], "second");
    // Move the new step up with its own button: the focus follows it.
    await page.locator("#step-1-up").focus();
    await page.keyboard.press("Enter");
    assert.deepEqual(await names(), [added[1], "second"]);
    assert.equal(await page.evaluate(() => document.activeElement.id), "step-0-up");
    assert.deepEqual(
      await page.evaluate(() => [...document.querySelectorAll("#editor-steps li strong")].map((title) => title.textContent)),
      [`1. ${first}`, `2. ${last}`],
    );
    await page.locator("#step-1-remove").focus();
    await page.keyboard.press("Enter");
    assert.deepEqual(await names(), [added[1]]);
    await shot(page, "15-editor-keyboard");
    assert.deepEqual(page.problems, []);
  });
});
