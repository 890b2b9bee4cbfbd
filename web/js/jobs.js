// Jobs: a live list over SSE (`/api/events`): state, progress, ETA, bench, specimen, verdict.
import { api, optional } from './api.js';
import { h, fmt, badge, empty, errorBox } from './dom.js';

const FINAL = new Set(['succeeded', 'failed', 'cancelled']);
/** Columns hidden at phone width (kind, bench, specimen, created). */
const OPTIONAL = new Set([1, 5, 6, 8]);

export async function jobsPage(page) {
  const root = page.root;
  const stateSel = h('select', { id: 'jobs-state' },
    ['', 'queued', 'running', 'succeeded', 'failed', 'cancelled', 'interrupted'].map((s) => h('option', { value: s }, s || 'all')));
  const search = h('input', { type: 'search', id: 'jobs-search', maxlength: 100, placeholder: 'name, notes or operator', 'aria-label': 'search jobs by name, notes or operator' });
  const live = h('span.muted', { id: 'jobs-live', role: 'status' }, 'connecting…');
  const body = h('div', { id: 'jobs-body' });
  root.append(h('h1', 'Jobs'), h('div.toolbar', h('label', { for: 'jobs-state' }, 'State'), stateSel,
    h('label', { for: 'jobs-search' }, 'Search'), search, h('a.button', { href: '#/new' }, 'New job'), live), body);

  let benches = new Map(), specimens = new Map();
  try {
    const [b, s] = await Promise.all([api('/api/benches'), api('/api/specimens')]);
    benches = new Map((b || []).map((x) => [x.id, x.name]));
    specimens = new Map(((s && s.items) || s || []).map((x) => [x.id, x.name]));
  } catch { /* names are optional; the list still works */ }

  let rows = new Map();
  let loading = null;
  // Regression jobs link to their regression: job id -> regression id.
  let regressionOf = new Map();
  // Study jobs link to their study: job id -> study id.
  let studyOf = new Map();
  async function load() {
    const text = search.value.trim();
    const q = (stateSel.value ? `&state=${stateSel.value}` : '') + (text ? `&q=${encodeURIComponent(text)}` : '');
    try {
      const page_ = await api(`/api/jobs?limit=100${q}`);
      if (page_.items.some((j) => j.kind === 'regression' && !regressionOf.has(j.id))) {
        try { const r = await optional('/api/regressions?limit=500'); regressionOf = new Map(((r && r.items) || []).map((x) => [x.job_id, x.id])); } catch { /* the link is optional */ }
      }
      if (page_.items.some((j) => j.kind === 'study' && !studyOf.has(j.id))) {
        try { const r = await optional('/api/studies?limit=500'); studyOf = new Map(((r && r.items) || []).map((x) => [x.job_id, x.id])); } catch { /* the link is optional */ }
      }
      render(page_.items, page_.total);
    } catch (e) {
      body.replaceChildren(errorBox(e, 'the jobs'));
    }
  }
  const reload = () => { if (!loading) loading = setTimeout(() => { loading = null; load(); }, 150); };

  function render(items, total) {
    rows = new Map();
    if (!items.length) {
      const text = search.value.trim();
      body.replaceChildren(empty(text ? `No job matches “${text}”.` : stateSel.value ? `No ${stateSel.value} jobs.` : 'No jobs yet.',
        h('p', h('a.button.primary', { href: '#/new' }, 'Start a job'))));
      return;
    }
    const tbody = h('tbody');
    for (const j of items) { const tr = row(j); rows.set(j.id, { tr, j }); tbody.append(tr); }
    body.replaceChildren(h('div.table-wrap', h('table', { id: 'jobs-table' },
      h('caption.muted', { style: 'text-align:left' }, `${items.length} of ${total} jobs, newest first`),
      h('thead', h('tr', ['Job', 'Kind', 'State', 'Progress', 'ETA', 'Bench', 'Specimen', 'Verdict', 'Created', ''].map((c, i) => h('th', { scope: 'col', class: OPTIONAL.has(i) ? 'opt' : null }, c)))),
      tbody)));
  }

  function row(j) {
    const kind = j.kind || 'simulation';
    const actions = h('td');
    if (j.run_id) actions.append(h('a.button.small', { href: `#/runs/${j.run_id}` }, 'Open run'), ' ');
    if (kind === 'regression' && regressionOf.has(j.id)) actions.append(h('a.button.small.regression-link', { href: `#/regressions/${regressionOf.get(j.id)}` }, 'Open regression'), ' ');
    if (kind === 'study' && studyOf.has(j.id)) actions.append(h('a.button.small.study-link', { href: `#/studies/${studyOf.get(j.id)}` }, 'Open study'), ' ');
    if (j.spec && j.spec.excitation) actions.append(h('a.button.small', { href: `#/new?from=${j.id}`, title: 'A new job with this job\'s settings' }, 'New from this'), ' ');
    if (!FINAL.has(j.state)) {
      actions.append(h('button.small', { type: 'button', onclick: async (ev) => {
        ev.target.disabled = true;
        try { await api(`/api/jobs/${j.id}/cancel`, { method: 'POST', body: {} }); } catch (e) { alertIn(actions, e); }
        reload();
      } }, 'Cancel'));
    }
    const p = h('progress', { max: 1, value: j.progress || 0, 'aria-label': `progress of job ${j.id}` });
    return h('tr', { 'data-job': j.id, 'data-state': j.state },
      h('td.wrap.job-name', `#${j.id}`, j.name ? h('span', ' ', h('strong', j.name)) : null,
        j.notes ? h('div.muted.job-notes', { title: j.notes }, j.notes.length > 80 ? `${j.notes.slice(0, 80)}…` : j.notes) : null), h('td.opt', kind), h('td', { class: 'state' }, badge(j.state)),
      h('td', p, h('span.muted', progressText(j))),
      h('td', { class: 'eta' }, j.state === 'running' ? fmt.eta(j.eta_s) : '—'),
      h('td.opt', benches.get(j.bench_id) || (j.bench_id ? `bench ${j.bench_id}` : '—')),
      h('td.opt', j.specimen_id ? h('a', { href: `#/specimens/${j.specimen_id}` }, specimens.get(j.specimen_id) || `specimen ${j.specimen_id}`) : '—'),
      h('td', { class: 'verdict' }, j.verdict ? badge(j.verdict) : j.error ? h('span', { title: j.error }, 'error') : '—'),
      h('td.opt', fmt.time(j.created_at_ms)), actions);
  }

  // "62 %", and while running the phase its progress events name ("confirm 1/2").
  function progressText(j) {
    const pct = ` ${Math.round((j.progress || 0) * 100)} %`;
    return j.state === 'running' && j.phase ? `${pct} · ${j.phase}` : pct;
  }

  function alertIn(el, e) { el.append(h('span.err', { role: 'alert' }, ` ${e.message}`)); }

  function onEvent(kind, ev) {
    const r = rows.get(ev.job_id);
    if (!r) { reload(); return; }
    const j = { ...r.j, state: ev.state, progress: ev.progress, eta_s: ev.eta_s, phase: ev.phase ?? r.j.phase, verdict: ev.verdict ?? r.j.verdict, run_id: ev.run_id ?? r.j.run_id, error: ev.error ?? r.j.error };
    if ((stateSel.value && stateSel.value !== j.state) || search.value.trim()) { reload(); return; }
    if (kind === 'progress' && r.j.state === j.state) {
      r.tr.querySelector('progress').value = j.progress || 0;
      r.tr.querySelector('progress').nextSibling.textContent = progressText(j);
      r.tr.querySelector('.eta').textContent = fmt.eta(j.eta_s);
      r.j = j;
      return;
    }
    const tr = row(j);
    r.tr.replaceWith(tr);
    rows.set(j.id, { tr, j });
  }

  stateSel.addEventListener('change', load);
  let typing = null;
  search.addEventListener('input', () => { clearTimeout(typing); typing = setTimeout(load, 250); });
  await load();
  const es = new EventSource('/api/events');
  es.addEventListener('open', () => { live.textContent = 'live'; });
  es.addEventListener('error', () => { live.textContent = 'reconnecting…'; });
  es.addEventListener('resync', () => { live.textContent = 'live'; reload(); });
  for (const k of ['state', 'progress']) es.addEventListener(k, (m) => { try { onEvent(k, JSON.parse(m.data)); } catch { reload(); } });
  page.onLeave(() => es.close());
}
