// A step's form, generated from its kind's parameter table as rovisd publishes it
// (GET /v1/step-kinds: names, types, ranges, defaults, units, help): the table the task check
// applies, so the form cannot drift from the rules. Inputs edit the step's JSON form in place;
// each field carries its document path (`steps[1].rotation.max_deg`) so that the server's
// field violations land on it.

const TYPE = (param) => (param.type || "PARAMETER_TYPE_UNSPECIFIED").replace("PARAMETER_TYPE_", "");

/** The element id of a field path. */
export const fieldId = (path) => `field-${path.replace(/[^A-Za-z0-9_]+/g, "-")}`;

function element(name, attributes = {}, text) {
  const node = document.createElement(name);
  for (const [key, value] of Object.entries(attributes)) {
    if (value === false || value === undefined || value === null) continue;
    node.setAttribute(key, value === true ? "" : value);
  }
  if (text !== undefined) node.textContent = text;
  return node;
}

/** What a field says about itself under its control: help, range, default. */
function describe(param) {
  const parts = [param.help];
  if (param.minimum !== undefined && param.maximum !== undefined) {
    parts.push(`${param.minimum} to ${param.maximum}${param.unit ? ` ${param.unit}` : ""}.`);
  }
  if (param.defaultJson) parts.push(`Default ${param.defaultJson}.`);
  else if (!param.required) parts.push("Optional.");
  return parts.join(" ");
}

/** A value for a field just switched on: its default, its least value, or a first choice. */
export function initialValue(param) {
  if (param.defaultJson) return JSON.parse(param.defaultJson);
  switch (TYPE(param)) {
    case "NUMBER":
    case "INTEGER":
      return param.minimum ?? 0;
    case "BOOLEAN":
      return false;
    case "CHOICE":
      return param.choices[0];
    case "REGION":
      return [0, 0, 100, 100];
    case "TABLE":
      return Object.fromEntries(param.fields.filter((field) => field.required).map((field) => [field.name, initialValue(field)]));
    default:
      return "";
  }
}

function select(id, options, value, describedBy) {
  const control = element("select", { id, "aria-describedby": describedBy });
  for (const [optionValue, label] of options) {
    const option = element("option", { value: optionValue }, label);
    control.append(option);
  }
  control.value = value ?? "";
  return control;
}

/**
 * One parameter's field in `holder` (the object that has it), at document path `path`.
 * `context`: { templates: names, earlier: [{name, kind}], edited(), draw(path, set),
 * cut(path, set) }.
 */
