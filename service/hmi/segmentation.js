// "I want this drink": a click on the view becomes a DefineRoi, the ROI is segmented and
// recognised (closed loop, or open loop with a fixed interval), and for a stereo camera the
// objects are reconstructed in 3D. The light of a synthetic camera can be changed to watch the
// closed loop hold where the open loop fails.

import * as api from "./api.js";
import * as draw from "./draw.js";

const $ = (id) => document.getElementById(id);

let app;
let roi = null;
let click = null;
/** A container ROI's projected box (eight corners), drawn with the objects. */
let box = null;
/** The Track button and its TrackSegmentation stream. */
let tracking;
/** Responses of older requests are dropped: only the newest click's answers are drawn. */
let generation = 0;

export function setup(shell) {
  app = shell;
  tracking = new api.StreamButton($("track"), {
    idle: "Track",
    running: "Stop tracking",
    onStop: () => ($("segment-again").disabled = !roi),
  });
  app.handlers.camera.push(cameraChanged);
  const illuminance = $("illuminance");
  illuminance.addEventListener("input", () => ($("illuminance-value").textContent = illuminance.value));
  illuminance.addEventListener("change", () => app.attempt(applyLight));
  $("color-temperature").addEventListener("change", () => app.attempt(applyLight));
  for (const radio of document.querySelectorAll("input[name=loop]")) {
    radio.addEventListener("change", () => {
      const open = openLoop() !== undefined;
      $("open-lo").disabled = !open;
      $("open-hi").disabled = !open;
      if (roi) app.attempt(segment);
    });
  }
  $("segment-again").addEventListener("click", () => app.attempt(segment));
  $("track").addEventListener("click", () => (tracking.active ? tracking.stop() : app.attempt(track)));
  $("container-find").addEventListener("click", () => app.attempt(findInContainer));
}

export function activate() {
  app.handlers.point = (point) => app.attempt(() => find(point));
  app.handlers.drag = null;
  $("view-hint").textContent =
    "Click an object (or focus the view, move the crosshair with the arrow keys and press Enter) to find it.";
}

function openLoop() {
  if (document.querySelector("input[name=loop]:checked").value !== "open") return undefined;
  return { lo: Number($("open-lo").value), hi: Number($("open-hi").value) };
}

async function cameraChanged(camera) {
  tracking.stop();
  roi = null;
  click = null;
  $("segment-again").disabled = true;
  $("track").disabled = true;
  $("objects").tBodies[0].replaceChildren();
  draw.clear($("curve"));
  $("stereo").hidden = true;
  $("segment-info").textContent = "";
  box = null;
  await app.attempt(loadContainers);
  // The light controls exist for synthetic cameras while the debug routes are on.
  $("light").hidden = true;
  if (camera.driver !== "synthetic") return;
  try {
    const truth = await api.get(`/v1/debug/cameras/${encodeURIComponent(camera.id)}/ground-truth`);
    const light = truth.illumination || {};
    $("illuminance").value = String(Math.round(light.illuminanceLux || 570));
    $("illuminance-value").textContent = $("illuminance").value;
    const kelvin = light.colorTemperatureK || 4000;
    const options = [...$("color-temperature").options];
    const nearest = options.reduce((best, option) =>
      Math.abs(option.value - kelvin) < Math.abs(best.value - kelvin) ? option : best,
    );
    $("color-temperature").value = nearest.value;
    $("light").hidden = false;
  } catch {
    // No debug routes, or a camera without a scene to light: no controls.
  }
}

async function applyLight() {
  const asked = performance.now();
  const camera = app.camera;
  const answer = await api.put(`/v1/debug/cameras/${encodeURIComponent(camera.id)}/illumination`, {
    illuminanceLux: Number($("illuminance").value),
    colorTemperatureK: Number($("color-temperature").value),
  });
  app.clearError(asked);
  // A running track follows the light by itself.
  if (!roi || tracking.active) return;
  // Segment a frame taken under the new light, not one from before.
  await app.live.frameAtLeast(Number(answer.effectiveFromSequence || 0));
  await segment();
}

/** The World Model's containers, for a camera with a calibration. */
async function loadContainers() {
  $("container-roi").hidden = true;
  if (!app.camera.hasCalibration) return;
  const listed = await api.get("/v1/containers");
  const containers = listed.containers || [];
  $("container").replaceChildren(
    ...containers.map((container) => {
      const option = document.createElement("option");
      option.value = container.name;
      option.textContent = container.description ? `${container.name}: ${container.description}` : container.name;
      return option;
    }),
  );
  $("container-roi").hidden = containers.length === 0;
}

