// Assembly inspection: run a task on the camera's newest frame or an uploaded image, see the
// verdict of every step with the overlay and timings, follow the camera online (monitor), page
// through the recent results, and cut a new template by dragging a rectangle on a frozen frame.

import * as api from "./api.js";
import * as draw from "./draw.js";
import * as results from "./results.js";

const $ = (id) => document.getElementById(id);

let app;
let tasks = [];
/** The Monitor button and its MonitorInspections stream. */
let monitor;
let frozen = null;

export function setup(shell) {
  app = shell;
  monitor = new api.StreamButton($("monitor"), { idle: "Monitor", running: "Stop monitoring" });
  app.handlers.camera.push(() => {
    monitor.stop();
    frozen = null;
    $("template-create").disabled = true;
  });
  $("task").addEventListener("change", () => app.attempt(taskChanged));
  for (const radio of document.querySelectorAll("input[name=inspect-source]")) {
    radio.addEventListener("change", () => ($("inspect-file").hidden = !uploading()));
  }
  $("inspect-form").addEventListener("submit", (event) => {
    event.preventDefault();
    app.attempt(run);
  });
  $("monitor").addEventListener("click", () => (monitor.active ? monitor.stop() : app.attempt(startMonitor)));
  $("template-freeze").addEventListener("click", () => app.attempt(freeze));
  $("template-form").addEventListener("submit", (event) => {
    event.preventDefault();
    app.attempt(createTemplate);
  });
  for (const id of ["template-x", "template-y", "template-w", "template-h", "template-name"]) {
    $(id).addEventListener("input", drawTemplateRect);
  }
  $("template-editor").addEventListener("toggle", () => activate());
}

export async function activate() {
  app.handlers.point = null;
  const editing = $("template-editor").open && frozen && app.mode === "still";
  app.handlers.drag = editing ? dragged : null;
  $("view-hint").textContent = editing
    ? "Drag a rectangle over the part to cut it as a template."
    : "Choose a task and press Inspect (Enter); the overlay of the result is shown here.";
  if (tasks.length === 0) await app.attempt(loadTasks);
}

const uploading = () => document.querySelector("input[name=inspect-source]:checked").value === "upload";
const selectedTask = () => $("task").value;

async function loadTasks() {
  const listed = await api.get("/v1/tasks");
  tasks = listed.tasks || [];
  const select = $("task");
  const previous = select.value;
  select.replaceChildren(
    ...tasks.map((task) => {
      const option = document.createElement("option");
      option.value = task.name;
      option.textContent = `${task.name} (v${task.version})`;
      return option;
    }),
  );
  if (tasks.length === 0) {
    $("task-info").textContent = "No task yet: apply one with `rovis task apply FILE` or PUT /v1/tasks/{name}.";
    return;
  }
  if (tasks.some((task) => task.name === previous)) select.value = previous;
  await taskChanged();
  await loadTemplates();
}

async function taskChanged() {
  const task = tasks.find((candidate) => candidate.name === selectedTask());
  if (!task) return;
  const steps = (task.steps || []).map((step) => `${step.name} (${step.kind})`).join(", ");
  $("task-info").textContent = `${task.description || ""} Steps: ${steps}`;
  monitor.stop();
  await history();
}

async function imageSource() {
  if (!uploading()) return app.cameraSource();
  const file = $("inspect-file").files[0];
  if (!file) throw new api.ApiError(400, { code: "INVALID_ARGUMENT", message: "choose an image file to inspect" });
  return { image: await api.imageMessage(file) };
}

async function run() {
  const task = selectedTask();
  if (!task) throw new api.ApiError(400, { code: "INVALID_ARGUMENT", message: "no task to run: apply one first" });
  $("inspect-run").disabled = true;
  $("verdict").textContent = "Inspecting…";
  $("verdict").className = "verdict";
  try {
    const started = performance.now();
    const result = await api.post(`/v1/inspect/${encodeURIComponent(task)}`, {
      source: await imageSource(),
      returnOverlay: true,
      overlayEncoding: "IMAGE_ENCODING_JPEG",
    });
    app.clearError(started);
    showResult(result, performance.now() - started);
    const overlay = result.overlay;
    if (overlay?.data) {
      app.showStill(`data:image/jpeg;base64,${overlay.data}`, {
        width: overlay.width,
        height: overlay.height,
        info: `${task}: ${result.passed ? "PASS" : "FAIL"} · ${result.source || ""}`,
      });
    }
    await history();
  } catch (error) {
    $("verdict").textContent = "The inspection did not run (see the error above).";
    throw error;
  } finally {
    $("inspect-run").disabled = false;
  }
}

function showResult(result, roundTripMs) {
  const verdict = $("verdict");
  verdict.textContent = result.passed ? "PASS" : "FAIL";
  verdict.className = `verdict ${result.passed ? "pass" : "fail"}`;
  const timing = `${(result.millis || 0).toFixed(0)} ms in rovisd` + (roundTripMs ? `, ${roundTripMs.toFixed(0)} ms here` : "");
  // A trial (overrides, an upload, a draft version) is not the line's verdict: say so beside it.
  const trial = result.trial ? ` · trial, not kept: ${result.trialReason || ""}` : "";
  $("verdict-info").textContent = `${result.task} v${result.version} · ${timing} · ${result.source || ""}${trial}`;
  results.fillSteps($("steps").tBodies[0], result.steps);
}

