// The page: choose or load a map, place start and goal, edit obstacles, plan one or two
// requests through the public API, follow their progress, and show and compare the results.

import { allowedValues, Api, fieldSchema, ProblemError } from "./api.js";
import { blank, fromCatalogue, fromFiles, FREE, OCCUPIED } from "./mapfile.js";
import { Chart, MapView } from "./view.js";

const $ = (id) => document.getElementById(id);
const api = new Api();
const view = new MapView($("map"));
const charts = [
  new Chart($("kappa"), (s) => { view.highlight = s; view.draw(); }),
  new Chart($("dkappa"), (s) => { view.highlight = s; view.draw(); }),
];
const state = { catalogue: [], images: {}, uploaded: null, running: null, results: {}, jobs: {}, choosing: 0 };
const KEY_STORAGE = "pathplan.apiKey";

// -- problems and status ------------------------------------------------------------------

/** Show an API problem (or another error) to the person; ``append`` keeps those shown. */
function showProblem(error, context = "", append = false) {
  const box = $("problem");
  if (!append) box.replaceChildren();
  if (!error) { box.hidden = true; return; }
  const problem = error instanceof ProblemError ? error.problem
    : error instanceof Error ? { title: "Error", detail: String(error.message || error) } : error;
  const title = document.createElement("strong");
  title.textContent = `${context}${problem.title || "Error"}${problem.status ? ` (${problem.status})` : ""}`;
  const detail = document.createElement("p");
  detail.className = "detail";
  detail.textContent = problem.detail || "";
  box.append(title, detail);
  for (const param of problem.invalid_params || []) {
    const line = document.createElement("p");
    line.className = "field";
    const name = document.createElement("code");
    name.textContent = param.name;
    line.append(name, document.createTextNode(` ${param.reason}`));
    box.append(line);
  }
  if (problem.limit) {
    const line = document.createElement("p");
    line.className = "field";
    line.textContent = `limit: ${problem.limit}`;
    box.append(line);
  }
  box.append(document.createElement("hr"));
  box.hidden = false;
  const fields = (problem.invalid_params || []).map((p) => p.name);
  if (view.start) view.start.bad = fields.includes("body.start");
  if (view.goal) view.goal.bad = fields.includes("body.goal");
  view.draw();
}

// -- catalogue: OpenAPI enums, algorithms, built-in maps -------------------------------------

function fillSelect(select, options, keep) {
  select.replaceChildren(...options.map(([value, label]) => new Option(label, value)));
  if (options.some(([value]) => value === keep)) select.value = keep;
}

async function loadOpenApi() {
  const doc = await api.openapi();
  const methods = allowedValues(fieldSchema(doc, "curve.method"));
  const defaults = {};
  for (const input of document.querySelectorAll("[data-field]")) {
    const schema = fieldSchema(doc, input.dataset.field);
    if (input.dataset.field === "curve.method") {
      const keep = input.value || (input.dataset.plan === "B" && methods.includes("cubic_segments") ? "cubic_segments" : methods[0]);
      fillSelect(input, methods.map((m) => [m, m]), keep);
    } else if (input.tagName === "INPUT" && schema && schema.default !== undefined && schema.default !== null && input.value === "") {
      input.value = schema.default;
      defaults[input.dataset.field] = schema.default;
    }
  }
  return defaults;
}

async function loadCatalogue() {
  const [listed, algorithms] = await Promise.all([api.maps(), api.algorithms()]);
  showProblem(null); // connected: a map that fails to load shows its own problem below
  const maps = listed.filter((m) => m.kind === "builtin"); // the page lists the built-in maps
  state.catalogue = maps;
  for (const select of document.querySelectorAll('[data-field="optimizer.algorithm"]')) {
    fillSelect(select, [["", "default"], ...algorithms.map((a) => [a.name, a.name])], select.value);
  }
  const select = $("map-select");
  const previous = select.value;
  const options = maps.map((m) => [`builtin:${m.name}`, `${m.name} (built-in)`]);
  if (state.uploaded) options.push(["uploaded", state.uploaded.name]);
  fillSelect(select, options, previous);
  if (!view.model) await chooseMap(select.value);
}