/**
 * Asks DefineRoi for the ROI (`what`: a click or a container) and segments it; a container's
 * projected box is kept to be drawn with the objects.
 */
async function defineRoi(what, clicked) {
  tracking.stop();
  if (app.mode !== "live") app.backToLive();
  const mine = ++generation;
  // The old ROI is given up the moment a new one is asked for: if this one fails, nothing (a
  // light change, "segment again") may go on segmenting the old one and hide this error.
  roi = null;
  $("segment-again").disabled = true;
  $("track").disabled = true;
  click = clicked;
  box = null;
  draw.clear(app.overlay);
  if (clicked) draw.cross(app.overlay, clicked, { className: "click" });
  const answer = await api.post("/v1/roi", { source: app.cameraSource(), ...what });
  if (mine !== generation) return;
  roi = answer.roi;
  box = answer.boxCorners?.length === 8 ? answer.boxCorners : null;
  $("segment-again").disabled = false;
  $("track").disabled = false;
  await segment(mine);
}

/** "Something in the fridge": the container's marker is detected and its box projected. */
const findInContainer = () => defineRoi({ containerName: $("container").value }, null);

/** "I want this drink": the ROI around the object under the click. */
const find = (point) => defineRoi({ click: { x: point.x, y: point.y } }, point);

/** Below this confidence an object is drawn faintly (it stays in the table). */
const WEAK_CONFIDENCE = 0.5;

const pct = (value) => `${Math.round((value || 0) * 100)} %`;

function row(cells, className) {
  const tr = document.createElement("tr");
  if (className) tr.className = className;
  for (const cell of cells) {
    const td = document.createElement("td");
    td.textContent = cell;
    tr.append(td);
  }
  return tr;
}

async function segment(mine = ++generation) {
  if (!roi || tracking.active) return;
  const started = performance.now();
  const request = {
    source: app.cameraSource(),
    roi,
    returnCurve: true,
  };
  const open = openLoop();
  if (open) request.openLoop = open;
  const answer = await api.post("/v1/segment", request);
  if (mine !== generation) return;
  app.clearError(started);
  const objects = answer.objects || [];
  showObjects(objects);
  const recognised = objects.filter((object) => object.className !== "noise").length;
  if (!open && recognised > 0) {
    // The open loop's interval starts as the one the closed loop chose under this light: switch
    // to open loop, dim the light, and watch the fixed interval lose the object.
    $("open-lo").value = objects[0].hueInterval?.lo || 0;
    $("open-hi").value = objects[0].hueInterval?.hi || 0;
  }
  // The dim-light retry: nothing was chromatic enough at the usual saturation floor, so the ROI
  // was segmented again, smoothed, with a lower one. The operator should know the light is poor.
  const dim = answer.dimLight ? ` · dim light: saturation floor ${answer.sMin}` : "";
  $("segment-info").textContent = `${recognised} recognised · ${open ? "open" : "closed"} loop${dim} · frame ${answer.frameSequence || 0} · ${Math.round(performance.now() - started)} ms`;
  draw.uncertaintyCurve(
    $("curve"),
    answer.curve || [],
    objects
      .filter((object) => object.className !== "noise")
      .map((object) => ({ increment: object.hueInterval?.lo || 0, label: object.className })),
  );
  if (app.isStereo() && app.eye === "left") await reconstruct(mine);
  else $("stereo").hidden = true;
}

/** Draws the ROI and the objects over the view and lists them; `prefix(object, index)` labels. */
function showObjects(objects, prefix = () => "") {
  draw.clear(app.overlay);
  if (click) draw.cross(app.overlay, click, { className: "click" });
  draw.box(app.overlay, roi, { className: "roi", label: "ROI", dash: true });
  if (box) {
    // The box's far and near faces (corners 0-3 at -z, 4-7 at +z), then its four edges.
    draw.polygon(app.overlay, box.slice(0, 4), { className: "container-box" });
    draw.polygon(app.overlay, box.slice(4, 8), { className: "container-box" });
    for (let i = 0; i < 4; i++) draw.polygon(app.overlay, [box[i], box[i + 4]], { className: "container-box" });
  }
  objects.forEach((object, index) => {
    if (object.className === "noise") return;
    // Doubtful recognitions (small coloured patches that look a little like a bottle) are shown
    // faintly and unlabelled, so the confident ones stand out.
    const weak = (object.confidence || 0) < WEAK_CONFIDENCE;
    draw.box(app.overlay, object.bbox, {
      className: `object ${object.className}${weak ? " weak" : ""}`,
      label: weak ? undefined : `${prefix(object, index)}${object.className} ${pct(object.confidence)}`,
    });
    if (weak) return;
    for (const point of object.featurePoints || []) {
      draw.cross(app.overlay, { x: point.u || 0, y: point.v || 0 }, { className: "feature", label: point.name });
    }
  });
  $("objects").tBodies[0].replaceChildren(
    ...objects.map((object, index) =>
      row(
        [
          `${prefix(object, index)}${object.className}`,
          pct(object.confidence),
          `${object.hueInterval?.lo || 0}–${object.hueInterval?.hi || 0}`,
          object.uncertainty === undefined ? "–" : object.uncertainty.toFixed(2),
          String(object.areaPx || 0),
        ],
        object.className === "noise" ? "noise" : "",
      ),
    ),
  );
}

