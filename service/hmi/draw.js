// SVG drawing: the overlay on the image (in image pixels, so it scales with the view) and the
// uncertainty curve I(i) like the paper's Fig. 5.

const SVG = "http://www.w3.org/2000/svg";

export function element(name, attributes = {}, text) {
  const node = document.createElementNS(SVG, name);
  for (const [key, value] of Object.entries(attributes)) node.setAttribute(key, value);
  if (text !== undefined) node.textContent = text;
  return node;
}

export function clear(svg) {
  while (svg.firstChild) svg.firstChild.remove();
}

/** Lines and labels stay the same size on screen whatever the image's size. */
function strokeFor(svg) {
  const box = svg.viewBox.baseVal;
  const shown = svg.getBoundingClientRect().width || box.width;
  return Math.max(1, box.width / shown);
}

export function box(svg, rect, { className, label, dash } = {}) {
  const scale = strokeFor(svg);
  const group = element("g", { class: className || "" });
  group.append(
    element("rect", {
      x: rect.x || 0,
      y: rect.y || 0,
      width: rect.width || 0,
      height: rect.height || 0,
      "stroke-width": 2 * scale,
      "stroke-dasharray": dash ? `${6 * scale} ${4 * scale}` : "none",
    }),
  );
  if (label) {
    const size = 14 * scale;
    const text = element(
      "text",
      { x: rect.x || 0, y: Math.max(size, (rect.y || 0) - 4 * scale), "font-size": size },
      label,
    );
    group.append(text);
  }
  svg.append(group);
  return group;
}

export function cross(svg, point, { className, label } = {}) {
  const scale = strokeFor(svg);
  const r = 6 * scale;
  const group = element("g", { class: className || "" });
  group.append(
    element("path", {
      d: `M${point.x - r},${point.y}H${point.x + r}M${point.x},${point.y - r}V${point.y + r}`,
      "stroke-width": 2 * scale,
    }),
  );
  if (label) {
    group.append(
      element("text", { x: point.x + r + 2 * scale, y: point.y + 4 * scale, "font-size": 12 * scale }, label),
    );
  }
  svg.append(group);
  return group;
}

/** A closed polygon through `points` ({x, y}). */
export function polygon(svg, points, { className } = {}) {
  const scale = strokeFor(svg);
  const node = element("polygon", {
    class: className || "",
    points: points.map((point) => `${point.x || 0},${point.y || 0}`).join(" "),
    "stroke-width": 1.5 * scale,
  });
  svg.append(node);
  return node;
}

/**
 * I(i) over the hue circle: one point per increment i (0..179) where the ROI holds an object,
 * the hue as a colour band under the axis, and a marker at each object's interval.
 */
export function uncertaintyCurve(svg, curve, minima) {
  clear(svg);
  const width = 480;
  const height = 200;
  const left = 40;
  const right = 10;
  const top = 12;
  const bottom = 36;
  svg.setAttribute("viewBox", `0 0 ${width} ${height}`);
  const values = curve.filter((point) => point.uncertainty !== undefined);
  if (values.length === 0) {
    svg.append(element("text", { x: width / 2, y: height / 2, "text-anchor": "middle" }, "no object-like increment in the ROI"));
    return;
  }
  const highest = Math.max(...values.map((point) => point.uncertainty));
  const lowest = Math.min(0, ...values.map((point) => point.uncertainty));
  const x = (increment) => left + ((width - left - right) * increment) / 179;
  const y = (bits) => top + ((height - top - bottom) * (highest - bits)) / (highest - lowest || 1);
  for (let increment = 0; increment < 180; increment += 2) {
    svg.append(
      element("rect", {
        x: x(increment),
        y: height - bottom + 4,
        width: x(2) - x(0) + 0.5,
        height: 6,
        fill: `hsl(${increment * 2}, 90%, 50%)`,
      }),
    );
  }
  svg.append(element("path", { class: "axis", d: `M${left},${top}V${height - bottom}H${width - right}` }));
  for (const tick of [0, 45, 90, 135, 179]) {
    svg.append(element("text", { x: x(tick), y: height - 12, "text-anchor": "middle", class: "tick" }, String(tick)));
  }
  for (const bits of [lowest, (lowest + highest) / 2, highest]) {
    svg.append(element("text", { x: left - 4, y: y(bits) + 4, "text-anchor": "end", class: "tick" }, bits.toFixed(1)));
  }
  svg.append(element("text", { x: width - right, y: height - 1, "text-anchor": "end", class: "tick" }, "increment i (hue steps)"));
  svg.append(element("text", { x: left + 6, y: top + 4, class: "tick" }, "I (bits)"));
  // Increments without an object break the line.
  let path = "";
  let pen = "M";
  for (const point of curve) {
    if (point.uncertainty === undefined) {
      pen = "M";
      continue;
    }
    path += `${pen}${x(point.increment || 0).toFixed(1)},${y(point.uncertainty).toFixed(1)}`;
    pen = "L";
  }
  svg.append(element("path", { class: "curve", d: path }));
  for (const minimum of minima) {
    const at = curve.find((point) => (point.increment || 0) === minimum.increment);
    if (!at || at.uncertainty === undefined) continue;
    const group = element("g", { class: "minimum" });
    const cy = y(at.uncertainty);
    group.append(element("circle", { cx: x(minimum.increment), cy, r: 5 }));
    // Under the point, or above it when that would run into the hue band.
    const labelY = cy + 18 > height - bottom ? cy - 10 : cy + 18;
    group.append(
      element("text", { x: x(minimum.increment), y: labelY, "text-anchor": "middle" }, `${minimum.label} (i=${minimum.increment})`),
    );
    svg.append(group);
  }
}