async function connect() {
  api.key = $("api-key").value.trim();
  localStorage.setItem(KEY_STORAGE, api.key);
  try {
    await loadCatalogue();
  } catch (error) {
    showProblem(error, error.problem?.status === 401 ? "API key: " : "");
  }
}

// -- the map ----------------------------------------------------------------------------

/** Show a map of the list: the uploaded one, or a built-in one read from its PNG image. */
async function chooseMap(value) {
  const choice = ++state.choosing;
  let model;
  if (value === "uploaded") model = state.uploaded;
  else {
    const info = state.catalogue.find((m) => `builtin:${m.name}` === value);
    if (!info) return;
    try {
      state.images[info.name] ??= await api.bytes(info.image);
      model = await fromCatalogue(info, state.images[info.name]);
    } catch (error) {
      showProblem(error, `Map ${info.name}: `);
      return;
    }
  }
  if (choice === state.choosing) setModel(model); // a later choice wins
}

function setModel(model) {
  if (model.robotRadius !== null) $("robot-radius").value = model.robotRadius; // a built-in's
  view.radius = $("robot-radius").valueAsNumber || 0;
  view.unknownBlocked = $("unknown-blocked").checked;
  view.setModel(model);
  state.results = {};
  renderResults();
  const cases = $("cases");
  cases.replaceChildren();
  for (const [name, points] of Object.entries(model.cases || {})) {
    const button = document.createElement("button");
    button.type = "button";
    button.textContent = `case ${name}`;
    button.title = `start (${points.start.x}, ${points.start.y}), goal (${points.goal.x}, ${points.goal.y})`;
    button.addEventListener("click", () => { setPoint("start", points.start); setPoint("goal", points.goal); });
    cases.append(button);
  }
  const { x0, y0 } = model.extent;
  $("map-info").textContent = `${model.width} × ${model.height} cells of ${model.resolution} map units, origin (${x0}, ${y0})`;
  const first = Object.values(model.cases || {})[0];
  setPoint("start", first ? first.start : null);
  setPoint("goal", first ? first.goal : null);
}

function setPoint(which, point) {
  view[which] = point ? { x: point.x, y: point.y } : null;
  $(`${which}-x`).value = point ? point.x : "";
  $(`${which}-y`).value = point ? point.y : "";
  view.draw();
}

function pointFromInputs(which) {
  const x = $(`${which}-x`).valueAsNumber;
  const y = $(`${which}-y`).valueAsNumber;
  view[which] = Number.isFinite(x) && Number.isFinite(y) ? { x, y } : null;
  view.draw();
}

function round(value) {
  const step = view.model.resolution / 10;
  const digits = Math.max(0, Math.ceil(-Math.log10(step)));
  return Number(value.toFixed(digits));
}

function paint(wx, wy, value) {
  const model = view.model;
  const cell = model.cellOf(wx, wy);
  if (cell < 0) return;
  const radius = Math.max(0, Math.round(2 / (model.resolution * view.view.scale)));
  const col = cell % model.width;
  const row = Math.floor(cell / model.width);
  const c0 = Math.max(0, col - radius), c1 = Math.min(model.width - 1, col + radius);
  const r0 = Math.max(0, row - radius), r1 = Math.min(model.height - 1, row + radius);
  for (let r = r0; r <= r1; r += 1) for (let c = c0; c <= c1; c += 1) model.cells[r * model.width + c] = value;
  model.edited = true;
  view.cellsChanged(c0, r0, c1, r1);
}