async function history() {
  const task = selectedTask();
  if (!task) return;
  const listed = await api.get(`/v1/tasks/${encodeURIComponent(task)}/results?limit=12`);
  const results = listed.results || [];
  $("history-info").textContent = `${listed.passed || 0} of ${listed.kept || 0} kept passed`;
  const strip = $("filmstrip");
  const old = [...strip.querySelectorAll("img")].map((image) => image.src);
  strip.replaceChildren(
    ...(await Promise.all(
      results.map(async (record) => {
        const result = record.result || {};
        const button = document.createElement("button");
        button.type = "button";
        button.setAttribute("role", "listitem");
        button.className = result.passed ? "pass" : "fail";
        const when = new Date(Number(record.inspectedAtMs || 0)).toLocaleTimeString();
        button.title = `${result.passed ? "PASS" : "FAIL"} ${when}: ${result.source || ""}`;
        const image = document.createElement("img");
        image.alt = button.title;
        image.src = await api.imageUrl(`/v1/results/${record.id}/thumbnail.jpg`);
        const caption = document.createElement("span");
        caption.textContent = `${result.passed ? "PASS" : "FAIL"} ${when}`;
        button.append(image, caption);
        button.addEventListener("click", () => {
          showResult(result);
          app.showStill(image.src, { width: image.naturalWidth, height: image.naturalHeight, info: button.title });
        });
        return button;
      }),
    )),
  );
  for (const url of old) if (url.startsWith("blob:")) URL.revokeObjectURL(url);
}

async function startMonitor() {
  const task = selectedTask();
  if (!task || uploading()) {
    throw new api.ApiError(400, { code: "INVALID_ARGUMENT", message: "monitoring needs a task and the camera as the image source" });
  }
  app.backToLive();
  const path = `/v1/tasks/${encodeURIComponent(task)}/monitor?camera=${encodeURIComponent(app.camera.id)}&eye=${app.eye}&max_rate_hz=1`;
  let refreshed = 0;
  await monitor.start((signal) =>
    api.events(
      path,
      (_, result) => {
        showResult(result);
        // The filmstrip follows, at most every few seconds.
        if (performance.now() - refreshed > 3000) {
          refreshed = performance.now();
          app.attempt(history);
        }
      },
      signal,
    ),
  );
}

// ---- templates --------------------------------------------------------------------------------

async function loadTemplates() {
  const listed = await api.get("/v1/templates");
  $("templates").replaceChildren(
    ...(listed.templates || []).map((template) => {
      const item = document.createElement("li");
      const rect = template.rect || {};
      item.textContent = `${template.name}: ${rect.width}x${rect.height} at ${rect.x || 0},${rect.y || 0} of ${template.sourceWidth}x${template.sourceHeight}`;
      return item;
    }),
  );
}

async function freeze() {
  monitor.stop();
  const path = `/v1/cameras/${encodeURIComponent(app.camera.id)}/frame.png?eye=${app.eye}`;
  const response = await api.send("GET", path);
  const blob = await response.blob();
  const sequence = response.headers.get("x-rovis-sequence");
  const url = URL.createObjectURL(blob);
  const image = new Image();
  image.src = url;
  await image.decode();
  frozen = { blob, width: image.naturalWidth, height: image.naturalHeight };
  app.showStill(url, { width: frozen.width, height: frozen.height, info: `${app.camera.id} frame ${sequence}, frozen for a template` });
  $("template-create").disabled = false;
  await activate();
  drawTemplateRect();
}

function dragged(from, to, done) {
  const x = Math.round(Math.max(0, Math.min(from.x, to.x)));
  const y = Math.round(Math.max(0, Math.min(from.y, to.y)));
  $("template-x").value = x;
  $("template-y").value = y;
  $("template-w").value = Math.round(Math.min(frozen.width, Math.max(from.x, to.x)) - x);
  $("template-h").value = Math.round(Math.min(frozen.height, Math.max(from.y, to.y)) - y);
  drawTemplateRect();
  if (done) $("template-name").focus();
}

function templateRect() {
  return {
    x: Number($("template-x").value),
    y: Number($("template-y").value),
    width: Number($("template-w").value),
    height: Number($("template-h").value),
  };
}

function drawTemplateRect() {
  if (!frozen || app.mode !== "still") return;
  draw.clear(app.overlay);
  const rect = templateRect();
  if (rect.width > 0 && rect.height > 0) draw.box(app.overlay, rect, { className: "template", label: $("template-name").value || "template" });
}

async function createTemplate() {
  if (!frozen) throw new api.ApiError(400, { code: "INVALID_ARGUMENT", message: "freeze a frame first" });
  const started = performance.now();
  const answer = await api.post("/v1/templates", {
    name: $("template-name").value,
    description: $("template-description").value,
    source: { image: await api.imageMessage(frozen.blob) },
    rect: templateRect(),
  });
  app.clearError(started);
  const template = answer.template || {};
  $("template-result").textContent = `Created ${template.name} (${template.rect?.width}x${template.rect?.height}, sha256 ${String(template.sha256).slice(0, 12)}…). Refer to it in a task's locate step.`;
  await loadTemplates();
}
