// Drawing: the map as one image (an ImageData the size of the grid, scaled without smoothing,
// the zone the robot radius inflates shaded), the plans over it (control polygon, path,
// collisions), start and goal; and the profiles.

import { inflate, OCCUPIED, UNKNOWN } from "./mapfile.js";

export const COLOURS = { A: "#d62728", B: "#1f77b4" };
const CELL_RGB = {
  free: [255, 255, 255], occupied: [38, 42, 48], unknown: [205, 210, 218], inflated: [247, 212, 190],
};

function fitCanvas(canvas) {
  const ratio = window.devicePixelRatio || 1;
  const { width, height } = canvas.getBoundingClientRect();
  const w = Math.max(1, Math.round(width * ratio));
  const h = Math.max(1, Math.round(height * ratio));
  if (canvas.width !== w || canvas.height !== h) Object.assign(canvas, { width: w, height: h });
  return { width, height, ratio };
}

export class MapView {
  constructor(canvas) {
    this.canvas = canvas;
    this.context = canvas.getContext("2d");
    this.model = null;
    this.plans = {};
    this.start = null;
    this.goal = null;
    this.radius = 0;
    this.unknownBlocked = true;
    this.zone = null;
    this.highlight = null;
    this.view = { cx: 0, cy: 0, scale: 1 };
    this.pending = false;
  }

  setModel(model) {
    this.model = model;
    this.plans = {};
    const image = new OffscreenCanvas(model.width, model.height);
    this.image = image;
    this.imageContext = image.getContext("2d");
    this.pixels = this.imageContext.createImageData(model.width, model.height);
    this.zone = new Uint8Array(model.width * model.height);
    this.cellsChanged(0, 0, model.width - 1, model.height - 1);
    this.fit();
  }

  /** Shade the zone a robot of this radius inflates (0: none). */
  setRadius(radius) {
    this.radius = radius > 0 ? radius : 0;
    if (this.model) this.cellsChanged(0, 0, this.model.width - 1, this.model.height - 1);
  }

  /** Whether unknown cells are obstacles (and so inflate). */
  setUnknownBlocked(flag) {
    this.unknownBlocked = flag;
    if (this.model) this.cellsChanged(0, 0, this.model.width - 1, this.model.height - 1);
  }

  /** Cells of a column/row rectangle changed: their inflated zone, then the pixels around. */
  cellsChanged(col0, row0, col1, row1) {
    const { width, height, resolution } = this.model;
    const reach = Math.ceil(this.radius / resolution);
    const [c0, r0] = [Math.max(0, col0 - reach), Math.max(0, row0 - reach)];
    const [c1, r1] = [Math.min(width - 1, col1 + reach), Math.min(height - 1, row1 + reach)];
    inflate(this.model, this.radius, this.unknownBlocked, this.zone, c0, r0, c1, r1);
    this.paintCells(c0, r0, c1, r1);
  }

  /** Refresh the image's pixels of the cells in a column/row rectangle. */
  paintCells(col0, row0, col1, row1) {
    const { width, height, cells } = this.model;
    const data = this.pixels.data;
    for (let row = row0; row <= row1; row += 1) {
      const line = (height - 1 - row) * width;
      for (let col = col0; col <= col1; col += 1) {
        const value = cells[row * width + col];
        const rgb = value === OCCUPIED ? CELL_RGB.occupied : value === UNKNOWN ? CELL_RGB.unknown
          : this.zone[row * width + col] ? CELL_RGB.inflated : CELL_RGB.free;
        const at = 4 * (line + col);
        data[at] = rgb[0]; data[at + 1] = rgb[1]; data[at + 2] = rgb[2]; data[at + 3] = 255;
      }
    }
    const top = height - 1 - row1;
    this.imageContext.putImageData(this.pixels, 0, 0, col0, top, col1 - col0 + 1, row1 - row0 + 1);
    this.draw();
  }

  /** Fit the view to the known part of the map (a ROS map is often mostly unknown). */
  fit() {
    if (!this.model) return;
    const { width, height } = this.canvas.getBoundingClientRect();
    const { x0, y0, x1, y1 } = this.model.knownExtent;
    this.view = { cx: (x0 + x1) / 2, cy: (y0 + y1) / 2, scale: 0.96 * Math.min(width / (x1 - x0), height / (y1 - y0)) };
    this.draw();
  }

  /** Screen position (CSS pixels) of a map point, and back. */
  toScreen(x, y) {
    const { width, height } = this.canvas.getBoundingClientRect();
    const { cx, cy, scale } = this.view;
    return [(x - cx) * scale + width / 2, (cy - y) * scale + height / 2];
  }