function installPointer() {
  const canvas = $("map");
  let drag = null;
  canvas.addEventListener("pointerdown", (event) => {
    canvas.setPointerCapture(event.pointerId);
    const tool = document.querySelector('input[name="tool"]:checked').value;
    drag = { x: event.offsetX, y: event.offsetY, moved: false, tool, paintTool: (tool === "block" || tool === "erase") && event.button === 0 };
    if (drag.paintTool) paint(...view.toWorld(event.offsetX, event.offsetY), tool === "block" ? OCCUPIED : FREE);
  });
  canvas.addEventListener("pointermove", (event) => {
    const [wx, wy] = view.toWorld(event.offsetX, event.offsetY);
    if (view.model) {
      const cell = view.model.cellOf(wx, wy);
      $("cursor").textContent = `x ${wx.toFixed(2)}  y ${wy.toFixed(2)}${cell >= 0 ? `  cell ${cell}` : ""}`;
    }
    if (!drag) return;
    const dx = event.offsetX - drag.x;
    const dy = event.offsetY - drag.y;
    if (Math.abs(dx) + Math.abs(dy) > 3) drag.moved = true;
    if (drag.paintTool) paint(wx, wy, drag.tool === "block" ? OCCUPIED : FREE);
    else if (drag.moved) { view.pan(dx, dy); drag.x = event.offsetX; drag.y = event.offsetY; }
  });
  canvas.addEventListener("pointerup", (event) => {
    if (drag && !drag.moved && !drag.paintTool && view.model && (drag.tool === "start" || drag.tool === "goal")) {
      const [wx, wy] = view.toWorld(event.offsetX, event.offsetY);
      setPoint(drag.tool, { x: round(wx), y: round(wy) });
      if (drag.tool === "start") document.querySelector('input[name="tool"][value="goal"]').checked = true;
    }
    drag = null;
  });
  canvas.addEventListener("wheel", (event) => {
    event.preventDefault();
    view.zoom(Math.exp(-event.deltaY * 0.0015), event.offsetX, event.offsetY);
  }, { passive: false });
  canvas.addEventListener("dblclick", () => view.fit());
  new ResizeObserver(() => { view.draw(); charts.forEach((c) => c.render()); }).observe($("stage"));
}

// -- plan requests ----------------------------------------------------------------------

function setPath(target, dotted, value) {
  const names = dotted.split(".");
  let node = target;
  for (const name of names.slice(0, -1)) node = node[name] ??= {};
  node[names.at(-1)] = value;
}

function merge(target, extra) {
  for (const [key, value] of Object.entries(extra)) {
    if (value && typeof value === "object" && !Array.isArray(value) && target[key] && typeof target[key] === "object") merge(target[key], value);
    else target[key] = value;
  }
  return target;
}

/** The JSON of plan A or B: exactly what any client would POST to /v1/plans. */
function planRequest(name, map, extra) {
  const body = { map, start: view.start && { x: view.start.x, y: view.start.y }, goal: view.goal && { x: view.goal.x, y: view.goal.y } };
  for (const input of document.querySelectorAll(`[data-plan="${name}"]`)) {
    if (input.value === "") continue;
    setPath(body, input.dataset.field, input.tagName === "SELECT" ? input.value : input.valueAsNumber);
  }
  const radius = $("robot-radius").valueAsNumber;
  if (radius > 0) setPath(body, "search.inflation_radius", radius);
  if ($("paper-method").checked) setPath(body, "search.paper_method", true);
  const budget = $("time-budget").valueAsNumber;
  if (budget > 0) body.time_budget_s = budget;
  return merge(body, structuredClone(extra));
}

async function runPlans() {
  if (!view.model) return;
  showProblem(null);
  let extra = {};
  const text = $("extra-json").value.trim();
  if (text) {
    try { extra = JSON.parse(text); } catch (error) { showProblem(new Error(`extra request JSON: ${error.message}`)); return; }
  }
  const names = $("compare").checked ? ["A", "B"] : ["A"];
  const map = view.model.toRequest($("unknown-blocked").checked);
  const controller = new AbortController();
  state.running = { controller, locations: {} };
  state.results = {};
  view.plans = {};
  for (const name of ["A", "B"]) state.jobs[name] = names.includes(name) ? { status: "sending" } : null;
  renderResults();
  $("plan").disabled = true;
  $("cancel").disabled = false;
  try {
    await Promise.all(names.map((name) => runOne(name, planRequest(name, map, extra), controller.signal)));
  } catch (error) {
    if (!controller.signal.aborted) showProblem(error);
  } finally {
    state.running = null;
    $("plan").disabled = false;
    $("cancel").disabled = true;
    renderResults();
  }
}

