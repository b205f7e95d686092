// Maps in the page: one model (cells 0 free, 100 occupied, -1 unknown; row 0 at the bottom,
// cell = row * width + col as in the API), read from the catalogue (a built-in map's trinary
// PNG), a map_server YAML + PGM/PNG, a request's map JSON, or made blank; sent to the API as a
// ROS OccupancyGrid object. Also the zone a robot radius inflates around the blocked cells.

export const FREE = 0;
export const OCCUPIED = 100;
export const UNKNOWN = -1;

export class GridModel {
  constructor({ name, width, height, resolution, origin = { x: 0, y: 0 }, cells, builtin = null, cases = {}, robotRadius = null }) {
    Object.assign(this, { name, width, height, resolution, origin, cells, builtin, cases, robotRadius });
    this.edited = false;
  }

  get extent() {
    const { x, y } = this.origin;
    return { x0: x, y0: y, x1: x + this.width * this.resolution, y1: y + this.height * this.resolution };
  }

  /** The extent of the cells that are not unknown (the whole map when none is known). */
  get knownExtent() {
    const { width, height, cells, resolution, origin } = this;
    let c0 = width, c1 = -1, r0 = height, r1 = -1;
    for (let row = 0; row < height; row += 1) {
      const line = row * width;
      for (let col = 0; col < width; col += 1) {
        if (cells[line + col] === UNKNOWN) continue;
        if (col < c0) c0 = col;
        if (col > c1) c1 = col;
        if (row < r0) r0 = row;
        r1 = row;
      }
    }
    if (c1 < 0) return this.extent;
    return {
      x0: origin.x + c0 * resolution, x1: origin.x + (c1 + 1) * resolution,
      y0: origin.y + r0 * resolution, y1: origin.y + (r1 + 1) * resolution,
    };
  }

  /** Cell number of a point, or -1 outside the map. */
  cellOf(x, y) {
    const col = Math.floor((x - this.origin.x) / this.resolution);
    const row = Math.floor((y - this.origin.y) / this.resolution);
    if (col < 0 || row < 0 || col >= this.width || row >= this.height) return -1;
    return row * this.width + col;
  }

  /** The request's ``map``: the built-in name while unchanged, else an OccupancyGrid. */
  toRequest(unknownIsBlocked) {
    if (this.builtin && !this.edited) return { builtin: this.builtin };
    return {
      info: { resolution: this.resolution, width: this.width, height: this.height, origin: { ...this.origin } },
      data: Array.from(this.cells),
      occupied_threshold: 50,
      unknown_is_blocked: unknownIsBlocked,
    };
  }
}

/**
 * Cells (row 0 at the bottom) of grey levels (row 0 at the top) read as map_server's trinary
 * mode: ``p = (255 - v) / 255`` (``v / 255`` with ``negate``), occupied when
 * ``p > occupied``, free when ``p < free``, unknown otherwise.
 */
export function trinaryCells(width, height, grey, { negate = false, occupied = 0.65, free = 0.196 } = {}) {
  const cells = new Int8Array(width * height);
  for (let row = 0; row < height; row += 1) {
    const source = (height - 1 - row) * width;
    for (let col = 0; col < width; col += 1) {
      const v = grey[source + col] / 255;
      const p = negate ? v : 1 - v;
      cells[row * width + col] = p > occupied ? OCCUPIED : p < free ? FREE : UNKNOWN;
    }
  }
  return cells;
}

/** A built-in map as ``GET /v1/maps`` lists it, with the bytes of its ``image`` (a trinary PNG). */
export async function fromCatalogue(info, png) {
  const { width, height, grey } = await readPng(png);
  if (width !== info.width || height !== info.height) throw new Error(`${info.name}: the image is ${width} × ${height}, the map ${info.width} × ${info.height}`);
  return new GridModel({
    name: info.name, width, height, resolution: info.cell_size, origin: { ...info.origin },
    cells: trinaryCells(width, height, grey), builtin: info.name, cases: info.cases,
    robotRadius: info.robot_radius ?? 0,
  });
}

/**
 * The zone a robot of ``radius`` inflates: cells that are not blocked but whose square is
 * nearer than ``radius`` to a blocked cell's square (as the planner's ``GridMap.inflate``).
 * Written into ``zone`` (1 inside, 0 outside) for the cells of the column/row rectangle
 * ``c0..c1 x r0..r1``; unknown cells count as blocked when ``unknownBlocked``.
 */