  toWorld(sx, sy) {
    const { width, height } = this.canvas.getBoundingClientRect();
    const { cx, cy, scale } = this.view;
    return [(sx - width / 2) / scale + cx, cy - (sy - height / 2) / scale];
  }

  zoom(factor, sx, sy) {
    const [wx, wy] = this.toWorld(sx, sy);
    this.view.scale *= factor;
    const [nx, ny] = this.toWorld(sx, sy);
    this.view.cx += wx - nx;
    this.view.cy += wy - ny;
    this.draw();
  }

  pan(dx, dy) {
    this.view.cx -= dx / this.view.scale;
    this.view.cy += dy / this.view.scale;
    this.draw();
  }

  /** Redraw at the next animation frame. */
  draw() {
    if (this.pending) return;
    this.pending = true;
    requestAnimationFrame(() => { this.pending = false; this.render(); });
  }

  render() {
    const { width, height, ratio } = fitCanvas(this.canvas);
    const ctx = this.context;
    ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
    ctx.fillStyle = "#e9edf2";
    ctx.fillRect(0, 0, width, height);
    if (!this.model) return;
    const { x0, y0, x1, y1 } = this.model.extent;
    const [left, top] = this.toScreen(x0, y1);
    const [right, bottom] = this.toScreen(x1, y0);
    ctx.imageSmoothingEnabled = false;
    ctx.drawImage(this.image, left, top, right - left, bottom - top);
    ctx.strokeStyle = "#8a94a3";
    ctx.lineWidth = 1;
    ctx.strokeRect(left, top, right - left, bottom - top);
    this.drawCellGrid(left, top, right, bottom);
    const drawn = {};
    for (const name of ["B", "A"]) {
      if (this.plans[name]) drawn[name] = this.drawPlan(this.plans[name], COLOURS[name]);
    }
    this.canvas.dataset.pathPoints = JSON.stringify(drawn);
    this.drawScale();
    this.drawEndpoint(this.start, "S", "#2ca02c");
    this.drawEndpoint(this.goal, "G", "#9467bd");
    if (this.highlight) this.drawHighlight();
  }

  /** A scale bar of a round length, about 100 pixels long. */
  drawScale() {
    const ctx = this.context;
    const length = niceStep(100 / this.view.scale, 1);
    const px = length * this.view.scale;
    const x = 14;
    const y = 34;
    ctx.fillStyle = "rgba(255, 255, 255, 0.85)";
    ctx.fillRect(x - 6, y - 18, px + 12, 26);
    ctx.strokeStyle = "#333";
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.moveTo(x, y - 4); ctx.lineTo(x, y); ctx.lineTo(x + px, y); ctx.lineTo(x + px, y - 4);
    ctx.stroke();
    ctx.fillStyle = "#333";
    ctx.font = "11px system-ui, sans-serif";
    ctx.textAlign = "center";
    ctx.textBaseline = "bottom";
    ctx.fillText(`${formatTick(length, length)} map unit${length === 1 ? "" : "s"}`, x + px / 2, y - 4);
  }

  drawCellGrid(left, top, right, bottom) {
    const px = this.model.resolution * this.view.scale;
    if (px < 14) return;
    const ctx = this.context;
    ctx.strokeStyle = "rgba(120, 130, 145, 0.25)";
    ctx.beginPath();
    for (let col = 0; col <= this.model.width; col += 1) {
      const x = left + col * px;
      if (x >= 0 && x <= this.canvas.width) { ctx.moveTo(x, top); ctx.lineTo(x, bottom); }
    }
    for (let row = 0; row <= this.model.height; row += 1) {
      const y = top + row * px;
      if (y >= 0 && y <= this.canvas.height) { ctx.moveTo(left, y); ctx.lineTo(right, y); }
    }
    ctx.stroke();
  }