async function runOne(name, body, signal) {
  let created;
  try {
    created = await api.createPlan(body, signal);
  } catch (error) {
    state.jobs[name] = { status: "rejected" };
    if (error instanceof ProblemError) { showProblem(error, `Plan ${name}: `, true); return; }
    throw error;
  }
  state.running.locations[name] = created.location;
  state.jobs[name] = created.job;
  renderResults();
  const job = await api.follow(created.location, (update) => { state.jobs[name] = update; renderProgress(); }, signal);
  state.jobs[name] = job;
  if (job.status === "succeeded") {
    state.results[name] = job.result;
    view.plans[name] = job.result;
    view.draw();
  } else if (job.status === "failed") {
    showProblem({ title: "job failed", detail: job.error?.reason || "" }, `Plan ${name}: `, true);
  }
  renderResults();
}

async function cancelPlans() {
  const running = state.running;
  if (!running) return;
  await Promise.allSettled(Object.values(running.locations).map((location) => api.cancel(location)));
}

// -- results ----------------------------------------------------------------------------

const fmt = (value, digits = 4) => (value === null || value === undefined ? "–" : Number(value).toPrecision(digits));

function verdict(result) {
  if (!result) return "";
  if (result.feasible) return "feasible";
  const spans = result.violations.length;
  return `INFEASIBLE: ${spans} collision${spans === 1 ? "" : "s"}`;
}

const ROWS = [
  ["verdict", (r) => verdict(r)],
  ["status", (r) => r.status],
  ["method", (r) => r.method],
  ["algorithm", (r) => r.algorithm],
  ["J (cost)", (r) => fmt(r.cost.total, 6)],
  ["length", (r) => fmt(r.cost.length, 5)],
  ["max |κ|", (r) => fmt(r.smoothness.max_curvature)],
  ["max |dκ/ds|", (r) => fmt(r.smoothness.max_curvature_derivative)],
  ["bending energy ∫κ² ds", (r) => fmt(r.smoothness.bending_energy)],
  ["total variation of κ", (r) => fmt(r.smoothness.curvature_variation)],
  ["curvature sign changes", (r) => String(r.smoothness.sign_changes)],
  ["penalty", (r) => fmt(r.cost.penalty)],
  ["min clearance", (r) => fmt(r.min_clearance, 3)],
  ["control points", (r) => String(r.control_points.length)],
  ["path points", (r) => String(r.path.x.length)],
  ["attempts", (r) => String(r.attempts.length)],
  ["seed", (r) => String(r.seed)],
  ["time", (r) => `${(r.elapsed_s * 1000).toFixed(0)} ms`],
];

function progressText(job) {
  if (!job) return "";
  if (!["running", "cancelled"].includes(job.status)) return job.status;
  const p = job.progress || {};
  const attempt = p.attempts ? ` · attempt ${p.attempt}/${p.attempts}` : "";
  const best = Number.isFinite(p.best_cost) ? ` · best ${fmt(p.best_cost, 5)}` : "";
  return `${job.status} · ${p.iteration ?? 0}/${p.iterations ?? "?"}${attempt}${best}`;
}

function renderProgress() {
  for (const name of ["A", "B"]) {
    const cell = document.querySelector(`#summary [data-progress="${name}"]`);
    if (!cell) continue;
    const job = state.jobs[name];
    const p = job?.progress || {};
    const share = p.iterations ? ((p.attempt || 1) - 1 + p.iteration / p.iterations) / (p.attempts || 1) : 0;
    cell.querySelector(".bar span").style.width = `${Math.round(100 * (job?.status === "succeeded" ? 1 : share))}%`;
    cell.querySelector(".text").textContent = progressText(job);
  }
}

