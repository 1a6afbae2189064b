// The task editor's view over the golden set: the draft judged over the task's graded images
// by the activation gate without being stored (ActivateTask, dry run with the draft), a table
// of images x deciding steps with verdict, value and margin, escapes and false rejects
// marked, and on each threshold's field the values that keep every graded image right.

import * as api from "./api.js";

const $ = (id) => document.getElementById(id);

/** The last report, so that the hints survive the editor rebuilding its forms. */
let report = null;

/** Judges `task` (the editor's JSON form) over its golden set and shows the report. */
export async function judge(task, kinds) {
  if (!task.name) throw new api.ApiError(400, { code: "INVALID_ARGUMENT", message: "name the task first: its golden set goes by its name" });
  const answer = await api.post(`/v1/tasks/${encodeURIComponent(task.name)}/activate`, {
    dryRun: true,
    draftDocument: JSON.stringify(task),
    draftFormat: "TASK_FORMAT_JSON",
  });
  report = answer.gate || {};
  show(task, kinds);
  return report;
}

/** Adds a graded image to the task's golden set (the task must be stored). */
export async function addImage(taskName, file, expectedPassed) {
  if (!taskName) throw new api.ApiError(400, { code: "INVALID_ARGUMENT", message: "save the task first: the golden set belongs to a stored task" });
  if (!file) throw new api.ApiError(400, { code: "INVALID_ARGUMENT", message: "choose a graded image (PNG or JPEG)" });
  const name = file.name.replace(/\.[^.]*$/, "").toLowerCase().replace(/[^a-z0-9_-]+/g, "_").slice(0, 64) || "image";
  await api.put(`/v1/tasks/${encodeURIComponent(taskName)}/golden/${encodeURIComponent(name)}`, {
    image: await api.imageMessage(file),
    expectedPassed,
  });
  return name;
}

function cell(text, className) {
  const td = document.createElement("td");
  td.textContent = text;
  if (className) td.className = className;
  return td;
}

const verdictWord = (passed) => (passed ? "pass" : "fail");

function show(task, kinds) {
  const verdicts = report.verdicts || [];
  $("editor-golden-info").textContent = report.images
    ? `${report.images} image(s): ${report.escapes || 0} escape(s), ${report.falseRejects || 0} false reject(s)${report.activeVersion ? `, beside active v${report.activeVersion}` : ""} · ${report.passed ? "the gate would pass it" : "the gate would refuse it"}`
    : "no graded image yet: add some below (the task must be saved once)";
  const deciding = task.steps.map((step) => step.name).filter((name) => verdicts.some((verdict) => (verdict.steps || []).some((step) => step.name === name && step.decides)));
  const table = $("editor-golden-table");
  const head = document.createElement("tr");
  for (const title of ["Image", "Expected", "Draft", "Active", ...deciding, "Problem"]) {
    const th = document.createElement("th");
    th.textContent = title;
    head.append(th);
  }
  table.tHead.replaceChildren(head);
  table.tBodies[0].replaceChildren(
    ...verdicts.map((verdict) => {
      const row = document.createElement("tr");
      row.className = (verdict.problem || "").replace("_", "-");
      row.dataset.image = verdict.image;
      row.append(
        cell(verdict.image),
        cell(verdictWord(verdict.expectedPassed)),
        cell(verdictWord(verdict.passed), verdictWord(verdict.passed)),
        cell(verdictWord(verdict.activePassed)),
        ...deciding.map((name) => {
          const step = (verdict.steps || []).find((candidate) => candidate.name === name);
          if (!step) return cell("–");
          const value = step.value === undefined ? "" : ` ${Number(step.value).toFixed(2)}`;
          const margin = step.margin === undefined ? "" : ` (${Number(step.margin).toFixed(2)})`;
          return cell(`${verdictWord(step.passed)}${value}${margin}`, verdictWord(step.passed));
        }),
        cell((verdict.problem || "").replace("_", " ")),
      );
      return row;
    }),
  );
  showLimits(task, kinds);
}

const format = (value) => Number(value.toFixed(3)).toString();

/**
 * On each threshold's field (a parameter that limits its step's value), the values that keep
 * every graded image right: every good image's value inside, and every bad image that only
 * this step catches still outside.
 */
export function showLimits(task, kinds) {
  for (const old of document.querySelectorAll("#editor-steps .keeps")) old.remove();
  const verdicts = report?.verdicts || [];
  if (verdicts.length === 0) return;
  task.steps.forEach((step, index) => {
    const kind = kinds.get(step.kind);
    const valueOf = (verdict) => (verdict.steps || []).find((candidate) => candidate.name === step.name)?.value;
    const goods = verdicts.filter((verdict) => verdict.expectedPassed).map(valueOf).filter((value) => value !== undefined);
    // Bad images whose only failing deciding step is this one: moving its limit past them lets them through.
    const caught = verdicts
      .filter((verdict) => !verdict.expectedPassed)
      .filter((verdict) => {
        const failing = (verdict.steps || []).filter((candidate) => candidate.decides && !candidate.passed);
        return failing.length === 1 && failing[0].name === step.name;
      })
      .map(valueOf)
      .filter((value) => value !== undefined);
    for (const param of kind?.parameters || []) {
      const upper = param.limit === "VALUE_LIMIT_UPPER";
      if (!upper && param.limit !== "VALUE_LIMIT_LOWER") continue;
      if (goods.length === 0 && caught.length === 0) continue;
      const inner = goods.length ? (upper ? Math.max(...goods) : Math.min(...goods)) : undefined;
      const outer = caught.length ? (upper ? Math.min(...caught) : Math.max(...caught)) : undefined;
      const parts = upper
        ? [inner !== undefined && `${format(inner)} ≤`, param.name, outer !== undefined && `< ${format(outer)}`]
        : [outer !== undefined && `${format(outer)} <`, param.name, inner !== undefined && `≤ ${format(inner)}`];
      const possible = inner === undefined || outer === undefined || (upper ? inner < outer : outer < inner);
      const hint = document.createElement("small");
      hint.className = possible ? "keeps" : "keeps impossible";
      hint.textContent = possible
        ? `Keeps every graded image right: ${parts.filter(Boolean).join(" ")}`
        : `No ${param.name} keeps every graded image right: a good image measures ${format(inner)}, a bad one only this step catches ${format(outer)}`;
      document.querySelector(`[data-path="steps[${index}].${param.name}"]`)?.append(hint);
    }
  });
}

/** Forgets the report (another task opened). */
export function clear() {
  report = null;
  $("editor-golden-info").textContent = "";
  $("editor-golden-table").tHead.replaceChildren();
  $("editor-golden-table").tBodies[0].replaceChildren();
}
