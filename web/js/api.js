// The API client: JSON in and out, the API's `{error, field, message}` errors as ApiError, and
// a "server down" signal for the banner.

const listeners = new Set();
let down = false;

/** Calls `f(isDown)` whenever reachability changes. */
export function onReachability(f) { listeners.add(f); }

function setDown(d) {
  if (d !== down) { down = d; for (const f of listeners) f(d); }
}

/** An error answered by the API (or `status` 0 when the server cannot be reached). */
export class ApiError extends Error {
  constructor(status, body) {
    super(body && body.message ? body.message : `HTTP ${status}`);
    this.status = status;
    this.error = body && body.error;
    this.field = body && body.field;
  }
}

export function token() { return localStorage.getItem('hexbench.token') || ''; }
export function setToken(t) { if (t) localStorage.setItem('hexbench.token', t); else localStorage.removeItem('hexbench.token'); }

/** `fetch` a JSON resource; throws ApiError. */
export async function api(path, opts = {}) {
  const headers = { Accept: 'application/json' };
  if (opts.body !== undefined) headers['Content-Type'] = 'application/json';
  if (opts.method && opts.method !== 'GET' && token()) headers.Authorization = `Bearer ${token()}`;
  let r;
  try {
    r = await fetch(path, { method: opts.method || 'GET', headers, body: opts.body === undefined ? undefined : JSON.stringify(opts.body) });
  } catch (e) {
    setDown(true);
    throw new ApiError(0, { error: 'unreachable', message: 'The server cannot be reached.' });
  }
  setDown(false);
  const text = await r.text();
  let body = null;
  try { body = text ? JSON.parse(text) : null; } catch { body = null; }
  if (!r.ok) throw new ApiError(r.status, body || { error: 'http', message: `HTTP ${r.status} ${r.statusText}` });
  return body;
}

/** Like `api`, but a 404 (an endpoint this server does not have yet) gives `null`. */
export async function optional(path) {
  try { return await api(path); } catch (e) { if (e.status === 404) return null; throw e; }
}

/** Polls `/healthz` so the banner appears even when nothing else is being fetched. */
export function watchHealth(periodMs = 5000) {
  const tick = async () => {
    try { await api('/healthz'); } catch { /* the banner shows it */ }
    setTimeout(tick, periodMs);
  };
  setTimeout(tick, periodMs);
}