function renderResults() {
  const body = $("summary");
  body.replaceChildren();
  const progress = document.createElement("tr");
  progress.innerHTML = "<th>progress</th>";
  for (const name of ["A", "B"]) {
    const cell = document.createElement("td");
    cell.dataset.progress = name;
    cell.innerHTML = '<div class="bar"><span></span></div><div class="text"></div>';
    progress.append(cell);
  }
  body.append(progress);
  for (const [label, value] of ROWS) {
    const row = document.createElement("tr");
    const head = document.createElement("th");
    head.textContent = label;
    row.append(head);
    for (const name of ["A", "B"]) {
      const cell = document.createElement("td");
      const result = state.results[name];
      cell.textContent = result ? value(result) : "";
      if (label === "verdict" && result) {
        cell.className = result.feasible ? "good" : "bad";
        cell.id = `verdict-${name}`;
      }
      row.append(cell);
    }
    body.append(row);
  }
  renderProgress();
  for (const name of ["A", "B"]) {
    const link = $(`download-${name}`);
    const result = state.results[name];
    if (link.href) URL.revokeObjectURL(link.href);
    link.hidden = !result;
    if (result) {
      link.href = URL.createObjectURL(new Blob([JSON.stringify(result, null, 1)], { type: "application/json" }));
      link.download = `plan-${name}-${result.method}-seed${result.seed}.json`;
    } else link.removeAttribute("href");
  }
  const series = (key) => Object.entries(state.results).map(([name, r]) => ({ name, s: r.path.s, t: r.path.t, values: r[key], violations: r.violations }));
  charts[0].set(series("curvature"));
  charts[1].set(series("curvature_derivative_ds"));
}

// -- start ------------------------------------------------------------------------------

function installControls() {
  $("api-key").value = localStorage.getItem(KEY_STORAGE) || "";
  $("api-key").addEventListener("change", connect);
  $("map-select").addEventListener("change", (event) => chooseMap(event.target.value));
  $("map-files").addEventListener("change", async (event) => {
    try {
      const model = await fromFiles(event.target.files);
      state.uploaded = model;
      const select = $("map-select");
      select.querySelector('option[value="uploaded"]')?.remove();
      select.append(new Option(model.name, "uploaded"));
      select.value = "uploaded";
      setModel(model);
      showProblem(null);
    } catch (error) {
      showProblem(error, "Map file: ");
    }
    event.target.value = "";
  });
  $("blank-map").addEventListener("click", () => $("blank-dialog").showModal());
  $("blank-dialog").addEventListener("close", () => {
    const dialog = $("blank-dialog");
    if (dialog.returnValue !== "ok") return;
    const form = dialog.querySelector("form");
    const model = blank(form.width.valueAsNumber, form.height.valueAsNumber, form.cell.valueAsNumber);
    state.uploaded = model;
    const select = $("map-select");
    select.querySelector('option[value="uploaded"]')?.remove();
    select.append(new Option(model.name, "uploaded"));
    select.value = "uploaded";
    document.querySelector('input[name="tool"][value="block"]').checked = true;
    setModel(model);
  });
  for (const which of ["start", "goal"]) {
    for (const axis of ["x", "y"]) $(`${which}-${axis}`).addEventListener("input", () => pointFromInputs(which));
  }
  $("robot-radius").addEventListener("input", () => view.setRadius($("robot-radius").valueAsNumber || 0));
  $("unknown-blocked").addEventListener("change", () => view.setUnknownBlocked($("unknown-blocked").checked));
  $("compare").addEventListener("change", () => document.body.classList.toggle("single", !$("compare").checked));
  $("plan").addEventListener("click", runPlans);
  $("cancel").addEventListener("click", cancelPlans);
  installPointer();
}

async function start() {
  installControls();
  renderResults();
  try {
    await loadOpenApi();
  } catch (error) {
    showProblem(error, "OpenAPI document: ");
  }
  await connect();
  document.body.dataset.ready = "true";
}

start();
