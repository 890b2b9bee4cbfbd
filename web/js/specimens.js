// Specimens: the list (and a form to add one); a specimen's baselines and the history of its
// runs: which peaks appeared when.
import { api } from './api.js';
import { h, fmt, badge, empty, errorBox, field, numberInput } from './dom.js';
import { lineChart, chartBox, COLORS } from './plot.js';

export async function specimensPage(page) {
  const root = page.root;
  root.append(h('h1', 'Specimens'));
  const list = h('div');
  root.append(list);
  async function load() {
    try {
      const items = await api('/api/specimens?limit=500');
      if (!items.length) { list.replaceChildren(empty('No specimens yet. Add one below; jobs can then name it.')); return; }
      list.replaceChildren(h('div.table-wrap', h('table', { id: 'specimens' },
        h('thead', h('tr', ['Specimen', 'Mass (kg)', 'Centre of gravity (m)', 'Description', 'Created'].map((c) => h('th', { scope: 'col' }, c)))),
        h('tbody', items.map((s) => h('tr', h('td', h('a', { href: `#/specimens/${s.id}` }, `#${s.id} ${s.name}`)), h('td.num', fmt.num(s.mass_kg, 2)),
          h('td', (s.cog_m || []).map((v) => fmt.num(v, 3)).join(', ')), h('td', s.description || ''), h('td', fmt.time(s.created_at_ms))))))));
    } catch (e) { list.replaceChildren(errorBox(e, 'the specimens')); }
  }
  const err = h('div', { role: 'alert' });
  const form = h('form', { id: 'new-specimen', novalidate: true },
    h('fieldset', h('legend', 'Add a specimen'), h('div.fields',
      field('Name', 'name', h('input', { type: 'text', required: true })), field('Mass (kg)', 'mass_kg', numberInput('')),
      [0, 1, 2].map((i) => field(`Centre of gravity ${'xyz'[i]} (m)`, `cog_m[${i}]`, numberInput(0))),
      field('Description', 'description', h('input', { type: 'text' }))), err, h('button.primary', { type: 'submit' }, 'Add specimen')));
  form.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    for (const e of form.querySelectorAll('[data-error-for]')) e.textContent = '';
    err.replaceChildren();
    const v = (n) => form.querySelector(`[name="${CSS.escape(n)}"]`).value;
    const num = (n) => (v(n).trim() === '' ? null : Number(v(n)));
    try {
      await api('/api/specimens', { method: 'POST', body: { name: v('name'), mass_kg: num('mass_kg'), cog_m: [0, 1, 2].map((i) => num(`cog_m[${i}]`)), description: v('description') } });
      form.reset();
      load();
    } catch (e) {
      const slot = e.field && form.querySelector(`[data-error-for="${CSS.escape(e.field)}"]`);
      if (slot) slot.textContent = e.message; else err.replaceChildren(h('div.error-box', e.message));
    }
  });
  root.append(form);
  await load();
}