export function inflate(model, radius, unknownBlocked, zone, c0 = 0, r0 = 0, c1 = model.width - 1, r1 = model.height - 1) {
  const { width, height, cells, resolution } = model;
  const blocked = (i) => cells[i] === OCCUPIED || (unknownBlocked && cells[i] === UNKNOWN);
  for (let row = r0; row <= r1; row += 1) zone.fill(0, row * width + c0, row * width + c1 + 1);
  if (!(radius > 0)) return;
  const reach = Math.ceil(radius / resolution);
  const offsets = [];
  for (let dy = -reach; dy <= reach; dy += 1) {
    for (let dx = -reach; dx <= reach; dx += 1) {
      const gap = Math.hypot(Math.max(Math.abs(dx) - 1, 0), Math.max(Math.abs(dy) - 1, 0)) * resolution;
      if ((dx || dy) && gap < radius) offsets.push([dx, dy]);
    }
  }
  const rows = [Math.max(0, r0 - reach), Math.min(height - 1, r1 + reach)];
  const cols = [Math.max(0, c0 - reach), Math.min(width - 1, c1 + reach)];
  for (let row = rows[0]; row <= rows[1]; row += 1) {
    for (let col = cols[0]; col <= cols[1]; col += 1) {
      const cell = row * width + col;
      if (!blocked(cell)) continue;
      let edge = false; // only a blocked cell beside a free one can be the nearest to a free cell
      for (let dy = -1; dy <= 1 && !edge; dy += 1) {
        for (let dx = -1; dx <= 1 && !edge; dx += 1) {
          const r = row + dy, c = col + dx;
          edge = r >= 0 && c >= 0 && r < height && c < width && !blocked(r * width + c);
        }
      }
      if (!edge) continue;
      for (const [dx, dy] of offsets) {
        const r = row + dy, c = col + dx;
        if (r < r0 || r > r1 || c < c0 || c > c1) continue;
        const target = r * width + c;
        if (!blocked(target)) zone[target] = 1;
      }
    }
  }
}

export function blank(width, height, resolution) {
  return new GridModel({ name: `blank ${width} × ${height}`, width, height, resolution, cells: new Int8Array(width * height) });
}

/** A request's map object other than a built-in one: OccupancyGrid, 0/1 rows, or a cell list. */
export function fromMapJson(value, name) {
  if (value.info && value.data) {
    const { info } = value;
    const threshold = value.occupied_threshold ?? 50;
    const cells = Int8Array.from(value.data, (v) => (v < 0 ? UNKNOWN : v >= threshold ? OCCUPIED : FREE));
    const origin = info.origin?.position ?? info.origin ?? { x: 0, y: 0 };
    return new GridModel({ name, width: info.width, height: info.height, resolution: info.resolution, origin: { x: origin.x ?? 0, y: origin.y ?? 0 }, cells });
  }
  if (Array.isArray(value.occupancy)) {
    const height = value.occupancy.length;
    const width = value.occupancy[0].length;
    const cells = new Int8Array(width * height);
    value.occupancy.forEach((row, r) => row.forEach((v, c) => { cells[r * width + c] = v ? OCCUPIED : FREE; }));
    return new GridModel({ name, width, height, resolution: value.cell_size ?? 1, cells });
  }
  if (Number.isInteger(value.width) && Number.isInteger(value.height)) {
    const cells = new Int8Array(value.width * value.height);
    for (const cell of value.blocked || []) cells[cell] = OCCUPIED;
    return new GridModel({ name, width: value.width, height: value.height, resolution: value.cell_size ?? 1, cells });
  }
  throw new Error(`${name}: not a map (an OccupancyGrid with info and data, occupancy rows, or width/height/blocked)`);
}

/** A YAML line without its comment: a ``#`` at the start or after a space, outside quotes. */
function uncomment(line) {
  let quote = null;
  for (let i = 0; i < line.length; i += 1) {
    const ch = line[i];
    if (quote) { if (ch === quote) quote = null; } else if (ch === "'" || ch === '"') quote = ch;
    else if (ch === "#" && (i === 0 || /\s/.test(line[i - 1]))) return line.slice(0, i);
  }
  return line;
}

/**
 * The flat ``key: value`` YAML map_server files are written in (numbers, strings, [lists] on
 * one line). The service reads any YAML (PyYAML); the page reads this common form.
 */
