// The HMI's shell: cameras, eye, tabs, the shared camera view (live or a still image, with an
// SVG overlay in image pixels), errors and the token prompt. The two workspaces live in
// segmentation.js, inspection.js and editor.js.

import * as api from "./api.js";
import { LiveView } from "./live.js";
import * as draw from "./draw.js";
import * as segmentation from "./segmentation.js";
import * as inspection from "./inspection.js";
import * as editor from "./editor.js";

const $ = (id) => document.getElementById(id);

const app = {
  cameras: [],
  camera: null,
  eye: "left",
  tab: "vision",
  /** What the view shows: "live", or "still" (an inspection overlay, a frozen frame). */
  mode: "live",
  /** The shown image's size in image pixels: the overlay's coordinate system. */
  size: { width: 1, height: 1 },
  overlay: $("overlay"),
  live: null,
  /** Per-tab camera choice: the vision tab prefers a stereo camera, inspection a mono one. */
  cameraOfTab: {},
  handlers: { point: null, drag: null, camera: [] },
  /** When the error shown now was shown (performance.now()). */
  errorShownAt: 0,

  isStereo(camera = app.camera) {
    return Boolean(camera && (camera.eyes || []).includes("EYE_RIGHT"));
  },

  eyeProto() {
    return app.eye === "right" ? "EYE_RIGHT" : "EYE_LEFT";
  },

  cameraSource() {
    return { camera: { cameraId: app.camera.id, eye: app.eyeProto() } };
  },

  showError(error) {
    console.warn(error);
    $("error-code").textContent = error.code ? `${error.code}:` : "Error:";
    $("error-message").textContent = error.message;
    const list = $("error-violations");
    list.replaceChildren(
      ...(error.violations || []).map((violation) => {
        const item = document.createElement("li");
        item.textContent = `${violation.field}: ${violation.description}`;
        return item;
      }),
    );
    $("error").hidden = false;
    app.errorShownAt = performance.now();
  },

  /**
   * Hides the error. With `since` (when the action that succeeded was started), only an error
   * shown before it: a late answer to an earlier request must not hide a newer action's error.
   */
  clearError(since) {
    if (since !== undefined && app.errorShownAt > since) return;
    $("error").hidden = true;
  },

  /** Runs an action, showing its error instead of throwing; answers its result or undefined. */
  async attempt(action) {
    try {
      const result = await action();
      return result;
    } catch (error) {
      if (error.name !== "AbortError") app.showError(error);
      return undefined;
    }
  },

  setOverlaySize(width, height) {
    app.size = { width, height };
    app.overlay.setAttribute("viewBox", `0 0 ${width} ${height}`);
    app.overlay.setAttribute("preserveAspectRatio", "none");
  },

  /** Shows a still image (an object or data URL) instead of the live view. */
  showStill(url, { width, height, info }) {
    app.mode = "still";
    const still = $("still");
    still.src = url;
    still.alt = info || "A still image";
    still.hidden = false;
    $("live").hidden = true;
    draw.clear(app.overlay);
    app.setOverlaySize(width, height);
    $("frame-info").textContent = info || "";
    $("back-to-live").hidden = false;
  },

  backToLive() {
    app.mode = "live";
    $("still").hidden = true;
    $("live").hidden = false;
    $("back-to-live").hidden = true;
    draw.clear(app.overlay);
    if (app.camera) app.setOverlaySize(app.camera.width || 1, app.camera.height || 1);
  },
};

// ---- errors and the token -------------------------------------------------------------------

$("error-close").addEventListener("click", () => app.clearError());

api.onTokenNeeded(
  () =>
    new Promise((resolve) => {
      const dialog = $("token-dialog");
      if (dialog.open) {
        dialog.addEventListener("close", () => resolve(api.token()), { once: true });
        return;
      }
      $("token-input").value = "";
      dialog.addEventListener(
        "close",
        () => {
          const entered = dialog.returnValue === "ok" ? $("token-input").value.trim() : "";
          $("token-button").hidden = false;
          resolve(entered || null);
        },
        { once: true },
      );
      dialog.showModal();
    }),
);

$("token-button").addEventListener("click", async () => {
  api.setToken(null);
  await start();
});

// ---- the view ---------------------------------------------------------------------------------

app.live = new LiveView($("live"), {
  onFrame({ sequence }) {
    if (app.mode === "live") $("frame-info").textContent = `${app.camera.id} ${app.eye} · frame ${sequence}`;
  },
  onError(error) {
    app.showError(error);
    $("frame-info").textContent = "live view stopped; choose the camera again to restart it";
  },
});

$("back-to-live").addEventListener("click", () => app.backToLive());

/** Where an event hit the shown image, in image pixels. */
function imagePoint(event) {
  const bounds = app.overlay.getBoundingClientRect();
  return {
    x: ((event.clientX - bounds.left) * app.size.width) / bounds.width,
    y: ((event.clientY - bounds.top) * app.size.height) / bounds.height,
  };
}

const view = $("view");
let dragFrom = null;
let crosshair = null;

// The browser's own image dragging would swallow the pointer events of a rectangle drag.
view.addEventListener("dragstart", (event) => event.preventDefault());

view.addEventListener("pointerdown", (event) => {
  if (event.button !== 0) return;
  dragFrom = imagePoint(event);
  if (app.handlers.drag) view.setPointerCapture(event.pointerId);
});

