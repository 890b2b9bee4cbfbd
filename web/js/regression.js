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
    try { const r = await api('/api/regressions', { method: 'POST', body: {} }); status.textContent = `Started regression #${r.id} (job #${r.job_id}).`; }
    catch (e) { status.textContent = `Could not start: ${e.message}`; }
    start.disabled = false;
  } }, 'Run the regression now');
  root.append(h('div.toolbar', start, status));
  const items = list.items || [];
  if (!items.length) { root.append(empty('No regression runs yet.')); return; }
  root.append(h('div.table-wrap', h('table', { id: 'regressions' },
    h('thead', h('tr', ['Run', 'State', 'Version', 'Created', 'Cases passed', 'Detection', 'False alarms', 'Median freq. error'].map((c) => h('th', { scope: 'col' }, c)))),
    h('tbody', items.map((r) => h('tr', h('td', h('a', { href: `#/regressions/${r.id}` }, `#${r.id}`)), h('td', badge(r.state)), h('td', r.software_version),
      h('td', fmt.time(r.created_at_ms)), h('td', `${r.cases_passed ?? '—'} / ${r.cases_total ?? '—'}`), h('td', pct(r.detection_rate)),
      h('td', pct(r.false_alarm_rate)), h('td', pct(r.median_freq_error))))))));
}

export async function regressionPage(page, id) {
  const root = page.root;
  root.append(h('h1', `Regression #${id}`));
  let r, catalog;
  try { [r, catalog] = await Promise.all([optional(`/api/regressions/${id}`), optional('/api/catalog')]); } catch (e) { root.append(errorBox(e, `regression ${id}`)); return; }
  if (r === null) { root.append(empty(`No regression #${id} on this server.`)); return; }
  const cases = new Set(((catalog && catalog.items) || []).map((c) => c.name));
  root.append(h('p', `${r.software_version}, ${fmt.time(r.created_at_ms)}: ${r.cases_passed} of ${r.cases_total} cases passed; detection ${pct(r.detection_rate)}, false alarms ${pct(r.false_alarm_rate)}, median frequency error ${pct(r.median_freq_error)}.`));
  const detail = h('div', { id: 'case-history' });
  root.append(h('div.table-wrap', h('table', { id: 'cases' },
    h('thead', h('tr', ['Case', 'Result', 'Expected', 'Found', 'Expected (Hz)', 'Found (Hz)', 'Freq. error', 'Time (s)', ''].map((c) => h('th', { scope: 'col' }, c)))),
    h('tbody', (r.cases || []).map((c) => h('tr', h('td', { title: c.why || '' }, c.case), h('td', badge(c.pass ? 'pass' : 'fail')), h('td', c.expected_verdict), h('td', c.found_verdict),
      h('td', (c.expected_freq_hz || []).map((f) => f.toFixed(2)).join(', ') || '—'), h('td', (c.found_freq_hz || []).map((f) => f.toFixed(2)).join(', ') || '—'),
      h('td', pct(c.freq_error)), h('td', fmt.num(c.time_s, 1)),
      h('td', h('button.small', { type: 'button', onclick: () => history(c.case) }, 'History'), ' ',
        cases.has(c.case) ? h('a.button.small', { href: `#/new?case=${encodeURIComponent(c.case)}` }, 'New job from case') : null)))))), detail);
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