export function parseMapYaml(text) {
  const meta = {};
  for (const raw of text.split(/\r?\n/)) {
    const line = uncomment(raw).trim();
    if (!line) continue;
    const colon = line.indexOf(":");
    if (colon < 0) throw new Error(`cannot read map YAML line ${JSON.stringify(raw)}`);
    const key = line.slice(0, colon).trim();
    const value = line.slice(colon + 1).trim().replace(/^['"]|['"]$/g, "");
    meta[key] = value.startsWith("[") ? value.replace(/[[\]]/g, "").split(",").filter((v) => v.trim()).map(Number) : value;
  }
  return meta;
}

/** Grey levels (row 0 at the top) of a binary or ASCII 8-bit PGM. */
export function readPgm(bytes) {
  const magic = String.fromCharCode(bytes[0], bytes[1]);
  if (magic !== "P5" && magic !== "P2") throw new Error("not a PGM image (P2/P5)");
  let position = 2;
  const tokens = [];
  const isSpace = (b) => b === 32 || (b >= 9 && b <= 13);
  while (tokens.length < 3) {
    while (position < bytes.length && isSpace(bytes[position])) position += 1;
    if (bytes[position] === 35) { // a '#' comment runs to the end of the line
      while (position < bytes.length && bytes[position] !== 10) position += 1;
      continue;
    }
    const begin = position;
    while (position < bytes.length && !isSpace(bytes[position])) position += 1;
    if (begin === position) throw new Error("truncated PGM header");
    tokens.push(Number(new TextDecoder().decode(bytes.subarray(begin, position))));
  }
  const [width, height, maxval] = tokens;
  if (!(maxval > 0 && maxval <= 255)) throw new Error(`only 8-bit PGM images are supported (maxval ${maxval})`);
  const count = width * height;
  let grey;
  if (magic === "P5") {
    grey = bytes.slice(position + 1, position + 1 + count);
  } else {
    const values = new TextDecoder().decode(bytes.subarray(position)).trim().split(/\s+/).map(Number);
    grey = Uint8Array.from(values.slice(0, count));
  }
  if (grey.length !== count) throw new Error("PGM image has fewer pixels than its header says");
  if (maxval !== 255) grey = grey.map((v) => Math.round((v * 255) / maxval));
  return { width, height, grey };
}

/** Grey levels of a PNG decoded by the browser, with Pillow's "L" weights (ITU-R 601-2). */
export async function readPng(bytes) {
  const bitmap = await createImageBitmap(new Blob([bytes], { type: "image/png" }), {
    colorSpaceConversion: "none", premultiplyAlpha: "none",
  });
  const canvas = new OffscreenCanvas(bitmap.width, bitmap.height);
  const context = canvas.getContext("2d");
  context.drawImage(bitmap, 0, 0);
  const rgba = context.getImageData(0, 0, bitmap.width, bitmap.height).data;
  const grey = new Uint8Array(bitmap.width * bitmap.height);
  for (let i = 0; i < grey.length; i += 1) {
    grey[i] = (rgba[4 * i] * 19595 + rgba[4 * i + 1] * 38470 + rgba[4 * i + 2] * 7471 + 0x8000) >> 16;
  }
  return { width: bitmap.width, height: bitmap.height, grey };
}

/**
 * A map_server map (trinary mode, as ``planner_core.maps.formats`` and map_server read it):
 * ``p = (255 - v) / 255`` (``v / 255`` with ``negate``), occupied when ``p > occupied_thresh``,
 * free when ``p < free_thresh``, unknown otherwise; image row 0 is the top of the map.
 */
export async function fromMapServer(yamlText, images, name) {
  const meta = parseMapYaml(yamlText);
  const imageName = String(meta.image || "").split("/").pop();
  const bytes = images.get(imageName);
  if (!bytes) throw new Error(`${name} names the image ${JSON.stringify(meta.image)}: choose it together with the YAML`);
  const resolution = Number(meta.resolution);
  if (!(resolution > 0)) throw new Error(`${name}: resolution must be a positive number`);
  const origin = meta.origin || [0, 0, 0];
  if (Math.abs(origin[2] || 0) > 1e-9) throw new Error(`${name}: rotated map origins (yaw != 0) are not supported`);
  const occupied = Number(meta.occupied_thresh ?? 0.65);
  const free = Number(meta.free_thresh ?? 0.196);
  const negate = Number(meta.negate ?? 0) !== 0;
  const isPgm = bytes[0] === 0x50 && (bytes[1] === 0x35 || bytes[1] === 0x32);
  const { width, height, grey } = isPgm ? readPgm(bytes) : await readPng(bytes);
  const cells = trinaryCells(width, height, grey, { negate, occupied, free });
  return new GridModel({ name, width, height, resolution, origin: { x: origin[0], y: origin[1] }, cells });
}

/** A map from files chosen together: a YAML with its image, or one JSON map object. */
export async function fromFiles(files) {
  const list = Array.from(files);
  const yaml = list.find((f) => /\.ya?ml$/i.test(f.name));
  if (yaml) {
    const images = new Map();
    for (const file of list) if (file !== yaml) images.set(file.name, new Uint8Array(await file.arrayBuffer()));
    return fromMapServer(await yaml.text(), images, yaml.name);
  }
  const json = list.find((f) => /\.json$/i.test(f.name));
  if (!json) throw new Error("choose a map_server YAML with its PGM/PNG image, or an OccupancyGrid JSON file");
  const value = JSON.parse(await json.text());
  return fromMapJson(value.map && !value.info ? value.map : value, json.name);
}
