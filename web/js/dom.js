// Small DOM helpers: `h('tag.class', {attrs}, children...)` and formatters.

export function h(spec, attrs, ...children) {
  const [tag, ...classes] = spec.split('.');
  const el = document.createElement(tag || 'div');
  if (classes.length) el.className = classes.join(' ');
  if (attrs && (typeof attrs !== 'object' || attrs instanceof Node || Array.isArray(attrs))) { children.unshift(attrs); attrs = null; }
  for (const [k, v] of Object.entries(attrs || {})) {
    if (v === undefined || v === null || v === false) continue;
    if (k.startsWith('on')) el.addEventListener(k.slice(2), v);
    else if (k === 'text') el.textContent = v;
    else if (k === 'html') el.innerHTML = v;
    else el.setAttribute(k, v === true ? '' : v);
  }
  append(el, children);
  return el;
}

function append(el, children) {
  for (const c of children) {
    if (c === null || c === undefined || c === false) continue;
    if (Array.isArray(c)) append(el, c);
    else el.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
}

export const fmt = {
  num: (v, d = 2) => (v === null || v === undefined || Number.isNaN(v) ? '—' : Number(v).toFixed(d)),
  time: (ms) => (ms ? new Date(ms).toLocaleString() : '—'),
  eta: (s) => (s === null || s === undefined ? '—' : s < 60 ? `${Math.ceil(s)} s` : `${Math.floor(s / 60)} min ${Math.ceil(s % 60)} s`),
  bytes: (b) => (b > 1e6 ? `${(b / 1e6).toFixed(2)} MB` : `${(b / 1e3).toFixed(1)} kB`),
};

export function badge(text) { return h('span.badge.' + String(text || 'none').replace(/[^a-z_]/gi, ''), text || '—'); }

export function empty(text, ...extra) { return h('div.empty', { role: 'status' }, h('p', text), ...extra); }

export function errorBox(e, what) {
  const msg = e && e.status === 0 ? 'The server cannot be reached. Check that `hexbench serve` is running, then reload.' : e && e.message ? e.message : String(e);
  return h('div.error-box', { role: 'alert' }, h('strong', `Could not load ${what}: `), msg);
}

/** A labelled field: `name` is the API's field path; the error span sits next to the input. */
export function field(label, name, input, hint) {
  const id = 'f-' + name.replace(/[^a-z0-9]+/gi, '-');
  input.id = id;
  input.name = name;
  input.dataset.field = name;
  const err = h('span.err', { id: id + '-err', 'data-error-for': name, role: 'alert' });
  input.setAttribute('aria-describedby', id + '-err');
  return h('div.field', h('label', { for: id }, label), input, hint ? h('span.muted', hint) : null, err);
}

export function numberInput(value, attrs = {}) {
  return h('input', { type: 'number', step: 'any', inputmode: 'decimal', value: value ?? '', ...attrs });
}
