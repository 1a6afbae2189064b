// The task editor: make a task or open any version of one, add, remove and reorder its steps
// (each kind's form generated from the server's parameter tables), and see every edit judged
// on a frame at once (POST /v1/inspect-draft: nothing stored, kept or published). Save stores
// the document as the task's next version (PUT /v1/tasks/{name}, JSON: the same task the CLI's
// TOML is), with every problem shown on its field; then the difference to the active version,
// and Activate, with the gate's report when it refuses.

import * as api from "./api.js";
import * as draw from "./draw.js";
import * as forms from "./forms.js";
import * as golden from "./golden.js";
import * as results from "./results.js";

const $ = (id) => document.getElementById(id);

let app;
/** The step kinds as rovisd describes them, by name. */
let kinds = new Map();
let templates = [];
/** The task being edited, in its JSON form. */
let task = { name: "", description: "", steps: [] };
/** The frame the preview judges: { image (the Image message), url, width, height, info }. */
let frame = null;
let previewTimer = null;
/** When the last change the next preview answers was made (performance.now()). */
let editedAt = 0;
let previewController = null;
/** The version Save stored last, for the difference and Activate. */
let saved = null;

/** Each preview's time from the edit to its verdict on screen, its request's round trip and
 * rovisd's own time, for whoever measures the editor. */
window.rovisPreviewTimings = [];

export function setup(shell) {
  app = shell;
  $("editor-open").addEventListener("submit", (event) => {
    event.preventDefault();
    app.attempt(open);
  });
  $("editor-task").addEventListener("change", () => app.attempt(loadVersions));
  $("editor-add").addEventListener("click", () => addStep($("editor-kind").value));
  $("editor-name").addEventListener("input", () => {
    task.name = $("editor-name").value;
    schedulePreview();
  });
  $("editor-description").addEventListener("input", () => {
    task.description = $("editor-description").value;
    schedulePreview();
  });
  $("editor-freeze").addEventListener("click", () => app.attempt(freeze));
  $("editor-file").addEventListener("change", () => app.attempt(upload));
  for (const radio of document.querySelectorAll("input[name=editor-source]")) {
    radio.addEventListener("change", () => {
      $("editor-file").hidden = source() !== "upload";
      schedulePreview();
    });
  }
  $("editor-save").addEventListener("click", () => app.attempt(save));
  $("editor-activate").addEventListener("click", () => app.attempt(activateSaved));
  $("editor-golden").addEventListener("click", () => app.attempt(() => golden.judge(task, kinds)));
  $("editor-golden-add").addEventListener("submit", (event) => {
    event.preventDefault();
    app.attempt(async () => {
      const name = await golden.addImage(saved?.name || $("editor-task").value, $("editor-golden-file").files[0], $("editor-golden-pass").checked);
      $("editor-golden-info").textContent = `Added ${name} to the golden set.`;
      await golden.judge(task, kinds);
    });
  });
  app.handlers.camera.push(() => {
    frame = null;
  });
}

export async function activate() {
  app.handlers.point = null;
  app.handlers.drag = null;
  $("view-hint").textContent = "Freeze a frame (or choose an image): every edit is judged on it at once.";
  if (kinds.size === 0) await app.attempt(loadKinds);
  await app.attempt(loadTasks);
}

const source = () => document.querySelector("input[name=editor-source]:checked").value;

async function loadKinds() {
  const listed = await api.get("/v1/step-kinds");
  kinds = new Map((listed.kinds || []).map((kind) => [kind.name, kind]));
  $("editor-kind").replaceChildren(
    ...[...kinds.values()].map((kind) => {
      const option = document.createElement("option");
      option.value = kind.name;
      option.textContent = kind.name;
      option.title = kind.help;
      return option;
    }),
  );
}