  /** One plan: control polygon, path, collision stretches and cells; the points drawn. */
  drawPlan(result, colour) {
    const ctx = this.context;
    const { x, y, t } = result.path;
    ctx.save();
    ctx.setLineDash([5, 4]);
    ctx.strokeStyle = colour;
    ctx.globalAlpha = 0.55;
    ctx.lineWidth = 1.2;
    ctx.beginPath();
    result.control_points.forEach(([px, py], i) => {
      const [sx, sy] = this.toScreen(px, py);
      if (i === 0) ctx.moveTo(sx, sy); else ctx.lineTo(sx, sy);
    });
    ctx.stroke();
    ctx.setLineDash([]);
    for (const [px, py] of result.control_points) {
      const [sx, sy] = this.toScreen(px, py);
      ctx.beginPath();
      if (result.segments) ctx.rect(sx - 3.5, sy - 3.5, 7, 7); else ctx.arc(sx, sy, 3.5, 0, 2 * Math.PI);
      ctx.stroke();
    }
    ctx.restore();
    const hits = result.violations.map((v) => [v.t_start, v.t_end]);
    if (hits.length) {
      ctx.save();
      ctx.strokeStyle = "rgba(255, 170, 0, 0.9)";
      ctx.lineWidth = 9;
      ctx.lineCap = "round";
      ctx.beginPath();
      let open = false;
      for (let i = 0; i < t.length; i += 1) {
        const inside = hits.some(([a, b]) => t[i] >= a && t[i] <= b);
        const [sx, sy] = this.toScreen(x[i], y[i]);
        if (inside && !open) { ctx.moveTo(sx, sy); open = true; } else if (inside) ctx.lineTo(sx, sy); else open = false;
      }
      ctx.stroke();
      ctx.strokeStyle = "#ff7f0e";
      ctx.lineWidth = 2;
      const px = this.model.resolution * this.view.scale;
      for (const cell of new Set(result.violations.map((v) => v.cell))) {
        if (cell < 0) continue;
        const col = cell % this.model.width;
        const row = Math.floor(cell / this.model.width);
        const [sx, sy] = this.toScreen(this.model.origin.x + col * this.model.resolution, this.model.origin.y + (row + 1) * this.model.resolution);
        ctx.strokeRect(sx, sy, Math.max(px, 3), Math.max(px, 3));
      }
      ctx.restore();
    }
    ctx.save();
    ctx.strokeStyle = colour;
    ctx.lineWidth = 2.6;
    ctx.lineJoin = "round";
    ctx.beginPath();
    let points = 0;
    for (let i = 0; i < x.length; i += 1) {
      const [sx, sy] = this.toScreen(x[i], y[i]);
      if (i === 0) ctx.moveTo(sx, sy); else ctx.lineTo(sx, sy);
      points += 1;
    }
    ctx.stroke();
    ctx.restore();
    return points;
  }

  drawEndpoint(point, label, colour) {
    if (!point) return;
    const ctx = this.context;
    const [sx, sy] = this.toScreen(point.x, point.y);
    if (this.radius > 0) {
      ctx.save();
      ctx.setLineDash([3, 3]);
      ctx.strokeStyle = colour;
      ctx.beginPath();
      ctx.arc(sx, sy, this.radius * this.view.scale, 0, 2 * Math.PI);
      ctx.stroke();
      ctx.restore();
    }
    ctx.fillStyle = point.bad ? "#ff7f0e" : colour;
    ctx.strokeStyle = "white";
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.arc(sx, sy, 9, 0, 2 * Math.PI);
    ctx.fill();
    ctx.stroke();
    ctx.fillStyle = "white";
    ctx.font = "bold 11px system-ui, sans-serif";
    ctx.textAlign = "center";
    ctx.textBaseline = "middle";
    ctx.fillText(label, sx, sy + 0.5);
  }

  /** The point of each plan at arc length s (from hovering a profile). */
  drawHighlight() {
    const ctx = this.context;
    for (const [name, result] of Object.entries(this.plans)) {
      const i = indexAt(result.path.s, this.highlight);
      const [sx, sy] = this.toScreen(result.path.x[i], result.path.y[i]);
      ctx.fillStyle = COLOURS[name];
      ctx.strokeStyle = "white";
      ctx.lineWidth = 2;
      ctx.beginPath();
      ctx.arc(sx, sy, 6, 0, 2 * Math.PI);
      ctx.fill();
      ctx.stroke();
    }
  }
}

/** Index of the first sample at or past ``value`` of an increasing array. */
function indexAt(values, value) {
  let lo = 0;
  let hi = values.length - 1;
  while (lo < hi) {
    const mid = (lo + hi) >> 1;
    if (values[mid] < value) lo = mid + 1; else hi = mid;
  }
  return lo;
}

function niceStep(span, count) {
  const raw = span / count;
  const power = 10 ** Math.floor(Math.log10(raw));
  return [1, 2, 2.5, 5, 10].map((m) => m * power).find((s) => s >= raw) || raw;
}

/** A tick label: fixed digits enough for ``step``, or exponents when the step is tiny or huge. */
function formatTick(value, step) {
  if (value === 0) return "0";
  if (step < 1e-3 || step >= 1e5) return value.toExponential(1);
  const digits = Math.max(0, -Math.floor(Math.log10(step)) + (step / 10 ** Math.floor(Math.log10(step)) === 2.5 ? 1 : 0));
  return value.toFixed(digits);
}

/**
 * A profile chart: ``series`` are {name, s, values, violations}; violations shade their t
 * ranges; ``onHover(s)`` reports the arc length under the pointer (null when it leaves).
 */
