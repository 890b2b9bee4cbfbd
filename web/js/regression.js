// Regression: the latest regression runs, and per case the history (pass/fail and the found
// frequency over software versions). Until the server has /api/regressions this page says so.
import { api, optional } from './api.js';
import { h, fmt, badge, empty, errorBox } from './dom.js';
import { lineChart, chartBox, COLORS } from './plot.js';

const pct = (v) => (v == null ? '—' : `${(v * 100).toFixed(1)} %`);

export async function regressionsPage(page) {
  const root = page.root;
  root.append(h('h1', 'Regression'));
  let list;
  try { list = await optional('/api/regressions'); } catch (e) { root.append(errorBox(e, 'the regression runs')); return; }
  if (list === null) { root.append(empty('Regression runs are not available on this server (no /api/regressions).')); return; }
  const status = h('span', { role: 'status' });
  const start = h('button.primary', { type: 'button', onclick: async () => {
    start.disabled = true;
    try {
      const r = await api('/api/regressions', { method: 'POST', body: { cases: 'all' } });
      status.replaceChildren(`Started regression `, h('a', { href: `#/regressions/${r.id}` }, `#${r.id}`), ` (job #${r.job_id}).`);
    }
    catch (e) { status.textContent = `Could not start: ${e.message}`; }
    start.disabled = false;
  } }, 'Run the regression now');
  root.append(h('div.toolbar', start, status));
  const box = h('div', { id: 'regressions-box' });
  root.append(box);
  function render(items) {
    if (!items.length) { box.replaceChildren(empty('No regression runs yet.')); return; }
    box.replaceChildren(h('div.table-wrap', h('table', { id: 'regressions' },
      h('thead', h('tr', ['Run', 'State', 'Progress', 'Version', 'Created', 'Cases passed', 'Detection', 'False alarms', 'Median freq. error'].map((c) => h('th', { scope: 'col' }, c)))),
      h('tbody', items.map((r) => h('tr', { 'data-regression': r.id, 'data-state': r.state }, h('td', h('a', { href: `#/regressions/${r.id}` }, `#${r.id}`)), h('td', badge(r.state)),
        h('td', h('progress', { max: r.cases_total || 1, value: r.cases_done ?? 0 }), ` ${r.cases_done ?? 0} / ${r.cases_total}`), h('td', r.software_version),
        h('td', fmt.time(r.created_at_ms)), h('td', `${r.cases_passed ?? '—'} / ${r.cases_total ?? '—'}`), h('td', pct(r.detection_rate)),
        h('td', pct(r.false_alarm_rate)), h('td', pct(r.median_freq_error))))))));
  }
  render(list.items || []);
  // Live: any job event (a regression is a job) refreshes the list.
  refreshOnJobEvents(page, async () => { const n = await api('/api/regressions'); if (page.current()) render(n.items || []); });
}

/** Calls `reload()` after any job's event (at most every 500 ms), and every 5 s as a fallback, while the page is open. */
export function refreshOnJobEvents(page, reload) {
  let pending = null;
  const refresh = () => {
    if (pending) return;
    pending = setTimeout(async () => {
      try { await reload(); } catch { /* the banner says when the server is down */ }
      pending = null;
    }, 500);
  };
  const es = new EventSource('/api/events');
  for (const k of ['state', 'progress', 'resync']) es.addEventListener(k, refresh);
  const timer = setInterval(refresh, 5000);
  page.onLeave(() => { es.close(); clearInterval(timer); });
}

const FINAL = new Set(['succeeded', 'failed', 'cancelled', 'interrupted']);

/** Calls `f(event)` for the events of job `jobId` (over SSE), and every `pollMs` while the page is open. */
export function follow(page, jobId, f, pollMs = 4000) {
  const es = new EventSource('/api/events');
  for (const k of ['state', 'progress']) es.addEventListener(k, (m) => { try { const e = JSON.parse(m.data); if (e.job_id === jobId) f(e); } catch { /* a malformed event: the poll catches up */ } });
  es.addEventListener('resync', () => f(null));
  const timer = setInterval(() => f(null), pollMs);
  page.onLeave(() => { es.close(); clearInterval(timer); });
  return () => { es.close(); clearInterval(timer); };
}