async function loadTasks() {
  const [listed, stored] = await Promise.all([api.get("/v1/tasks"), api.get("/v1/templates")]);
  templates = (stored.templates || []).map((template) => template.name);
  const select = $("editor-task");
  const previous = select.value;
  const options = [["", "New task"], ...(listed.tasks || []).map((info) => [info.name, info.name])];
  select.replaceChildren(
    ...options.map(([value, label]) => {
      const option = document.createElement("option");
      option.value = value;
      option.textContent = label;
      return option;
    }),
  );
  if (options.some(([value]) => value === previous)) select.value = previous;
  await loadVersions();
  render();
}

async function loadVersions() {
  const name = $("editor-task").value;
  const versions = $("editor-version");
  versions.replaceChildren();
  versions.disabled = !name;
  if (!name) return;
  const shown = await api.get(`/v1/tasks/${encodeURIComponent(name)}`);
  const active = shown.task?.activeVersion;
  for (const version of [...(shown.versions || [])].reverse()) {
    const option = document.createElement("option");
    option.value = version;
    option.textContent = version === active ? `v${version} (active)` : `v${version}`;
    versions.append(option);
  }
  versions.value = String(active ?? "");
}

/** Opens the chosen version, or a new empty task. */
async function open() {
  const name = $("editor-task").value;
  if (!name) {
    task = { name: "", description: "", steps: [] };
  } else {
    const version = $("editor-version").value || 0;
    const shown = await api.get(`/v1/tasks/${encodeURIComponent(name)}?version=${version}&format=json`);
    task = JSON.parse(shown.document);
  }
  saved = null;
  golden.clear();
  $("editor-saved").textContent = "";
  $("editor-diff").hidden = true;
  $("editor-activate").disabled = true;
  render();
  schedulePreview();
}

function addStep(kindName) {
  const kind = kinds.get(kindName);
  if (!kind) return;
  const taken = new Set(task.steps.map((step) => step.name));
  let name = kindName;
  for (let n = 2; taken.has(name); n++) name = `${kindName}_${n}`;
  const step = { kind: kindName, name };
  for (const param of kind.parameters) if (param.required) step[param.name] = forms.initialValue(param);
  // A new step that needs an earlier one takes the nearest that fits.
  for (const param of kind.parameters.filter((param) => param.type === "PARAMETER_TYPE_STEP")) {
    const fitting = task.steps.filter((earlier) => (param.stepKinds || []).includes(earlier.kind)).pop();
    if (fitting && param.required) step[param.name] = fitting.name;
    else if (param.required) step[param.name] = "";
  }
  if (step.template === "" && templates.length) step.template = templates[0];
  task.steps.push(step);
  render(forms.fieldId(`steps[${task.steps.length - 1}].name`));
  schedulePreview();
}

function move(index, by) {
  const to = index + by;
  if (to < 0 || to >= task.steps.length) return;
  [task.steps[index], task.steps[to]] = [task.steps[to], task.steps[index]];
  render(`step-${to}-${by < 0 ? "up" : "down"}`);
  schedulePreview();
}

function remove(index) {
  task.steps.splice(index, 1);
  render(task.steps.length ? `step-${Math.min(index, task.steps.length - 1)}-remove` : "editor-kind");
  schedulePreview();
}

function button(id, text, label, action) {
  const element = document.createElement("button");
  element.type = "button";
  element.id = id;
  element.textContent = text;
  element.setAttribute("aria-label", label);
  element.addEventListener("click", action);
  return element;
}

/** A plain field of the editor's own (a step's name), shaped as the generated ones. */
function nameField(step, index) {
  const path = `steps[${index}].name`;
  const id = forms.fieldId(path);
  const wrapper = document.createElement("div");
  wrapper.className = "field";
  wrapper.dataset.path = path;
  const label = document.createElement("label");
  label.htmlFor = id;
  label.textContent = "name";
  const input = document.createElement("input");
  input.id = id;
  input.value = step.name;
  input.required = true;
  input.setAttribute("aria-describedby", `${id}-error`);
  input.addEventListener("input", () => {
    step.name = input.value;
    schedulePreview();
  });
  // Later steps refer to it by name: their choices follow once the name is typed.
  input.addEventListener("change", () => render(id));
  const error = document.createElement("span");
  error.className = "field-error";
  error.id = `${id}-error`;
  error.hidden = true;
  wrapper.append(label, input, error);
  return wrapper;
}

