// Compare two runs: their summaries, the analysis of A against B as its baseline (GET
// /api/runs/{a}/compare/{b}), the differences between their stored findings, and each channel's
// FRF magnitude of both overlaid.
import { api } from './api.js';
import { h, fmt, badge, empty, errorBox, field, numberInput } from './dom.js';
import { lineChart, chartBox, readout, COLORS } from './plot.js';

/** `ys` sampled at `xs`, linearly interpolated at `at` (null outside). */
function interp(xs, ys, at) {
  const out = new Array(at.length).fill(null);
  let j = 0;
  for (let i = 0; i < at.length; i++) {
    const x = at[i];
    while (j < xs.length - 2 && xs[j + 1] < x) j++;
    if (x < xs[0] || x > xs[xs.length - 1]) continue;
    const t = xs[j + 1] === xs[j] ? 0 : (x - xs[j]) / (xs[j + 1] - xs[j]);
    out[i] = ys[j] + t * (ys[j + 1] - ys[j]);
  }
  return out;
}

/** Findings of A and of B paired by frequency (within 3 %): in both, only in A, only in B. */
export function pairFindings(fa, fb, tol = 0.03) {
  const used = new Set();
  const rows = [];
  for (const a of fa) {
    let best = -1;
    fb.forEach((b, j) => { if (!used.has(j) && Math.abs(b.frequency_hz - a.frequency_hz) <= tol * a.frequency_hz && (best < 0 || Math.abs(b.frequency_hz - a.frequency_hz) < Math.abs(fb[best].frequency_hz - a.frequency_hz))) best = j; });
    if (best >= 0) { used.add(best); rows.push({ kind: 'both', a, b: fb[best] }); } else rows.push({ kind: 'only A', a, b: null });
  }
  fb.forEach((b, j) => { if (!used.has(j)) rows.push({ kind: 'only B', a: null, b }); });
  return rows.sort((x, y) => (x.a || x.b).frequency_hz - (y.a || y.b).frequency_hz);
}