view.addEventListener("pointermove", (event) => {
  if (dragFrom && app.handlers.drag) app.handlers.drag(dragFrom, imagePoint(event), false);
});

view.addEventListener("pointerup", (event) => {
  if (!dragFrom) return;
  const from = dragFrom;
  const to = imagePoint(event);
  dragFrom = null;
  if (app.handlers.drag) app.handlers.drag(from, to, true);
  else if (app.handlers.point) app.handlers.point(to);
});

function showCrosshair() {
  crosshair?.remove();
  crosshair = draw.cross(app.overlay, crosshairAt, { className: "crosshair" });
}

let crosshairAt = null;
view.addEventListener("focus", () => {
  crosshairAt ??= { x: app.size.width / 2, y: app.size.height / 2 };
  showCrosshair();
});
view.addEventListener("blur", () => crosshair?.remove());
view.addEventListener("keydown", (event) => {
  const step = (event.shiftKey ? 0.1 : 0.02) * app.size.width;
  const moves = { ArrowLeft: [-step, 0], ArrowRight: [step, 0], ArrowUp: [0, -step], ArrowDown: [0, step] };
  if (moves[event.key]) {
    const [dx, dy] = moves[event.key];
    crosshairAt = {
      x: Math.min(app.size.width - 1, Math.max(0, crosshairAt.x + dx)),
      y: Math.min(app.size.height - 1, Math.max(0, crosshairAt.y + dy)),
    };
    showCrosshair();
    event.preventDefault();
  } else if (event.key === "Enter" && app.handlers.point && !app.handlers.drag) {
    app.handlers.point({ ...crosshairAt });
    event.preventDefault();
  }
});

// ---- cameras, eye and tabs --------------------------------------------------------------------

function describe(camera) {
  const eyes = app.isStereo(camera) ? "stereo" : "mono";
  return `${camera.driver} ${eyes} ${camera.width}x${camera.height}, ${camera.frameRateHz} Hz`;
}

async function selectCamera(id) {
  app.camera = await api.get(`/v1/cameras/${encodeURIComponent(id)}`);
  app.cameraOfTab[app.tab] = id;
  $("camera").value = id;
  $("camera-info").textContent = describe(app.camera);
  const stereo = app.isStereo();
  $("eye-choice").hidden = !stereo;
  if (!stereo) app.eye = "left";
  document.querySelector(`input[name=eye][value=${app.eye}]`).checked = true;
  app.backToLive();
  app.live.start(app.camera.id, app.eye);
  for (const handler of app.handlers.camera) await handler(app.camera);
}

$("camera").addEventListener("change", (event) => app.attempt(() => selectCamera(event.target.value)));

for (const radio of document.querySelectorAll("input[name=eye]")) {
  radio.addEventListener("change", () =>
    app.attempt(async () => {
      app.eye = radio.value;
      await selectCamera(app.camera.id);
    }),
  );
}

const tabs = [
  { name: "vision", tab: $("tab-vision"), panel: $("panel-vision"), module: segmentation },
  { name: "inspection", tab: $("tab-inspection"), panel: $("panel-inspection"), module: inspection },
  { name: "editor", tab: $("tab-editor"), panel: $("panel-editor"), module: editor },
];

async function selectTab(name) {
  app.tab = name;
  for (const entry of tabs) {
    const selected = entry.name === name;
    entry.tab.setAttribute("aria-selected", String(selected));
    entry.tab.tabIndex = selected ? 0 : -1;
    entry.panel.hidden = !selected;
    if (selected) entry.module.activate(app);
  }
  const wanted = app.cameraOfTab[name] || preferredCamera(name);
  if (wanted && wanted !== app.camera?.id) await selectCamera(wanted);
}

function preferredCamera(tab) {
  const stereo = app.cameras.filter((camera) => app.isStereo(camera));
  const mono = app.cameras.filter((camera) => !app.isStereo(camera));
  const preferred = tab === "vision" ? stereo[0] || mono[0] : mono[0] || stereo[0];
  return preferred?.id;
}

tabs.forEach((entry, index) => {
  entry.tab.addEventListener("click", () => app.attempt(() => selectTab(entry.name)));
  entry.tab.addEventListener("keydown", (event) => {
    const step = { ArrowRight: 1, ArrowLeft: -1 }[event.key];
    if (!step) return;
    const next = tabs[(index + step + tabs.length) % tabs.length];
    next.tab.focus();
    app.attempt(() => selectTab(next.name));
  });
});

// ---- start ------------------------------------------------------------------------------------

async function start() {
  const listed = await app.attempt(() => api.get("/v1/cameras"));
  if (!listed) return;
  app.clearError();
  app.cameras = listed.cameras || [];
  $("camera").replaceChildren(
    ...app.cameras.map((camera) => {
      const option = document.createElement("option");
      option.value = camera.id;
      option.textContent = camera.description ? `${camera.id}: ${camera.description}` : camera.id;
      return option;
    }),
  );
  if (app.cameras.length === 0) {
    app.showError({ code: "NO_CAMERA", message: "rovisd has no camera configured; add one to its config" });
    return;
  }
  if (!app.setUp) {
    segmentation.setup(app);
    inspection.setup(app);
    editor.setup(app);
    app.setUp = true;
  }
  await app.attempt(() => selectTab(app.tab));
  document.body.dataset.ready = "true";
}

start();