/**
 * The closed loop over time (TrackSegmentation): every processed frame redraws the objects with
 * their track ids, so a change of light shows the intervals following it.
 */
async function track() {
  if (!roi) return;
  // Answers still on their way for an earlier click are dropped: the track owns the view now.
  generation++;
  $("stereo").hidden = true;
  const curve = $("curve");
  draw.clear(curve);
  curve.setAttribute("viewBox", "0 0 480 200");
  curve.append(draw.element("text", { x: 240, y: 100, "text-anchor": "middle", class: "tick" }, "tracking searches I locally around each lock; stop to see the whole curve"));
  const request = { camera: { cameraId: app.camera.id, eye: app.eyeProto() }, roi, maxRateHz: 5 };
  await tracking.start((signal) => {
    $("segment-again").disabled = true;
    return api.events(
      "/v1/track",
      (_, frame) => {
        const tracked = (frame.objects || []).filter((entry) => entry.object);
        showObjects(
          tracked.map((entry) => entry.object),
          (_object, index) => `#${tracked[index].id || 0} `,
        );
        const locked = tracked.filter((entry) => entry.locked).length;
        $("segment-info").textContent = `tracking ${tracked.length} (${locked} locked${frame.fullSweep ? ", full sweep" : ""}) · frame ${frame.frameSequence || 0} · ${(frame.processingMs || 0).toFixed(0)} ms`;
      },
      signal,
      request,
    );
  });
}

const mm = (metres) => (metres === undefined ? "–" : (metres * 1000).toFixed(0));

async function reconstruct(mine) {
  const request = { cameraId: app.camera.id, roi, returnRightView: true };
  const open = openLoop();
  if (open) request.openLoop = open;
  const answer = await api.post("/v1/reconstruct", request);
  if (mine !== generation) return;
  const objects = answer.objects || [];
  $("reconstructed").tBodies[0].replaceChildren(
    ...objects.map((object) => {
      const position = object.positionM || {};
      const size = object.heightM ? `h ${mm(object.heightM)}` : object.widthM ? `w ${mm(object.widthM)}` : "–";
      return row([
        object.className,
        mm(position.x || 0),
        mm(position.y || 0),
        mm(position.z || 0),
        mm(object.depthSigmaM || 0),
        size,
        (object.reprojectionErrorPx || 0).toFixed(2),
      ]);
    }),
  );
  const unmatched = answer.unmatched || [];
  $("unmatched").textContent = unmatched.length
    ? `Not matched in the right view: ${unmatched.map((object) => `${object.className} (${object.reason})`).join("; ")}`
    : "";
  $("stereo-info").textContent = `frame ${answer.frameSequence || 0}, positions in the left eye's frame`;
  $("stereo").hidden = false;
  // A camera placed on or beside the robot feeds the World Model's scene: show it.
  if (answer.baseTCamera) {
    const ids = objects.map((object) => object.sceneObjectId).filter(Boolean);
    $("scene-info").textContent = ids.length ? `this view: ${ids.join(", ")}` : "";
    const previous = $("scene-picture").src;
    $("scene-picture").src = await api.imageUrl("/v1/scene/picture.svg");
    if (previous.startsWith("blob:")) URL.revokeObjectURL(previous);
    $("scene").hidden = false;
  }
  // The right eye of this very pair, rectified: the matched boxes and points are its pixels.
  const view = answer.rightView || {};
  $("right-eye").src = `data:image/jpeg;base64,${view.data || ""}`;
  const svg = $("right-overlay");
  svg.setAttribute("viewBox", `0 0 ${view.width || app.camera.width} ${view.height || app.camera.height}`);
  svg.setAttribute("preserveAspectRatio", "none");
  draw.clear(svg);
  for (const object of objects) {
    if (object.rightBbox) draw.box(svg, object.rightBbox, { className: `object ${object.className}`, label: object.className });
    for (const point of object.featurePoints || []) {
      const at = point.right || {};
      draw.cross(svg, { x: at.u || 0, y: at.v || 0 }, { className: "feature" });
    }
  }
}