export async function comparePage(page, params) {
  const root = page.root;
  const a = Number(params.get('a')) || null, b = Number(params.get('b')) || null;
  root.append(h('h1', a && b ? `Compare run #${a} with run #${b}` : 'Compare two runs'));
  const ia = numberInput(a ?? '', { min: 1, step: 1 }), ib = numberInput(b ?? '', { min: 1, step: 1 });
  const form = h('form', { id: 'compare-form' }, h('div.toolbar', field('Run A', 'a', ia), field('Run B (A\'s baseline here)', 'b', ib),
    h('button.primary', { type: 'submit' }, 'Compare')));
  form.addEventListener('submit', (ev) => { ev.preventDefault(); location.hash = `#/compare?a=${Number(ia.value)}&b=${Number(ib.value)}`; });
  root.append(form);
  if (!a || !b) { root.append(empty('Choose two runs (their ids are in the job list and on each run page).')); return; }
  let ra, rb, fa, fb, sa, sb, cmp;
  try {
    [ra, rb, fa, fb, sa, sb] = await Promise.all([api(`/api/runs/${a}`), api(`/api/runs/${b}`), api(`/api/runs/${a}/findings`), api(`/api/runs/${b}/findings`),
      api(`/api/runs/${a}/spectra`), api(`/api/runs/${b}/spectra`)]);
  } catch (e) { root.append(errorBox(e, `runs ${a} and ${b}`)); return; }
  try { cmp = await api(`/api/runs/${a}/compare/${b}`); } catch (e) { cmp = { error: e }; }
  if (!page.current()) return;
  const summary = (r, label) => h('section', h('h2', `${label}: `, h('a', { href: `#/runs/${r.id}` }, `run #${r.id}`)), h('dl.kv',
    h('dt', 'Verdict'), h('dd', badge(r.verdict || 'none')), h('dt', 'Specimen'), h('dd', r.specimen_id ? h('a', { href: `#/specimens/${r.specimen_id}` }, `#${r.specimen_id}`) : '—'),
    h('dt', 'Seed'), h('dd', r.seed), h('dt', 'Created'), h('dd', fmt.time(r.created_at_ms))));
  root.append(h('div.two-eq', summary(ra, 'A'), summary(rb, 'B')));

  // The findings' differences.
  const pairs = pairFindings(fa, fb);
  root.append(h('h2', 'Findings: A against B'));
  root.append(pairs.length ? h('div.table-wrap', h('table', { id: 'compare-findings' },
    h('thead', h('tr', ['', 'A (Hz)', 'B (Hz)', 'Δf (%)', 'A strength (dB)', 'B strength (dB)', 'A damping (%)', 'B damping (%)', 'A kind', 'B kind'].map((c) => h('th', { scope: 'col' }, c)))),
    h('tbody', pairs.map((p) => h('tr', { 'data-pair': p.kind }, h('td', p.kind === 'both' ? 'in both' : badge(p.kind === 'only A' ? 'only_in_A' : 'only_in_B')),
      h('td.num', p.a ? fmt.num(p.a.frequency_hz, 2) : '—'), h('td.num', p.b ? fmt.num(p.b.frequency_hz, 2) : '—'),
      h('td.num', p.a && p.b ? fmt.num(((p.a.frequency_hz - p.b.frequency_hz) / p.b.frequency_hz) * 100, 2) : '—'),
      h('td.num', p.a ? fmt.num(p.a.strength_db, 1) : '—'), h('td.num', p.b ? fmt.num(p.b.strength_db, 1) : '—'),
      h('td.num', p.a ? fmt.num(p.a.damping_ratio * 100, 2) : '—'), h('td.num', p.b ? fmt.num(p.b.damping_ratio * 100, 2) : '—'),
      h('td', p.a ? p.a.kind : '—'), h('td', p.b ? p.b.kind : '—')))))) : empty('Neither run has findings.'));
  root.append(h('h3', `The analysis of A with B as its baseline`), cmp.error ? errorBox(cmp.error, 'the comparison')
    : h('p', { id: 'compare-verdict' }, badge(cmp.verdict), ` confidence ${fmt.num(cmp.confidence)}; `,
      (cmp.findings || []).length ? `findings at ${(cmp.findings || []).map((f) => `${f.frequency_hz.toFixed(2)} Hz`).join(', ')}` : 'no finding: A does not differ from B beyond the noise'));

  // Overlaid spectra.
  const grid = h('div.grid-charts', { id: 'compare-spectra' });
  root.append(h('h2', 'Spectra: run A and run B'), h('p.legend-note', 'Blue: run A; red dashed: run B (interpolated onto A\'s frequencies). Drag to zoom, double-click to reset.'), grid);
  const charts = [];
  const group = { charts: [] };
  page.onLeave(() => charts.forEach((u) => { u.hexbenchStop(); u.destroy(); }));
  const byName = new Map(sb.map((c) => [c.channel, c]));
  for (const c of sa) {
    const o = byName.get(c.channel);
    if (!o) continue;
    const x = c.points.map((p) => p.freq_hz);
    const ya = c.points.map((p) => (p.run_magnitude > 0 ? p.run_magnitude : null));
    const yb = interp(o.points.map((p) => p.freq_hz), o.points.map((p) => p.run_magnitude), x).map((v) => (v > 0 ? v : null));
    const unit = c.frf_unit || '';
    const box = chartBox(`${c.channel} (${unit})`, `cmp-${c.channel}`);
    box.dataset.channel = c.channel;
    grid.append(box);
    charts.push(lineChart(box, { series: [{ label: `run #${a}`, stroke: COLORS[0], width: 1.5, value: (u, v) => readout(v, unit) },
      { label: `run #${b}`, stroke: COLORS[1], width: 1.5, dash: [5, 3], value: (u, v) => readout(v, unit) }],
    data: [x, ya, yb], ylog: true, height: 200, xlabel: 'frequency (Hz)', xunit: 'Hz', ylabel: `|H| (${unit})`, sync: 'compare', group,
    markers: pairs.map((p) => ({ x: (p.a || p.b).frequency_hz, label: '', color: p.kind === 'both' ? '#5b6470' : '#d00000' })) }));
  }
  window.hexbenchCharts = { compare: charts };
}