export class Chart {
  constructor(canvas, onHover) {
    this.canvas = canvas;
    this.series = [];
    this.hover = null;
    canvas.addEventListener("mousemove", (event) => {
      const s = this.sAt(event.offsetX);
      this.hover = s;
      onHover(s);
      this.render();
    });
    canvas.addEventListener("mouseleave", () => { this.hover = null; onHover(null); this.render(); });
  }

  set(series) { this.series = series; this.render(); }

  get frame() {
    const { width, height } = this.canvas.getBoundingClientRect();
    return { left: 58, right: width - 12, top: 10, bottom: height - 24, width, height };
  }

  sAt(px) {
    const { left, right } = this.frame;
    if (!this.range) return null;
    const s = this.range.s0 + ((px - left) / (right - left)) * (this.range.s1 - this.range.s0);
    return s >= this.range.s0 && s <= this.range.s1 ? s : null;
  }

  render() {
    const { ratio } = fitCanvas(this.canvas);
    const ctx = this.canvas.getContext("2d");
    ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
    const { left, right, top, bottom, width, height } = this.frame;
    ctx.clearRect(0, 0, width, height);
    if (!this.series.length) {
      ctx.fillStyle = "#8a94a3";
      ctx.font = "12px system-ui, sans-serif";
      ctx.textAlign = "center";
      ctx.fillText("no plan yet", width / 2, height / 2);
      this.range = null;
      return;
    }
    const s1 = Math.max(...this.series.map((p) => p.s[p.s.length - 1])) || 1;
    let v0 = Infinity;
    let v1 = -Infinity;
    for (const p of this.series) for (const v of p.values) { if (v < v0) v0 = v; if (v > v1) v1 = v; }
    if (v0 === v1) { v0 -= 1; v1 += 1; }
    const pad = 0.06 * (v1 - v0);
    v0 -= pad; v1 += pad;
    this.range = { s0: 0, s1 };
    const X = (s) => left + (s / s1) * (right - left);
    const Y = (v) => bottom - ((v - v0) / (v1 - v0)) * (bottom - top);
    ctx.font = "11px system-ui, sans-serif";
    ctx.fillStyle = "#5b6472";
    ctx.strokeStyle = "#e3e7ec";
    ctx.lineWidth = 1;
    const yStep = niceStep(v1 - v0, 4);
    ctx.textAlign = "right";
    ctx.textBaseline = "middle";
    for (let v = Math.ceil(v0 / yStep) * yStep; v <= v1; v += yStep) {
      ctx.beginPath(); ctx.moveTo(left, Y(v)); ctx.lineTo(right, Y(v)); ctx.stroke();
      ctx.fillText(formatTick(Math.abs(v) < yStep / 1e6 ? 0 : v, yStep), left - 5, Y(v));
    }
    const xStep = niceStep(s1, 6);
    ctx.textAlign = "center";
    ctx.textBaseline = "top";
    for (let s = 0; s <= s1 + 1e-9; s += xStep) {
      ctx.beginPath(); ctx.moveTo(X(s), top); ctx.lineTo(X(s), bottom); ctx.stroke();
      ctx.fillText(formatTick(s, xStep), X(s), bottom + 5);
    }
    ctx.strokeStyle = "#9aa3af";
    ctx.strokeRect(left, top, right - left, bottom - top);
    for (const p of this.series) {
      ctx.fillStyle = "rgba(255, 170, 0, 0.25)";
      for (const v of p.violations) {
        const a = p.s[indexAt(p.t, v.t_start)];
        const b = p.s[indexAt(p.t, v.t_end)];
        ctx.fillRect(X(a), top, Math.max(1, X(b) - X(a)), bottom - top);
      }
    }
    for (const p of this.series) {
      ctx.strokeStyle = COLOURS[p.name];
      ctx.lineWidth = 1.6;
      ctx.beginPath();
      p.values.forEach((v, i) => { if (i === 0) ctx.moveTo(X(p.s[i]), Y(v)); else ctx.lineTo(X(p.s[i]), Y(v)); });
      ctx.stroke();
    }
    if (this.hover !== null) {
      ctx.strokeStyle = "#333";
      ctx.setLineDash([3, 3]);
      ctx.beginPath(); ctx.moveTo(X(this.hover), top); ctx.lineTo(X(this.hover), bottom); ctx.stroke();
      ctx.setLineDash([]);
      ctx.textAlign = "left";
      ctx.textBaseline = "top";
      ctx.fillStyle = "#222";
      const texts = this.series.map((p) => `${p.name} ${formatTick(p.values[indexAt(p.s, this.hover)], yStep / 100)}`);
      ctx.fillText(`s ${this.hover.toFixed(2)}  ${texts.join("  ")}`, left + 6, top + 4);
    }
  }
}