export async function regressionPage(page, id) {
  const root = page.root;
  root.append(h('h1', `Regression #${id}`));
  let r, catalog;
  try { [r, catalog] = await Promise.all([optional(`/api/regressions/${id}`), optional('/api/catalog')]); } catch (e) { root.append(errorBox(e, `regression ${id}`)); return; }
  if (r === null) { root.append(empty(`No regression #${id} on this server.`)); return; }
  const cases = new Set(((catalog && catalog.items) || []).map((c) => c.name));
  const head = h('div', { id: 'regression-state', role: 'status', 'aria-live': 'polite' });
  const tableBox = h('div.table-wrap');
  const detail = h('div', { id: 'case-history' });
  root.append(head, tableBox, detail);
  let eta = null;
  // The case jobs running now (a regression fans out into one job per case: any worker takes them).
  let runningCases = [];
  function render() {
    const done = r.cases_done ?? (r.cases || []).length;
    const running = !FINAL.has(r.state);
    head.replaceChildren(
      h('p', badge(r.state), ' ', h('progress', { id: 'regression-progress', max: r.cases_total || 1, value: done, 'aria-label': 'cases done' }),
        ` ${done} of ${r.cases_total} cases done`, running && eta != null ? `, about ${fmt.eta(eta)} left` : '',
        ' · job ', h('a', { href: '#/jobs' }, `#${r.job_id}`)),
      running && runningCases.length ? h('p', { id: 'regression-running' }, 'Running now: ',
        runningCases.map((j, i) => [i ? ', ' : '', h('strong', j.name || `job #${j.id}`), j.worker_id ? ` on ${j.worker_id}` : ''])) : null,
      h('p', { id: 'regression-figures' }, `${r.software_version}, ${fmt.time(r.created_at_ms)}: ${r.cases_passed} of ${done} finished cases passed`,
        running ? ` (${r.cases_total - done} still to run)` : '', `; detection ${pct(r.detection_rate)}, false alarms ${pct(r.false_alarm_rate)}, median frequency error ${pct(r.median_freq_error)}.`));
    // Which worker ran each case: shown where the store records it (PostgreSQL, several workers).
    const workers = (r.cases || []).some((c) => c.worker_id);
    const rows = (r.cases || []).map((c) => h('tr', { 'data-case': c.case, 'data-job': c.job_id ?? '' }, h('td.wrap', { title: c.why || '' }, c.case), h('td', badge(c.pass ? 'pass' : 'fail')), h('td', c.expected_verdict), h('td', c.found_verdict),
      h('td', (c.expected_freq_hz || []).map((f) => f.toFixed(2)).join(', ') || '—'), h('td', (c.found_freq_hz || []).map((f) => f.toFixed(2)).join(', ') || '—'),
      h('td', pct(c.freq_error)), h('td', fmt.num(c.time_s, 1)), workers ? h('td', c.worker_id || '—') : null,
      h('td', h('button.small', { type: 'button', onclick: () => history(c.case) }, 'History'), ' ',
        c.run_id ? h('a.button.small', { href: `#/runs/${c.run_id}` }, 'Open run') : null, ' ',
        cases.has(c.case) ? h('a.button.small', { href: `#/new?case=${encodeURIComponent(c.case)}` }, 'New job from case') : null)));
    if (!rows.length) {
      tableBox.replaceChildren(empty(running ? `The regression is ${r.state}: cases appear here as they finish.` : 'This regression stored no case results.'));
      return;
    }
    tableBox.replaceChildren(h('table', { id: 'cases' },
      h('thead', h('tr', ['Case', 'Result', 'Expected', 'Found', 'Expected (Hz)', 'Found (Hz)', 'Freq. error', 'Time (s)', workers ? 'Worker' : null, ''].filter((c) => c !== null).map((c) => h('th', { scope: 'col' }, c)))),
      h('tbody', rows)));
  }
  render();
  let pending = null;
  const refresh = () => {
    if (pending) return;
    pending = setTimeout(async () => {
      try {
        const [n, kids] = await Promise.all([api(`/api/regressions/${id}`), api(`/api/jobs?parent_job_id=${r.job_id}&state=running&limit=100`)]);
        runningCases = (kids && kids.items) || [];
        if (page.current()) { r = n; render(); if (FINAL.has(r.state)) stop(); }
      } catch { /* the banner says when the server is down */ }
      pending = null;
    }, 300);
  };
  const stop = FINAL.has(r.state) ? () => {} : follow(page, r.job_id, (e) => { if (e && e.eta_s !== undefined) eta = e.eta_s; refresh(); });
  let chart = null;
  page.onLeave(() => { if (chart) { chart.hexbenchStop(); chart.destroy(); } });
  async function history(name) {
    if (chart) { chart.hexbenchStop(); chart.destroy(); chart = null; }
    detail.replaceChildren(h('h2', `History of ${name}`));
    try {
      const hist = await api(`/api/regressions/cases/${encodeURIComponent(name)}/history`);
      const items = [...(hist.items || [])].sort((a, b) => a.created_at_ms - b.created_at_ms);
      if (!items.length) { detail.append(empty('No history for this case yet.')); return; }
      const box = chartBox('Found frequency per regression run (green: pass, red: fail)', 'case-chart');
      detail.append(box);
      const x = items.map((_, i) => i + 1);
      const f = (it) => (it.found_freq_hz && it.found_freq_hz.length ? it.found_freq_hz[0] : null);
      chart = lineChart(box, {
        series: [{ label: 'pass (Hz)', stroke: COLORS[2], width: 0, points: { show: true, size: 9, fill: COLORS[2] } },
          { label: 'fail (Hz)', stroke: COLORS[1], width: 0, points: { show: true, size: 9, fill: COLORS[1] } }],
        data: [x, items.map((it) => (it.pass ? f(it) ?? 0 : null)), items.map((it) => (!it.pass ? f(it) ?? 0 : null))], height: 200, xlabel: 'regression run', ylabel: 'Hz',
      });
      detail.append(h('div.table-wrap', h('table', h('thead', h('tr', ['#', 'Regression', 'Version', 'Date', 'Result', 'Found (Hz)'].map((c) => h('th', { scope: 'col' }, c)))),
        h('tbody', items.map((it, i) => h('tr', h('td', String(i + 1)), h('td', h('a', { href: `#/regressions/${it.regression_id}` }, `#${it.regression_id}`)), h('td', it.software_version),
          h('td', fmt.time(it.created_at_ms)), h('td', badge(it.pass ? 'pass' : 'fail')), h('td', (it.found_freq_hz || []).map((v) => v.toFixed(2)).join(', ') || '—')))))));
    } catch (e) { detail.append(errorBox(e, `the history of ${name}`)); }
  }
}
