// The public API as any client uses it: JSON over fetch, an optional bearer key, RFC 9457
// problems, and the job's server-sent events read from a fetch stream (EventSource cannot
// send an Authorization header).

const TERMINAL = new Set(["succeeded", "failed", "cancelled"]);

/** An API answer that was not 2xx: the problem body (type, title, status, detail, invalid_params). */
export class ProblemError extends Error {
  constructor(problem) {
    super(problem.detail || problem.title);
    this.problem = problem;
  }
}

export class Api {
  constructor(base = "") {
    this.base = base;
    this.key = "";
  }

  headers(extra = {}) {
    return this.key ? { ...extra, Authorization: `Bearer ${this.key}` } : extra;
  }

  async request(method, path, body, signal) {
    const init = { method, headers: this.headers(body ? { "Content-Type": "application/json" } : {}), signal };
    if (body !== undefined) init.body = JSON.stringify(body);
    const response = await fetch(this.base + path, init);
    const type = response.headers.get("content-type") || "";
    const payload = type.includes("json") ? await response.json() : await response.text();
    if (!response.ok) {
      const problem = typeof payload === "object" ? payload
        : { title: response.statusText, status: response.status, detail: String(payload) };
      throw new ProblemError(problem);
    }
    return { payload, response };
  }

  async get(path, signal) { return (await this.request("GET", path, undefined, signal)).payload; }

  /** The bytes of a binary answer (a map's PNG image). */
  async bytes(path, signal) {
    const response = await fetch(this.base + path, { headers: this.headers(), signal });
    if (!response.ok) {
      const problem = (response.headers.get("content-type") || "").includes("json") ? await response.json()
        : { title: response.statusText, status: response.status };
      throw new ProblemError(problem);
    }
    return new Uint8Array(await response.arrayBuffer());
  }

  /** The OpenAPI document (served without the key). */
  openapi() { return this.get("/openapi.json"); }
  maps() { return this.get("/v1/maps"); }
  algorithms() { return this.get("/v1/algorithms"); }

  /** Queue a plan: the job body and its Location. */
  async createPlan(body, signal) {
    const { payload, response } = await this.request("POST", "/v1/plans", body, signal);
    return { job: payload, location: response.headers.get("location") || `/v1/plans/${payload.id}` };
  }

  cancel(location) { return this.request("DELETE", location); }

  /**
   * Follow a job to its end: ``onEvent(job)`` for each progress event of the SSE stream, then
   * the final job (with its result) read with GET. Falls back to long-polling when the stream
   * cannot be read.
   */
  async follow(location, onEvent, signal) {
    try {
      const response = await fetch(`${this.base}${location}/events`, {
        headers: this.headers({ Accept: "text/event-stream" }), signal,
      });
      if (!response.ok || !response.body) throw new Error(`events answered ${response.status}`);
      for await (const event of serverSentEvents(response.body)) {
        let job;
        try { job = JSON.parse(event.data); } catch { continue; }
        onEvent(job);
        if (TERMINAL.has(job.status)) break;
      }
    } catch (error) {
      if (signal?.aborted) throw error;
    }
    for (;;) {
      const job = await this.get(`${location}?wait=10`, signal);
      onEvent(job);
      if (TERMINAL.has(job.status)) return job;
    }
  }
}

/** Parse a text/event-stream body into {event, data} objects (CR, LF or CRLF line ends). */
export async function* serverSentEvents(body) {
  const reader = body.pipeThrough(new TextDecoderStream()).getReader();
  let buffer = "";
  let pendingCR = false; // a chunk ended with CR: a LF opening the next one ends no new line
  let event = { event: "message", data: [] };
  for (;;) {
    const { value, done } = await reader.read();
    if (done) return;
    const text = pendingCR && value.startsWith("\n") ? value.slice(1) : value;
    pendingCR = text.endsWith("\r");
    buffer += text;
    const lines = buffer.split(/\r\n|\r|\n/);
    buffer = lines.pop();
    for (const line of lines) {
      if (line === "") {
        if (event.data.length) yield { event: event.event, data: event.data.join("\n") };
        event = { event: "message", data: [] };
      } else if (!line.startsWith(":")) {
        const colon = line.indexOf(":");
        const name = colon < 0 ? line : line.slice(0, colon);
        const text = colon < 0 ? "" : line.slice(colon + 1).replace(/^ /, "");
        if (name === "event") event.event = text;
        else if (name === "data") event.data.push(text);
      }
    }
  }
}

/** Follow ``$ref``s, ``allOf`` and ``anyOf`` of a JSON schema to the property ``name``. */
function property(doc, schema, name) {
  const resolve = (s) => (s && s.$ref ? resolve(doc.components.schemas[s.$ref.split("/").pop()]) : s);
  const node = resolve(schema);
  if (!node) return undefined;
  if (node.properties && name in node.properties) return resolve(node.properties[name]);
  for (const part of [...(node.allOf || []), ...(node.anyOf || []), ...(node.oneOf || [])]) {
    const found = property(doc, part, name);
    if (found) return found;
  }
  return undefined;
}

/** The schema of a request field by its dotted API name (``curve.method``) in the OpenAPI document. */
export function fieldSchema(doc, dotted) {
  let node = doc.components.schemas.PlanRequest;
  for (const name of dotted.split(".")) node = property(doc, node, name);
  return node;
}

/** The allowed values of an enum-like field (``enum``, ``const`` or an ``anyOf`` of them). */
export function allowedValues(schema) {
  if (!schema) return [];
  if (schema.enum) return schema.enum.filter((v) => v !== null);
  if ("const" in schema) return [schema.const];
  return [...(schema.anyOf || []), ...(schema.oneOf || [])].flatMap(allowedValues);
}