/** Builds the steps' forms from the model; `focus` is the id to give the focus back to. */
function render(focus) {
  $("editor-name").value = task.name || "";
  $("editor-description").value = task.description || "";
  const context = (index) => ({
    templates,
    earlier: task.steps.slice(0, index).map((step) => ({ name: step.name, kind: step.kind })),
    edited: schedulePreview,
    draw: drawRegion,
    cut: cutTemplate,
  });
  $("editor-steps").replaceChildren(
    ...task.steps.map((step, index) => {
      const kind = kinds.get(step.kind);
      const item = document.createElement("li");
      item.className = "step";
      item.dataset.path = `steps[${index}]`;
      const header = document.createElement("div");
      header.className = "step-header";
      const title = document.createElement("strong");
      title.textContent = `${index + 1}. ${step.kind}`;
      title.title = kind?.help || "";
      const error = document.createElement("span");
      error.className = "field-error";
      error.hidden = true;
      header.append(
        title,
        button(`step-${index}-up`, "↑", `Move step ${step.name} up`, () => move(index, -1)),
        button(`step-${index}-down`, "↓", `Move step ${step.name} down`, () => move(index, 1)),
        button(`step-${index}-remove`, "✕", `Remove step ${step.name}`, () => remove(index)),
      );
      item.append(header, error, nameField(step, index));
      if (kind) item.append(...forms.stepFields(step, index, kind, context(index)));
      else item.append(document.createTextNode(`rovisd has no step kind '${step.kind}'`));
      return item;
    }),
  );
  $("editor-empty").hidden = task.steps.length > 0;
  golden.showLimits(task, kinds);
  if (focus) document.getElementById(focus)?.focus();
}

/** A region drawn by dragging on the shown image. */
function drawRegion(path, set) {
  $("view-hint").textContent = `Drag a rectangle on the image for ${path}.`;
  app.handlers.drag = (from, to, done) => {
    const x = Math.round(Math.max(0, Math.min(from.x, to.x)));
    const y = Math.round(Math.max(0, Math.min(from.y, to.y)));
    const rect = [x, y, Math.max(1, Math.round(Math.abs(to.x - from.x))), Math.max(1, Math.round(Math.abs(to.y - from.y)))];
    draw.clear(app.overlay);
    draw.box(app.overlay, { x: rect[0], y: rect[1], width: rect[2], height: rect[3] }, { className: "template", label: path });
    if (!done) return;
    app.handlers.drag = null;
    $("view-hint").textContent = "Every edit is judged on the frame at once.";
    set(rect);
    document.getElementById(`${forms.fieldId(path)}-draw`)?.focus();
  };
}

/**
 * A template cut on the spot: a rectangle dragged on the frozen frame (or image file) becomes a
 * stored template (POST /v1/templates) named after the step, and the step takes it.
 */
function cutTemplate(path, set) {
  if (!frame) throw new api.ApiError(400, { code: "INVALID_ARGUMENT", message: "freeze a frame (or choose an image) to cut a template from" });
  app.showStill(frame.url, frame);
  const index = Number(/steps\[(\d+)\]/.exec(path)?.[1] ?? 0);
  const base = (task.steps[index]?.name || "part").toLowerCase().replace(/[^a-z0-9_-]+/g, "_");
  drawRegion(path, (rect) =>
    app.attempt(async () => {
      let name = base;
      for (let n = 2; templates.includes(name); n++) name = `${base}_${n}`;
      const [x, y, width, height] = rect;
      await api.post("/v1/templates", { name, description: `cut in the task editor for ${path}`, source: { image: frame.image }, rect: { x, y, width, height } });
      templates.push(name);
      set(name);
      render(`${forms.fieldId(path)}-cut`);
    }),
  );
}

