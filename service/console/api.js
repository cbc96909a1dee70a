// REST access for the console: same origin, token in the Authorization header only.
//
// The token lives in this tab's sessionStorage (gone when the tab closes) and is never put in a
// URL: the control stream is opened with a single-use stream ticket (POST /stream-tickets).

export const API = "/api/v1";
const TOKEN_KEY = "cdpr.console.token";

let token = null;
try { token = window.sessionStorage.getItem(TOKEN_KEY); } catch (_) { token = null; }

export function getToken() { return token; }

export function setToken(value) {
  token = value ? value : null;
  try {
    if (token) window.sessionStorage.setItem(TOKEN_KEY, token);
    else window.sessionStorage.removeItem(TOKEN_KEY);
  } catch (_) { /* storage disabled: keep it in memory */ }
}

export class ApiError extends Error {
  constructor(status, code, message, field) {
    super(message);
    this.status = status;
    this.code = code;
    this.field = field;
  }
}

function headers(json) {
  const h = {};
  if (json) h["Content-Type"] = "application/json";
  if (token) h.Authorization = "Bearer " + token;
  return h;
}

async function failure(resp) {
  let code = "http_" + resp.status;
  let message = resp.statusText || "request failed";
  let field = null;
  try {
    const body = await resp.json();
    if (body && body.error) {
      code = body.error.code; message = body.error.message; field = body.error.field;
    }
  } catch (_) { /* not JSON */ }
  if (resp.status === 401) message += " (enter a token with the needed scope)";
  return new ApiError(resp.status, code, message, field);
}

let modelSink = null;
/** fn(tag): called with the X-CDPR-Model header of every answer that carries one. */
export function onModelTag(fn) { modelSink = fn; }

/** JSON request to the API; throws ApiError with the service's error message. */
export async function api(path, { method = "GET", body = undefined, signal = undefined } = {}) {
  const resp = await fetch(API + path, {
    method, signal, headers: headers(body !== undefined), cache: "no-store",
    body: body === undefined ? undefined : JSON.stringify(body),
  });
  if (!resp.ok) throw await failure(resp);
  const tag = resp.headers.get("X-CDPR-Model");
  if (tag && modelSink) modelSink(tag);
  return resp.json();
}

/** Raw response body (text or blob) of a GET. */
export async function apiRaw(path, kind = "text") {
  const resp = await fetch(API + path, { headers: headers(false), cache: "no-store" });
  if (!resp.ok) throw await failure(resp);
  return kind === "blob" ? resp.blob() : resp.text();
}

/**
 * Run an async job at most once at a time: calls made while it runs coalesce into one more run
 * with the latest state (a dragged slider never queues stale requests).
 */
export function coalesce(fn, delayMs = 0) {
  let running = false;
  let again = false;
  let timer = null;
  async function run() {
    if (running) { again = true; return; }
    running = true;
    try { await fn(); } finally {
      running = false;
      if (again) { again = false; run(); }
    }
  }
  return () => {
    if (delayMs <= 0) { run(); return; }
    if (timer !== null) clearTimeout(timer);
    timer = setTimeout(() => { timer = null; run(); }, delayMs);
  };
}