export async function specimenPage(page, id) {
  const root = page.root;
  let s, base, jobs;
  try {
    [s, base, jobs] = await Promise.all([api(`/api/specimens/${id}`), api(`/api/specimens/${id}/baselines`), api(`/api/jobs?specimen_id=${id}&limit=200`)]);
  } catch (e) {
    root.append(h('h1', `Specimen #${id}`), errorBox(e, `specimen ${id}`));
    return;
  }
  root.append(h('h1', `Specimen #${s.id}: ${s.name}`), h('p.muted', `${s.mass_kg} kg, centre of gravity ${(s.cog_m || []).join(', ')} m. ${s.description || ''}`));

  // Baselines.
  const baseBox = h('div');
  const runIn = numberInput('', { step: 1, min: 1 });
  const baseErr = h('span.err', { role: 'alert' });
  const renderBase = (ids) => {
    baseBox.replaceChildren(ids.length
      ? h('ul', ids.map((r) => h('li', h('a', { href: `#/runs/${r}` }, `run #${r}`), ' ', h('button.small', { type: 'button', onclick: async () => {
        try { renderBase((await api(`/api/specimens/${id}/baselines/${r}`, { method: 'DELETE' })).run_ids); } catch (e) { baseErr.textContent = e.message; }
      } }, `Unmark run ${r}`))))
      : empty('No baselines yet: mark a good run of this specimen as its baseline.'));
  };
  renderBase(base.run_ids || []);
  const mark = h('form.toolbar', { novalidate: true }, field('Run id', 'run_id', runIn), h('button', { type: 'submit' }, 'Mark as baseline'), baseErr);
  mark.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    baseErr.textContent = '';
    try { renderBase((await api(`/api/specimens/${id}/baselines`, { method: 'POST', body: { run_id: Number(runIn.value) } })).run_ids); } catch (e) { baseErr.textContent = e.message; }
  });
  root.append(h('h2', 'Baselines'), baseBox, mark);

  // History: every finished run of the specimen and its peaks.
  root.append(h('h2', 'History of runs'));
  const done = (jobs.items || []).filter((j) => j.run_id).reverse();
  if (!done.length) { root.append(empty('No runs of this specimen yet.', h('p', h('a.button.primary', { href: '#/new' }, 'Start a job')))); return; }
  const found = await Promise.all(done.map((j) => api(`/api/runs/${j.run_id}/findings`).catch(() => [])));
  const baseIds = new Set(base.run_ids || []);
  const box = chartBox('Peaks found per run (frequency over time)', 'history-chart');
  root.append(box);
  // One point per finding: x = run time, y = frequency; runs without findings show on the axis.
  const xs = [], ys = [], pass = [];
  done.forEach((j, k) => {
    const t = (j.finished_at_ms || j.created_at_ms) / 1000;
    if (!found[k].length) { xs.push(t); ys.push(null); pass.push(0); }
    for (const f of found[k]) { xs.push(t); ys.push(f.frequency_hz); pass.push(null); }
  });
  const order = xs.map((_, i) => i).sort((a, b) => xs[a] - xs[b]);
  const u = lineChart(box, {
    series: [{ label: 'peak (Hz)', stroke: COLORS[1], width: 0, points: { show: true, size: 8, fill: COLORS[1] } },
      { label: 'no peak', stroke: COLORS[2], width: 0, points: { show: true, size: 8, fill: COLORS[2] } }],
    data: [order.map((i) => xs[i]), order.map((i) => ys[i]), order.map((i) => pass[i])], height: 220, xtime: true, xlabel: 'run finished', ylabel: 'Hz',
  });
  u.setScale('x', { min: Math.min(...xs) - 60, max: Math.max(...xs) + 60 });
  page.onLeave(() => { u.hexbenchStop(); u.destroy(); });

  // Drift of every run against the baselines' mean level (dB): a trend before any finding.
  const drift = new Map();
  if ((base.run_ids || []).length) {
    let d = null;
    try { d = await api(`/api/specimens/${id}/drift`); } catch (e) { root.append(errorBox(e, 'drift')); }
    const pts = d ? d.runs.filter((r) => r.median_abs_db !== null) : [];
    for (const r of d ? d.runs : []) drift.set(r.run_id, r);
    if (pts.length) {
      const dbox = chartBox(`Drift against the baselines (${d.channel}, |FRF| in dB; baselines: ${d.baseline_run_ids.map((r) => `#${r}`).join(', ')})`, 'drift-chart');
      root.append(dbox);
      const dx = pts.map((r) => r.created_at_ms / 1000);
      const du = lineChart(dbox, {
        series: [{ label: 'median |change| (dB)', stroke: COLORS[0], width: 1.5, points: { show: true, size: 7, fill: COLORS[0] } },
          { label: '95th percentile |change| (dB)', stroke: COLORS[3], width: 1, dash: [5, 3], points: { show: true, size: 6 } },
          { label: 'mean change (dB)', stroke: COLORS[2], width: 1, points: { show: true, size: 5 } }],
        data: [dx, pts.map((r) => r.median_abs_db), pts.map((r) => r.p95_abs_db), pts.map((r) => r.mean_db)], height: 220, xtime: true, xlabel: 'run stored', ylabel: 'dB',
      });
      du.setScale('x', { min: Math.min(...dx) - 60, max: Math.max(...dx) + 60 });
      page.onLeave(() => { du.hexbenchStop(); du.destroy(); });
    }
  }
  const driftCell = (runId) => {
    const r = drift.get(runId);
    return r && r.median_abs_db !== null ? `${r.median_abs_db.toFixed(2)} / ${r.p95_abs_db.toFixed(2)}` : '—';
  };
  root.append(h('div.table-wrap', h('table', { id: 'history' },
    h('thead', h('tr', ['Run', 'Finished', 'Verdict', 'Peaks (Hz)', 'Drift (dB, median / p95)', 'Baseline', ''].map((c) => h('th', { scope: 'col' }, c)))),
    h('tbody', done.map((j, k) => {
      const prev = k > 0 ? found[k - 1].map((f) => f.frequency_hz) : [];
      const peaks = found[k].map((f) => {
        const isNew = !prev.some((p) => Math.abs(p - f.frequency_hz) <= 0.03 * f.frequency_hz);
        return h('span', { title: isNew && k > 0 ? 'appeared in this run' : '' }, `${f.frequency_hz.toFixed(2)}${isNew && k > 0 ? ' (new)' : ''} `);
      });
      return h('tr', h('td', h('a', { href: `#/runs/${j.run_id}` }, `#${j.run_id}`)), h('td', fmt.time(j.finished_at_ms)), h('td', badge(j.verdict)),
        h('td', peaks.length ? peaks : '—'), h('td.drift', driftCell(j.run_id)), h('td.is-base', baseIds.has(j.run_id) ? 'yes' : ''),
        h('td', h('a.button.small', { href: `#/new?from=${j.id}` }, 'New from this'), ' ',
          baseIds.size && !baseIds.has(j.run_id) ? h('a.button.small', { href: `#/compare?a=${j.run_id}&b=${[...baseIds][0]}` }, 'Compare with baseline') : null, ' ',
          baseIds.has(j.run_id) ? null : h('button.small.make-base', { type: 'button', onclick: async (ev) => {
            ev.target.disabled = true;
            try {
              const ids = (await api(`/api/specimens/${id}/baselines`, { method: 'POST', body: { run_id: j.run_id } })).run_ids;
              renderBase(ids); ev.target.closest('tr').querySelector('td.is-base').textContent = 'yes'; ev.target.remove();
            } catch (e) { ev.target.disabled = false; baseErr.textContent = e.message; }
          } }, 'Make baseline')));
    })))));
}
