// Studies: randomized detection studies run as jobs (each draw a job of its own, on any
// worker). The list starts one; a study's page shows its rates with their 95 % intervals as
// the draws come in, and the whole report as `hexbench study` prints it.
import { api, optional } from './api.js';
import { h, fmt, badge, empty, errorBox, field, numberInput } from './dom.js';
import { follow, refreshOnJobEvents } from './regression.js';

const FINAL = new Set(['succeeded', 'failed', 'cancelled', 'interrupted']);

/** A proportion with its Wilson interval: `42.9 % [15.8, 75.0] (3/7)`. */
function prop(p) {
  if (!p || p.n === 0 || p.rate == null) return `n/a (${p ? p.n : 0})`;
  const f = (v) => (v * 100).toFixed(1);
  return `${f(p.rate)} % [${f(p.lower95)}, ${f(p.upper95)}] (${p.k}/${p.n})`;
}

export async function studiesPage(page) {
  const root = page.root;
  root.append(h('h1', 'Studies'));
  let list;
  try { list = await optional('/api/studies'); } catch (e) { root.append(errorBox(e, 'the studies')); return; }
  if (list === null) { root.append(empty('Studies are not available on this server (no /api/studies).')); return; }
  const draws = numberInput(120, { min: 1, step: 1 });
  const seed = numberInput(1, { min: 0, step: 1 });
  const status = h('span', { role: 'status', id: 'study-status' });
  const start = h('button.primary', { type: 'submit' }, 'Start the study');
  const form = h('form', { id: 'new-study', novalidate: true, onsubmit: async (ev) => {
    ev.preventDefault();
    start.disabled = true;
    for (const e of form.querySelectorAll('[data-error-for]')) e.textContent = '';
    try {
      const r = await api('/api/studies', { method: 'POST', body: { draws: Number(draws.value), seed: Number(seed.value) } });
      status.replaceChildren('Started study ', h('a', { href: `#/studies/${r.id}` }, `#${r.id}`), ` (job #${r.job_id}).`);
    } catch (e) {
      const box = e.field && form.querySelector(`[data-error-for="${e.field}"]`);
      if (box) box.textContent = e.message; else status.textContent = `Could not start: ${e.message}`;
    }
    start.disabled = false;
  } },
  h('div.toolbar', field('Draws', 'draws', draws, 'each a job of its own'), field('Seed', 'seed', seed, 'same spec and seed, same cases'), start, status));
  root.append(h('p.muted', 'A study draws cases at random from the default study spec (payloads, parts, sweeps, noise, baselines: `hexbench study --print-spec`) and scores what the detector finds: false-alarm and detection rates with their 95 % intervals, per stratum, and POD.'), form);
  const box = h('div', { id: 'studies-box' });
  root.append(box);
  function render(items) {
    if (!items.length) { box.replaceChildren(empty('No studies yet.')); return; }
    box.replaceChildren(h('div.table-wrap', h('table', { id: 'studies' },
      h('thead', h('tr', ['Study', 'State', 'Draws', 'Seed', 'Version', 'Created'].map((c) => h('th', { scope: 'col' }, c)))),
      h('tbody', items.map((r) => h('tr', { 'data-study': r.id, 'data-state': r.state }, h('td', h('a', { href: `#/studies/${r.id}` }, `#${r.id}`)), h('td', badge(r.state)),
        h('td', h('progress', { max: r.draws_total || 1, value: r.draws_done ?? 0 }), ` ${r.draws_done ?? 0} / ${r.draws_total}`), h('td', String(r.seed)),
        h('td', r.software_version), h('td', fmt.time(r.created_at_ms))))))));
  }
  render(list.items || []);
  // Live: any job event (a study and its draws are jobs) refreshes the list.
  refreshOnJobEvents(page, async () => { const n = await api('/api/studies'); if (page.current()) render(n.items || []); });
}

export async function studyPage(page, id) {
  const root = page.root;
  root.append(h('h1', `Study #${id}`));
  let s;
  try { s = await optional(`/api/studies/${id}`); } catch (e) { root.append(errorBox(e, `study ${id}`)); return; }
  if (s === null) { root.append(empty(`No study #${id} on this server.`)); return; }
  const head = h('div', { id: 'study-state', role: 'status', 'aria-live': 'polite' });
  const figures = h('div', { id: 'study-figures' });
  const table = h('pre', { id: 'study-table', class: 'report-text' });
  root.append(head, figures, h('h2', 'Report'), h('p.muted', 'As `hexbench study` prints it for this spec and seed (over the draws stored so far).'), h('div.table-wrap', table));
  function render() {
    const r = s.report;
    const running = !FINAL.has(s.state);
    head.replaceChildren(h('p', badge(s.state), ' ', h('progress', { id: 'study-progress', max: s.draws_total || 1, value: s.draws_done, 'aria-label': 'draws done' }),
      ` ${s.draws_done} of ${s.draws_total} draws done`, running ? ' (draws appear as they finish)' : '', ` · seed ${s.seed} · ${s.software_version} · job `,
      h('a', { href: '#/jobs' }, `#${s.job_id}`)));
    const rows = [
      ['False-alarm rate (rigid runs)', prop(r.overall.fpr)],
      ['Detection rate (loose parts)', prop(r.overall.tpr)],
      ['Location right (found parts)', prop(r.location_right)],
      ['Mass within 20 %', prop(r.mass_within_20pct)],
      ['Extra findings per run', fmt.num(r.extra_findings_per_run, 3)],
    ];
    figures.replaceChildren(h('div.table-wrap', h('table', { id: 'study-rates' }, h('tbody', rows.map(([k, v]) => h('tr', h('th', { scope: 'row' }, k), h('td', v)))))));
    table.textContent = s.table;
  }
  render();
  let pending = null;
  const refresh = () => {
    if (pending) return;
    pending = setTimeout(async () => {
      try { const n = await api(`/api/studies/${id}`); if (page.current()) { s = n; render(); if (FINAL.has(s.state)) stop(); } } catch { /* banner */ }
      pending = null;
    }, 500);
  };
  const stop = FINAL.has(s.state) ? () => {} : follow(page, s.job_id, () => refresh());
}