function field(param, holder, path, context) {
  const id = fieldId(path);
  const wrapper = element("div", { class: "field", "data-path": path });
  const help = element("small", { class: "help muted", id: `${id}-help` }, describe(param));
  const error = element("span", { class: "field-error", id: `${id}-error`, hidden: true });
  const describedBy = `${id}-help ${id}-error`;
  const label = element("label", { for: id }, param.name);
  if (param.unit) label.append(" ", element("span", { class: "muted" }, `(${param.unit})`));
  if (param.required) label.append(element("span", { class: "required", title: "required" }, " *"));
  const set = (value) => {
    if (value === undefined) delete holder[param.name];
    else holder[param.name] = value;
    context.edited();
  };
  const current = holder[param.name];
  let control;
  switch (TYPE(param)) {
    case "NUMBER":
    case "INTEGER": {
      control = element("input", {
        id,
        type: "number",
        min: param.minimum,
        max: param.maximum,
        step: TYPE(param) === "INTEGER" ? 1 : "any",
        placeholder: param.defaultJson || (param.required ? "required" : "off"),
        "aria-describedby": describedBy,
        required: param.required,
      });
      control.value = current ?? "";
      control.addEventListener("input", () => set(control.value === "" ? undefined : Number(control.value)));
      break;
    }
    case "BOOLEAN": {
      control = element("input", { id, type: "checkbox", "aria-describedby": describedBy });
      control.checked = Boolean(current ?? (param.defaultJson ? JSON.parse(param.defaultJson) : false));
      control.addEventListener("change", () => set(control.checked));
      break;
    }
    case "STEP": {
      const kinds = param.stepKinds || [];
      const options = context.earlier
        .filter((step) => kinds.length === 0 || kinds.includes(step.kind))
        .map((step) => [step.name, `${step.name} (${step.kind})`]);
      if (!param.required || !options.some(([name]) => name === current)) options.unshift(["", param.required ? "choose an earlier step" : "none"]);
      control = select(id, options, current, describedBy);
      control.addEventListener("change", () => set(control.value || undefined));
      break;
    }
    case "TEMPLATE": {
      const names = [...context.templates];
      if (current && !names.includes(current)) names.push(current);
      const options = names.map((name) => [name, name]);
      if (!current) options.unshift(["", "choose a template"]);
      const chooser = select(`${id}`, options, current, describedBy);
      chooser.addEventListener("change", () => set(chooser.value || undefined));
      const cut = element("button", { type: "button", id: `${id}-cut`, title: "Drag a rectangle on the frame to cut a new template" }, "Cut");
      cut.addEventListener("click", () => context.cut(path, (name) => set(name)));
      control = element("span", { class: "template-choice" });
      control.append(chooser, cut);
      break;
    }
    case "CHOICE": {
      const options = param.choices.map((choice) => [choice, choice]);
      if (!param.required) options.unshift(["", param.defaultJson ? `default (${param.defaultJson})` : "default"]);
      control = select(id, options, current, describedBy);
      control.addEventListener("change", () => set(control.value || undefined));
      break;
    }
    case "REGION": {
      control = element("span", { class: "rect", id, role: "group", "aria-label": `${param.name} x, y, width, height`, "aria-describedby": describedBy });
      const value = Array.isArray(current) ? current : [];
      const inputs = ["x", "y", "w", "h"].map((axis, index) => {
        const input = element("input", { type: "number", min: index < 2 ? 0 : 1, step: 1, "aria-label": `${param.name} ${axis}`, id: `${id}-${axis}` });
        input.value = value[index] ?? "";
        return input;
      });
      const read = () => {
        const numbers = inputs.map((input) => Number(input.value));
        set(inputs.some((input) => input.value === "") ? undefined : numbers);
      };
      for (const input of inputs) input.addEventListener("input", read);
      const drawButton = element("button", { type: "button", id: `${id}-draw` }, "Draw");
      drawButton.title = "Drag a rectangle on the image";
      drawButton.addEventListener("click", () =>
        context.draw(path, (rect) => {
          inputs.forEach((input, index) => (input.value = rect[index]));
          read();
        }),
      );
      control.append(...inputs, drawButton);
      break;
    }
    case "TABLE": {
      const group = element("fieldset", { class: "table", id, "aria-describedby": describedBy });
      const legend = element("legend");
      group.append(legend);
      const inner = element("div");
      const render = () => {
        inner.replaceChildren();
        if (holder[param.name] === undefined) return;
        for (const sub of param.fields) inner.append(field(sub, holder[param.name], `${path}.${sub.name}`, context));
      };
      if (param.required) {
        legend.textContent = param.name;
        holder[param.name] ??= initialValue(param);
      } else {
        const toggle = element("input", { type: "checkbox", id: `${id}-on` });
        toggle.checked = current !== undefined;
        toggle.addEventListener("change", () => {
          set(toggle.checked ? initialValue(param) : undefined);
          render();
        });
        const toggleLabel = element("label", { for: `${id}-on` }, ` ${param.name}`);
        legend.append(toggle, toggleLabel);
      }
      render();
      group.append(inner, help, error);
      wrapper.append(group);
      return wrapper;
    }
    default:
      control = element("input", { id, "aria-describedby": describedBy });
      control.value = current ?? "";
      control.addEventListener("input", () => set(control.value || undefined));
  }
  wrapper.append(label, control, help, error);
  return wrapper;
}

/** The fields of a step of `kind` (its published description), editing `step` in place. */
export function stepFields(step, index, kind, context) {
  return kind.parameters.map((param) => field(param, step, `steps[${index}].${param.name}`, context));
}

/**
 * Shows each violation ({field, description}) on the field of its path inside `root`;
 * answers those that have no field there (the document's name, its steps as a whole, …).
 */
export function showViolations(root, violations = []) {
  for (const error of root.querySelectorAll(".field-error")) {
    error.hidden = true;
    error.textContent = "";
  }
  for (const invalid of root.querySelectorAll("[aria-invalid=true]")) invalid.removeAttribute("aria-invalid");
  const unplaced = [];
  for (const violation of violations) {
    const wrapper = root.querySelector(`[data-path="${CSS.escape(violation.field)}"]`);
    const error = wrapper?.querySelector(":scope > .field-error, :scope > fieldset > .field-error");
    if (!error) {
      unplaced.push(violation);
      continue;
    }
    error.textContent = violation.description;
    error.hidden = false;
    wrapper.querySelector("input, select")?.setAttribute("aria-invalid", "true");
  }
  return unplaced;
}