// ---- the frame and the live preview -----------------------------------------------------------

async function freeze() {
  const path = `/v1/cameras/${encodeURIComponent(app.camera.id)}/frame.jpg?quality=95&eye=${app.eye}`;
  const response = await api.send("GET", path);
  const blob = await response.blob();
  await useImage(blob, `${app.camera.id} frame ${response.headers.get("x-rovis-sequence")}, frozen`);
  document.querySelector("input[name=editor-source][value=frozen]").checked = true;
  $("editor-file").hidden = true;
}

async function upload() {
  const file = $("editor-file").files[0];
  if (file) await useImage(file, `${file.name}, uploaded`);
}

async function useImage(blob, info) {
  const url = URL.createObjectURL(blob);
  const image = new Image();
  image.src = url;
  await image.decode();
  if (frame?.url) URL.revokeObjectURL(frame.url);
  frame = { image: await api.imageMessage(blob), url, width: image.naturalWidth, height: image.naturalHeight, info };
  app.showStill(url, frame);
  schedulePreview();
}

function previewSource() {
  if (source() === "camera") return app.cameraSource();
  if (!frame) return null;
  return { image: frame.image };
}

/** Judges the draft shortly after the last change; a change during a preview aborts it. */
function schedulePreview() {
  editedAt = performance.now();
  clearTimeout(previewTimer);
  previewTimer = setTimeout(() => app.attempt(preview), 50);
}

async function preview() {
  const frameSource = previewSource();
  if (!frameSource || task.steps.length === 0) {
    $("editor-verdict").textContent = frameSource ? "Add a step to see its verdict." : "Freeze a frame or choose an image to see the verdicts.";
    $("editor-verdict").className = "verdict";
    return;
  }
  previewController?.abort();
  const controller = new AbortController();
  previewController = controller;
  const started = performance.now();
  const edit = editedAt || started;
  let result;
  try {
    result = await api.post(
      "/v1/inspect-draft",
      { draftDocument: JSON.stringify(task), draftFormat: "TASK_FORMAT_JSON", source: frameSource },
      { signal: controller.signal },
    );
  } catch (error) {
    if (error.name === "AbortError") return;
    if (error.code === "INVALID_ARGUMENT") {
      showProblems(error.violations);
      $("editor-verdict").textContent = "Not judged: fix the marked fields.";
      $("editor-verdict").className = "verdict";
      return;
    }
    throw error;
  } finally {
    if (previewController === controller) previewController = null;
  }
  const roundTrip = performance.now() - started;
  showProblems([]);
  $("editor-verdict").textContent = result.passed ? "PASS" : "FAIL";
  $("editor-verdict").className = `verdict ${result.passed ? "pass" : "fail"}`;
  $("editor-preview-info").textContent = `preview of the draft, not stored: ${roundTrip.toFixed(0)} ms (${(result.millis || 0).toFixed(0)} ms in rovisd) · ${result.source || ""}`;
  results.fillSteps($("editor-results").tBodies[0], result.steps);
  drawResults(result.steps || []);
  window.rovisPreviewTimings.push({ ms: performance.now() - edit, requestMs: roundTrip, rovisdMs: result.millis || 0 });
}

/** Each step's region on the image, green or red. */
function drawResults(steps) {
  draw.clear(app.overlay);
  for (const step of steps) {
    if (!step.region) continue;
    draw.box(app.overlay, { x: step.region.x || 0, y: step.region.y || 0, width: step.region.width, height: step.region.height }, { className: step.passed ? "step-pass" : "step-fail", label: step.name });
  }
}

function showProblems(violations) {
  const unplaced = forms.showViolations($("panel-editor"), violations);
  $("editor-problems").replaceChildren(
    ...unplaced.map((violation) => {
      const item = document.createElement("li");
      item.textContent = `${violation.field}: ${violation.description}`;
      return item;
    }),
  );
}

// ---- save, difference, activate ---------------------------------------------------------------

