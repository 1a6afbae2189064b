// An inspection's step results as table rows: the Inspection tab's verdict and the task
// editor's preview show them alike.

function cell(text, className) {
  const td = document.createElement("td");
  td.textContent = text;
  if (className) td.className = className;
  return td;
}

/** A step's margin to its limits; a pass this close to one is marked: the next part's noise
 * could flip it. */
function margin(step) {
  if (step.margin === undefined) return cell("–");
  const value = Number(step.margin);
  const close = step.passed && value < 0.1 && !["blob_count", "hue_segment"].includes(step.kind);
  return cell(value.toFixed(2), close ? "near" : undefined);
}

/** Fills `tbody` with a row per step: name, kind, verdict, value, margin, ms, reason. */
export function fillSteps(tbody, steps = []) {
  tbody.replaceChildren(
    ...steps.map((step) => {
      const tr = document.createElement("tr");
      const word = step.passed ? "pass" : "fail";
      tr.dataset.step = step.name;
      tr.append(
        cell(step.name),
        cell(step.kind),
        cell(step.decides ? word : `${word} (not counted)`, word),
        cell(step.value === undefined ? "–" : Number(step.value).toFixed(2)),
        margin(step),
        cell((step.millis || 0).toFixed(1)),
        cell(step.reason || ""),
      );
      return tr;
    }),
  );
}