async function save() {
  if (!task.name) {
    showProblems([{ field: "name", description: "a task needs a name" }]);
    $("editor-name").focus();
    return;
  }
  const started = performance.now();
  let answer;
  try {
    answer = await api.send("PUT", `/v1/tasks/${encodeURIComponent(task.name)}`, { body: JSON.stringify(task) }).then((response) => response.json());
  } catch (error) {
    if (error.code !== "INVALID_ARGUMENT") throw error;
    showProblems(error.violations);
    $("editor-saved").textContent = `Not saved: ${error.violations.length} problem(s), marked on their fields.`;
    return;
  }
  app.clearError(started);
  showProblems([]);
  const info = answer.task || {};
  saved = { name: info.name, version: info.version, active: info.activeVersion };
  $("editor-saved").textContent = answer.changed
    ? `Saved ${info.name} as version ${info.version} (active: ${info.activeVersion}).`
    : `Unchanged: ${info.name} version ${info.version} is this document.`;
  $("editor-activate").disabled = info.version === info.activeVersion;
  await showDifference();
  await loadTasks();
  $("editor-task").value = info.name;
  await loadVersions();
  $("editor-version").value = String(info.version);
}

/** The saved version's document against the active one's, line by line (TOML as stored). */
async function showDifference() {
  const name = encodeURIComponent(saved.name);
  const [mine, active] = await Promise.all([api.get(`/v1/tasks/${name}?version=${saved.version}`), api.get(`/v1/tasks/${name}`)]);
  const pane = $("editor-diff");
  pane.hidden = false;
  if (saved.version === saved.active) {
    pane.replaceChildren(document.createTextNode(`Version ${saved.version} is the active one.`));
    return;
  }
  pane.replaceChildren(
    ...lineDifference(active.document.split("\n"), mine.document.split("\n")).map(([mark, line]) => {
      const row = document.createElement("span");
      row.className = { "+": "added", "-": "removed", " ": "same" }[mark];
      row.textContent = `${mark} ${line}\n`;
      return row;
    }),
  );
}

/** The lines of `before` and `after` marked kept, removed or added (longest common subsequence). */
export function lineDifference(before, after) {
  const rows = before.length + 1;
  const cols = after.length + 1;
  const common = Array.from({ length: rows }, () => new Array(cols).fill(0));
  for (let i = before.length - 1; i >= 0; i--) {
    for (let j = after.length - 1; j >= 0; j--) {
      common[i][j] = before[i] === after[j] ? common[i + 1][j + 1] + 1 : Math.max(common[i + 1][j], common[i][j + 1]);
    }
  }
  const lines = [];
  let i = 0;
  let j = 0;
  while (i < before.length || j < after.length) {
    if (i < before.length && j < after.length && before[i] === after[j]) {
      lines.push([" ", before[i++]]);
      j++;
    } else if (j < after.length && (i === before.length || common[i][j + 1] >= common[i + 1][j])) {
      lines.push(["+", after[j++]]);
    } else {
      lines.push(["-", before[i++]]);
    }
  }
  return lines;
}

async function activateSaved() {
  if (!saved) return;
  const started = performance.now();
  try {
    const answer = await api.post(`/v1/tasks/${encodeURIComponent(saved.name)}/activate`, { version: saved.version });
    app.clearError(started);
    const gate = answer.gate || {};
    $("editor-gate").textContent = `Version ${saved.version} is active (was ${answer.previousVersion || 0}); the gate judged ${gate.images || 0} golden image(s): ${gate.escapes || 0} escapes, ${gate.falseRejects || 0} false rejects.`;
    saved.active = saved.version;
    $("editor-activate").disabled = true;
    await loadVersions();
  } catch (error) {
    if (error.code !== "FAILED_PRECONDITION") throw error;
    const lines = error.violations.map((violation) => `${violation.field}: ${violation.description}`);
    $("editor-gate").textContent = `The gate refused version ${saved.version}: ${error.message}${lines.length ? `\n${lines.join("\n")}` : ""}`;
  }
}
