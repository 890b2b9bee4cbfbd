// Run: spectra per DOF and per leg against the baseline, findings on the curves and in a table,
// a spectrogram, time signals (min/max overview, full resolution on zoom), a top view, downloads.
import { api } from './api.js';
import { confirmButton } from './signatures.js';
import { h, fmt, badge, empty, errorBox } from './dom.js';
import { lineChart, heatmap, topView, topViewLegend, chartBox, bandDrawer, readout, COLORS } from './plot.js';

const POSE = ['x', 'y', 'z', 'roll', 'pitch', 'yaw'];

/** The chart a time signal goes in: pose DOFs each on their own, legs, pressures, commands. */
function group(name) {
  if (name.startsWith('cmd_')) return ['roll', 'pitch', 'yaw'].includes(name.slice(4)) ? 'Commands: rotation' : 'Commands: translation';
  if (name.startsWith('leg_')) return 'Leg lengths';
  if (/^(p_|pressure)/.test(name)) return 'Pressures';
  if (POSE.includes(name)) return `Pose ${name}`;
  return 'Other';
}

/**
 * How a signal is shown: SI lengths in mm, angles in degrees, pressures in kPa; a signal that
 * moves little about a large mean (a pose z of 0.4 m, a leg of 1 m) relative to that mean.
 */
function display(c, mean) {
  const scale = c.unit === 'm' ? 1e3 : c.unit === 'rad' ? 180 / Math.PI : c.unit === 'Pa' ? 1e-3 : 1;
  const unit = c.unit === 'm' ? 'mm' : c.unit === 'rad' ? 'deg' : c.unit === 'Pa' ? 'kPa' : c.unit;
  let lo = Infinity, hi = -Infinity;
  for (let i = 0; i < c.min.length; i++) { if (c.min[i] < lo) lo = c.min[i]; if (c.max[i] > hi) hi = c.max[i]; }
  const relative = c.unit !== 'Pa' && Math.abs(mean) > 5 * (hi - lo) && Math.abs(mean) > 0;
  return { scale, unit, offset: relative ? mean : 0 };
}

/** The spectrogram's top frequency: a little above the sweep's end. */
function sgMax(run) {
  const ex = (run.spec && run.spec.excitation) || {};
  return Math.max(30, Math.ceil((ex.end_hz || ex.freq_hz || 25) * 1.3));
}

/** A finding's one kind: a named known fault with its confidence, else new / shifted / vanished. */
function findingKind(f) {
  if (f.signature) return `known fault: ${f.signature.name} (${Number(f.signature.confidence).toFixed(2)})`;
  return f.kind || (f.novel ? 'new' : '—');
}

/** Fills the run page's name, operator and notes from its job, with an editor for the notes
 * (`PATCH /api/jobs/{id}`: what an engineer adds after looking at the run). */
async function labels(jobId) {
  const [nameEl, opEl, notesEl] = ['run-job-name', 'run-operator', 'run-notes'].map((i) => document.getElementById(i));
  let job;
  try { job = await api(`/api/jobs/${jobId}`); } catch { [nameEl, opEl, notesEl].forEach((e) => { if (e) e.textContent = '—'; }); return; }
  if (!notesEl || !notesEl.isConnected) return;
  nameEl.textContent = job.name || '—';
  opEl.textContent = job.operator || 'not recorded';
  const show = () => {
    const edit = h('button.small', { type: 'button', id: 'edit-notes' }, job.notes ? 'Edit' : 'Add notes');
    notesEl.replaceChildren(h('span', { id: 'run-notes-text' }, job.notes || '—'), ' ', edit);
    edit.addEventListener('click', () => {
      const area = h('textarea', { id: 'notes-input', rows: 3, maxlength: 4000, 'aria-label': 'notes' }, job.notes || '');
      const err = h('span.err', { role: 'alert', 'data-error-for': 'notes' });
      const save = h('button.small.primary', { type: 'button', id: 'save-notes' }, 'Save');
      const cancel = h('button.small', { type: 'button' }, 'Cancel');
      notesEl.replaceChildren(area, h('div.toolbar', save, cancel), err);
      cancel.addEventListener('click', show);
      save.addEventListener('click', async () => {
        save.disabled = true;
        const text = area.value.trim();
        try {
          job = await api(`/api/jobs/${jobId}`, { method: 'PATCH', body: { notes: text || null } });
          show();
        } catch (e) { err.textContent = e.message; save.disabled = false; }
      });
      area.focus();
    });
  };
  show();
}

export async function runPage(page, id) {
  const t0 = performance.now();
  performance.clearMarks(); performance.clearMeasures();
  performance.mark('run-start');
  window.hexbenchPerf = { runId: id, done: false };
  const root = page.root;
  root.append(h('h1', `Run #${id}`), h('p.muted', { id: 'run-loading', role: 'status' }, 'Loading the run…'));
  const charts = [];
  page.onLeave(() => charts.forEach((u) => { u.hexbenchStop && u.hexbenchStop(); u.destroy(); }));

  let run, findings, spectra;
  const mark = (name) => { window.hexbenchPerf[name] = Math.round(performance.now() - t0); };
  // Every request starts at once; the spectrogram of the sweep's main DOF as soon as the summary says which.
  const runReq = api(`/api/runs/${id}`);
  const envReq = api(`/api/runs/${id}/envelope?points=${Math.min(1200, Math.max(300, Math.floor(root.clientWidth)))}`);
  const mainDof = (r) => {
    const d = Object.entries((r.spec && r.spec.excitation && r.spec.excitation.dofs) || {}).filter(([, w]) => w);
    return d.length ? d.sort((a, b) => Math.abs(b[1]) - Math.abs(a[1]))[0][0] : 'z';
  };
  const sgFirst = runReq.then((r) => api(`/api/runs/${id}/spectrogram?channel=${mainDof(r)}&max_hz=${sgMax(r)}`));
  for (const p of [envReq, sgFirst]) p.catch(() => {});
  try {
    [run, findings, spectra] = await Promise.all([runReq, api(`/api/runs/${id}/findings`), api(`/api/runs/${id}/spectra`)]);
    mark('dataMs');
  } catch (e) {
    root.replaceChildren(h('h1', `Run #${id}`), errorBox(e, `run ${id}`));
    window.hexbenchPerf.done = true;
    window.hexbenchPerf.error = e.message;
    return;
  }
  if (!page.current()) return;
  document.getElementById('run-loading').remove();

  // Findings may carry `signature` and `novel` (signature matching): shown as "Known fault".

  // Header: verdict, facts, downloads.
  const spec = run.spec || {};
  const ex = spec.excitation || {};
  root.append(h('div.two',
    h('section', { 'aria-labelledby': 'facts-h' }, h('h2', { id: 'facts-h' }, 'Summary'),
      h('dl.kv',
        h('dt', 'Verdict'), h('dd', { id: 'run-verdict' }, badge(run.verdict || (run.completed ? 'none' : 'incomplete')), run.confidence != null ? ` confidence ${fmt.num(run.confidence)}` : ''),
        h('dt', 'Job'), h('dd', `#${run.job_id}`, ' ', h('a', { href: `#/new?from=${run.job_id}` }, 'new job from this'), ' · ', h('a', { href: `#/compare?a=${id}`, id: 'compare-link' }, 'compare with another run')),
        h('dt', 'Name'), h('dd', { id: 'run-job-name' }, '…'),
        h('dt', 'Operator'), h('dd', { id: 'run-operator' }, '…'),
        h('dt', 'Notes'), h('dd', { id: 'run-notes' }, '…'),
        h('dt', 'Specimen'), h('dd', run.specimen_id ? h('a', { href: `#/specimens/${run.specimen_id}` }, `#${run.specimen_id}`) : '—'),
        h('dt', 'Excitation'), h('dd', ex.type === 'sweep' ? `${ex.law} sweep ${ex.start_hz}–${ex.end_hz} Hz over ${ex.duration_s ?? '?'} s, DOFs ${Object.entries(ex.dofs || {}).filter(([, w]) => w).map(([d]) => d).join(', ')}` : ex.type || '—'),
        h('dt', 'Baseline'), h('dd', run.baseline ? run.baseline.kind + (run.baseline.run_ids ? ` ${run.baseline.run_ids.join(', ')}` : '') : '—'),
        h('dt', 'Samples'), h('dd', `${run.samples} at ${run.sample_rate_hz} Hz (${(run.samples / run.sample_rate_hz).toFixed(1)} s)${run.completed ? '' : ', incomplete'}`),
        h('dt', 'Seed'), h('dd', run.seed), h('dt', 'Software'), h('dd', run.software_version),
        h('dt', 'Stored'), h('dd', fmt.bytes(run.stored_bytes || 0)), h('dt', 'Created'), h('dd', fmt.time(run.created_at_ms))),
      h('h3', 'Downloads'),
      h('div.toolbar', ['json', 'csv', 'uff58'].map((f) => h('a.button.small', { href: `/api/runs/${id}/export?format=${f}`, download: '' }, f.toUpperCase())),
        h('a.button.small', { href: `/api/runs/${id}/report`, id: 'report-link', target: '_blank', rel: 'noopener', title: 'An A4 page to print or save as PDF' }, 'Printable report'))),
    h('section', { 'aria-labelledby': 'top-h' }, h('h2', { id: 'top-h' }, 'Location (top view)'), h('div', { id: 'topview' }))));

  // The job's labels (name, operator, notes): fetched beside the charts, notes editable here.
  labels(run.job_id);

  // Findings table. Each finding's confirmation measurement (a narrow sweep the job added
  // around an uncertain finding) is in the run's summary, in the verdict.
  const verdict = (run.summary && run.summary.verdict) || {};
  const confirmationOf = (f) => ((verdict.findings || []).find((x) => x.frequency_hz === f.frequency_hz) || {}).confirmation;
  const confirmationText = (c) => {
    if (!c) return '—';
    const sweep = `sweep ${fmt.num(c.sweep_hz[0], 1)}–${fmt.num(c.sweep_hz[1], 1)} Hz, ${fmt.num(c.duration_s, 0)} s`;
    if (!c.measured) return `not measured: ${c.note || ''}`;
    return c.confirmed ? `confirmed at ${fmt.num(c.frequency_hz, 2)} Hz (${sweep})` : `not found again (${sweep})`;
  };
  const table = h('div.table-wrap');
  root.append(h('section', { 'aria-labelledby': 'findings-h' }, h('h2', { id: 'findings-h' }, 'Findings'), table));
  if (!findings.length) {
    table.append(empty(run.completed ? 'No findings: nothing rattles beyond the baseline.' : 'This run is incomplete (cancelled): it was not analysed.'));
  } else {
    table.append(h('table', { id: 'findings' },
      h('thead', h('tr', ['#', 'Frequency (Hz)', 'Strength (dB)', 'Damping (%)', 'DOFs', 'Legs', 'Location', 'Onset (s)', 'Mass (kg)', 'Kind', 'Confirmation', '']
        .map((c, i) => h('th', { scope: 'col', class: i > 0 && i < 4 ? 'num' : null }, c)))),
      h('tbody', findings.map((f, k) => h('tr', { 'data-freq': f.frequency_hz },
        h('td', String(k + 1)), h('td.num.freq', fmt.num(f.frequency_hz, 2)), h('td.num', fmt.num(f.strength_db, 1)), h('td.num', fmt.num(f.damping_ratio * 100, 2)),
        h('td', (f.dofs || []).join(', ') || '—'), h('td', (f.legs || []).join(', ') || '—'),
        h('td.wrap', { title: f.reason || '' }, `${f.region}${f.region === 'offset' ? ` ${fmt.num(f.azimuth_deg, 0)}°` : ''}${f.offset_m != null ? `, ${fmt.num(f.offset_m * 1000, 0)} mm off centre` : ''}`),
        h('td', f.onset_s != null ? fmt.num(f.onset_s, 1) : '—'), h('td.mass', f.mass_kg != null ? `${fmt.num(f.mass_kg, 3)}${f.mass_std_err_kg != null ? ` ± ${fmt.num(f.mass_std_err_kg, 3)}` : ''}` : '—'),
        h('td.kind.wrap', findingKind(f)),
        h('td.confirmation.wrap', confirmationText(confirmationOf(f))),
        h('td.wrap.actions', h('button.small', { type: 'button', 'aria-label': `Zoom the spectra to ${fmt.num(f.frequency_hz, 1)} Hz`, onclick: () => zoomSpectra(f.frequency_hz * 0.8, f.frequency_hz * 1.2) }, 'Zoom'), ' ',
          f.signature ? null : confirmButton(id, f, k, (e, sg) => {
            const row = table.querySelectorAll('tbody tr')[k];
            if (e) { row.querySelector('td.actions').append(h('span.err', { role: 'alert' }, ` ${e.message}`)); return; }
            row.querySelector('td.kind').replaceChildren(`known fault: ${sg.name} (confirmed here) `, h('a', { href: '#/signatures' }, 'library'));
            row.querySelector('button.confirm').remove();
          })))))));
  }

  // Findings a confirmation measurement did not find again: listed, not counted.
  if ((verdict.unconfirmed || []).length) {
    table.append(h('p.muted', { id: 'unconfirmed' }, 'Not confirmed by a second measurement, so not counted: ',
      verdict.unconfirmed.map((f) => `${fmt.num(f.frequency_hz, 2)} Hz (${(f.confirmation && f.confirmation.note) || 'not found again'})`).join('; ')));
  }

  // Top view.
  const geo = (run.bench_params && run.bench_params.geometry) || {};
  const radius = geo.platform_radius_m || geo.top_radius_m || 0.3;
  const az = geo.platform_joint_azimuths_deg || [0, 60, 120, 180, 240, 300].map((a) => a + 30);
  document.getElementById('topview').append(topView(radius, az, findings), topViewLegend(findings));

  // Spectra per DOF and per leg: magnitude (run, baseline, ratio) with the FRF's unit, and below it
  // the phase and the coherence, zoomed and read out together.
  const markers = findings.map((f, k) => ({ x: f.frequency_hz, label: `${k + 1}: ${f.frequency_hz.toFixed(2)} Hz`, color: '#d00000' }));
  const xlog = h('input', { type: 'checkbox', id: 'sp-xlog' }), ylog = h('input', { type: 'checkbox', id: 'sp-ylog', checked: true });
  const showPhase = h('input', { type: 'checkbox', id: 'sp-phase', checked: true }), showCoh = h('input', { type: 'checkbox', id: 'sp-coh', checked: true });
  const mode = h('select', { id: 'sp-mode' }, h('option', { value: 'all' }, 'run, baseline and ratio'), h('option', { value: 'both' }, 'run and baseline'),
    h('option', { value: 'ratio' }, 'ratio run / baseline'));
  const spGrid = h('div.grid-charts', { id: 'spectra' });
  const spReset = h('button.small', { type: 'button', id: 'sp-reset', onclick: () => drawSpectra() }, 'Reset spectra zoom');
  root.append(h('section', { 'aria-labelledby': 'spectra-h' }, h('h2', { id: 'spectra-h' }, 'Spectra (FRF per DOF and per leg: magnitude, phase, coherence)'),
    h('div.toolbar', h('label', { for: 'sp-mode' }, 'Show'), mode, h('label', xlog, 'log frequency'), h('label', ylog, 'log magnitude'),
      h('label', showPhase, 'phase'), h('label', showCoh, 'coherence'), spReset),
    h('p.legend-note', 'Solid blue: this run; dashed grey: its baseline (the mean of several, with their band shaded: mean |H| ± k σ); orange: run / baseline (right axis). Red dashed lines: findings. ',
      'Drag across any panel to zoom every spectrum, double-click to reset; the legend under each chart reads out the values at the cursor.'), spGrid));
  const spCharts = [];
  // The charts, for the browser test (zoom linking, axis labels).
  window.hexbenchCharts = { spectra: spCharts };
  const spGroup = { charts: [] };
  // Keyboard-reachable zoom (the charts also zoom by dragging).
  function zoomSpectra(a, b) { spGroup.busy = true; try { for (const u of spCharts) u.setScale('x', { min: a, max: b }); } finally { spGroup.busy = false; } }
  const deg = (r) => (r === null || r === undefined ? null : (r * 180) / Math.PI);
  function drawSpectra() {
    spCharts.splice(0).forEach((u) => { u.hexbenchStop(); u.destroy(); });
    spGroup.charts = [];
    spGrid.replaceChildren();
    if (!spectra.length) { spGrid.append(empty('No spectra: the run was not analysed.')); return; }
    const first = new Set([...Object.entries(ex.dofs || {}).filter(([, w]) => w).map(([d]) => d), ...findings.flatMap((f) => f.dofs || [])]);
    const order = (c) => { if (first.has(c)) return -10 + POSE.indexOf(c); const p = POSE.indexOf(c); return p >= 0 ? p : c.startsWith('leg_') ? 10 + Number(c.slice(4)) : c.startsWith('wrench_') ? 20 + POSE.indexOf(c.slice(7)) : 100; };
    for (const ch of [...spectra].sort((a, b) => order(a.channel) - order(b.channel))) {
      const pts = xlog.checked ? ch.points.filter((p) => p.freq_hz > 0) : ch.points;
      const pos = (v) => (ylog.checked && !(v > 0) ? null : v);
      const x = pts.map((p) => p.freq_hz);
      const unit = ch.frf_unit && ch.frf_unit !== '/' ? ch.frf_unit : '';
      const val = (u2) => (u, v) => readout(v, u2);
      const run_ = { label: 'run', stroke: COLORS[0], width: 1.5, value: val(unit) };
      const base = { label: 'baseline', stroke: '#8a93a0', width: 1.5, dash: [5, 3], value: val(unit) };
      const ratio = { label: 'ratio run / baseline', stroke: COLORS[3], width: 1.2, value: val('') };
      let series, data, y2;
      // Against several baselines: the band of their magnitudes (mean |H| -+ k sigma), drawn
      // filled behind the curves (bandDrawer); its top series carries the legend and readout.
      const banded = mode.value !== 'ratio' && pts.some((p) => typeof p.baseline_band_upper === 'number');
      const bandSeries = [
        { label: 'baselines\' band (mean |H| ± k σ)', stroke: '#8a93a0', width: 0, paths: () => null, points: { show: false },
          value: (u, v, si, i) => (i === null || i === undefined || v === null ? '—' : `${readout(u.data[si + 1][i])} … ${readout(v, unit)}`) },
        { label: 'band low', stroke: '#8a93a0', width: 0, paths: () => null, points: { show: false } },
      ];
      const bandData = [pts.map((p) => pos(p.baseline_band_upper ?? null)), pts.map((p) => pos(p.baseline_band_lower ?? null))];
      if (mode.value === 'ratio') {
        series = [ratio]; data = [x, pts.map((p) => pos(p.ratio_magnitude))];
      } else if (mode.value === 'both') {
        series = [run_, base]; data = [x, pts.map((p) => pos(p.run_magnitude)), pts.map((p) => pos(p.baseline_magnitude))];
      } else {
        series = [run_, base, { ...ratio, scale: 'y2' }];
        data = [x, pts.map((p) => pos(p.run_magnitude)), pts.map((p) => pos(p.baseline_magnitude)), pts.map((p) => pos(p.ratio_magnitude))];
        y2 = { label: 'ratio', log: ylog.checked };
      }
      if (banded) {
        series.splice(2, 0, ...bandSeries);
        data.splice(3, 0, ...bandData);
      }
      const box = chartBox(`${ch.channel}${ch.reference ? ` over ${ch.reference}` : ''}${unit ? ` (${unit})` : ''}`, `sp-${ch.channel}`);
      box.classList.add('spectrum');
      box.dataset.channel = ch.channel;
      box.dataset.unit = unit;
      spGrid.append(box);
      const ylabel = mode.value === 'ratio' ? '|H run / H baseline|' : `|H| (${unit || 'no unit'})`;
      // Every finding is marked on every channel: a rattle often shows on more than its own DOF.
      const mag = h('div.panel.mag'); box.append(mag);
      const magChart = lineChart(mag, { series, data, xlog: xlog.checked, ylog: ylog.checked, height: 200, markers, xlabel: showPhase.checked || showCoh.checked ? '' : 'frequency (Hz)', xunit: 'Hz', ylabel, sync: 'spectra', group: spGroup, y2,
        draw: banded ? bandDrawer([[3, 4, '#8a93a0']]) : undefined });
      if (banded) {
        mag.classList.add('banded');
        // The band is one entry in the legend: its low edge's row is hidden.
        const rows = magChart.root.querySelectorAll('.u-legend .u-series');
        if (rows[4]) rows[4].style.display = 'none';
      }
      spCharts.push(magChart);
      const hasPhase = pts.some((p) => p.run_phase_rad !== null && p.run_phase_rad !== undefined);
      if (showPhase.checked && hasPhase) {
        const ph = h('div.panel.phase'); box.append(ph);
        spCharts.push(lineChart(ph, { series: [{ ...run_, label: 'run phase', value: val('°') }, { ...base, label: 'baseline phase', value: val('°') }],
          data: [x, pts.map((p) => deg(p.run_phase_rad)), pts.map((p) => deg(p.baseline_phase_rad))], xlog: xlog.checked, height: 150,
          markers: markers.map((m) => ({ ...m, label: '' })), xlabel: '', xunit: 'Hz', ylabel: 'phase (°)', yrange: [-200, 200], ysplits: () => [-180, -90, 0, 90, 180], sync: 'spectra', group: spGroup, rightPad: !!y2 }));
      }
      const hasCoh = pts.some((p) => p.coherence !== null && p.coherence !== undefined);
      if (showCoh.checked && hasCoh) {
        const co = h('div.panel.coherence'); box.append(co);
        spCharts.push(lineChart(co, { series: [{ label: 'coherence', stroke: COLORS[2], width: 1.2, value: val('') }],
          data: [x, pts.map((p) => p.coherence)], xlog: xlog.checked, height: 120,
          markers: markers.map((m) => ({ ...m, label: '' })), xlabel: 'frequency (Hz)', xunit: 'Hz', ylabel: 'coherence', yrange: [0, 1.05], ysplits: () => [0, 0.5, 1], sync: 'spectra', group: spGroup, rightPad: !!y2 }));
      }
    }
  }
  for (const c of [xlog, ylog, mode, showPhase, showCoh]) c.addEventListener('change', drawSpectra);
  drawSpectra();
  mark('spectraMs');
  page.onLeave(() => spCharts.forEach((u) => { u.hexbenchStop(); u.destroy(); }));

  // Spectrogram.
  const channels = spectra.map((s) => s.channel);
  const firstDof = (findings[0] && findings[0].dofs && findings[0].dofs[0]) || Object.keys(ex.dofs || { z: 1 })[0] || 'z';
  const sgSel = h('select', { id: 'sg-channel' }, channels.filter((c) => POSE.includes(c) || c.startsWith('leg_')).map((c) => h('option', { value: c }, c)));
  sgSel.value = channels.includes(firstDof) ? firstDof : channels[0] || 'z';
  const canvas = h('canvas.heat', { id: 'spectrogram', role: 'img', 'aria-label': 'Spectrogram heat map: time across, frequency up, amplitude as colour' });
  const sgStatus = h('span.muted', { role: 'status' });
  const sgScale = h('select', { id: 'sg-scale' }, h('option', { value: 'ridge' }, 'relative to the sweep ridge (shows a part\'s dip)'),
    h('option', { value: 'contrast' }, 'contrast (2nd–99.8th percentile)'),
    h('option', { value: 'relative' }, 'each frequency above its median'), h('option', { value: 'full' }, 'full (top 80 dB)'));
  root.append(h('section', { 'aria-labelledby': 'sg-h' }, h('h2', { id: 'sg-h' }, 'Spectrogram'),
    h('div.toolbar', h('label', { for: 'sg-channel' }, 'Channel'), sgSel, h('label', { for: 'sg-scale' }, 'Colour scale'), sgScale, sgStatus), h('div.chart', canvas)));
  let sgData = null;
  async function loadSpectrogram(first) {
    sgStatus.textContent = 'loading…';
    try {
      sgData = await (first || api(`/api/runs/${id}/spectrogram?channel=${encodeURIComponent(sgSel.value)}&max_hz=${sgMax(run)}`));
      sgSel.value = sgData.channel;
      heatmap(canvas, sgData, findings, sgScale.value);
      sgStatus.textContent = `${sgData.times_s.length} frames of ${sgData.frame_s} s, ${sgData.unit}`;
    } catch (e) {
      sgStatus.textContent = '';
      canvas.replaceWith(errorBox(e, 'the spectrogram'));
    }
  }
  sgSel.addEventListener('change', () => loadSpectrogram());
  sgScale.addEventListener('change', () => { if (sgData) heatmap(canvas, sgData, findings, sgScale.value); });
  const sgDone = loadSpectrogram(sgFirst).then(() => mark('spectrogramMs'));

  // Time signals: min/max envelope overview; a zoom fetches that window (full resolution when short).
  const sigBox = h('div.grid-charts', { id: 'signals' });
  const sigStatus = h('span.muted', { id: 'sig-status', role: 'status' });
  const reset = h('button.small', { type: 'button', id: 'sig-reset' }, 'Reset zoom');
  root.append(h('section', { 'aria-labelledby': 'sig-h' }, h('h2', { id: 'sig-h' }, 'Time signals'),
    h('div.toolbar', reset, h('span.muted', 'Drag across a chart to zoom (full resolution once the window is short); double-click or Reset to go back.'), sigStatus), sigBox));
  const sigCharts = new Map();
  window.hexbenchCharts.signals = sigCharts;
  page.onLeave(() => sigCharts.forEach((u) => { u.hexbenchStop(); u.destroy(); }));
  // Each channel's display (unit, scale, offset), fixed by the overview so a zoom keeps it.
  const shown = new Map();
  function toGroups(env) {
    const groups = new Map();
    for (const c of env.channels) { const g = group(c.name); if (!groups.has(g)) groups.set(g, []); groups.get(g).push(c); }
    return groups;
  }
  function groupData(env, chans) {
    const d = [env.time_s];
    for (const c of chans) {
      const t = shown.get(c.name) || { scale: 1, offset: 0 };
      const f = (v) => (v - t.offset) * t.scale;
      d.push(Array.from(c.max, f)); d.push(Array.from(c.min, f));
    }
    return d;
  }
  function status(env) {
    sigStatus.textContent = env.bucket === 1 ? `${env.t0_s.toFixed(2)}–${env.t1_s.toFixed(2)} s at full resolution (${env.sample_rate_hz} Hz)`
      : `${env.t0_s.toFixed(1)}–${env.t1_s.toFixed(1)} s, min/max of ${env.bucket} samples per point (drawn as a band)`;
  }
  let overview = null;
  async function zoom(a, b) {
    sigStatus.textContent = 'loading…';
    try {
      const env = a === null ? overview : await api(`/api/runs/${id}/envelope?t0=${a}&t1=${b}&points=1200`);
      for (const [g, chans] of toGroups(env)) { const u = sigCharts.get(g); if (u) u.setData(groupData(env, chans)); }
      status(env);
    } catch (e) { sigStatus.textContent = `zoom failed: ${e.message}`; }
  }
  reset.addEventListener('click', () => zoom(null));
  try {
    overview = await envReq;
    if (!page.current()) return;
    for (const c of overview.channels) {
      let sum = 0;
      for (let i = 0; i < c.min.length; i++) sum += (c.min[i] + c.max[i]) / 2;
      shown.set(c.name, display(c, c.min.length ? sum / c.min.length : 0));
    }
    const onsets = findings.filter((f) => f.onset_s != null).map((f) => ({ x: f.onset_s, label: `onset ${f.frequency_hz.toFixed(1)} Hz`, color: '#d00000' }));
    for (const [g, chans] of toGroups(overview)) {
      const units = [...new Set(chans.map((c) => shown.get(c.name).unit))];
      const offs = chans.map((c) => shown.get(c.name)).filter((t) => t.offset);
      const rel = !offs.length ? '' : chans.length === 1
        ? `, relative to ${(offs[0].offset * offs[0].scale).toFixed(1)} ${offs[0].unit}` : ', each relative to its mean';
      const box = chartBox(`${g} (${units.join(', ')}${rel})`, `sig-${g.replace(/\W+/g, '-')}`);
      box.classList.add('signal');
      box.dataset.unit = units.join(',');
      sigBox.append(box);
      const series = [], pairs = [];
      chans.forEach((c, k) => {
        const col = COLORS[k % COLORS.length], unit = shown.get(c.name).unit;
        // The max series carries the legend and the readout ("min … max"); the band is drawn by bandDrawer.
        series.push({ label: c.name, stroke: col, width: 1, paths: () => null, points: { show: false },
          value: (u, v, si, i) => (i === null || i === undefined || v === null ? '—' : u.data[si + 1][i] === v ? readout(v, unit) : `${readout(u.data[si + 1][i])} … ${readout(v, unit)}`) },
        { label: `${c.name} min`, stroke: col, width: 0, paths: () => null, points: { show: false } });
        pairs.push([series.length - 1, series.length, col]);
      });
      const u = lineChart(box, { series, data: groupData(overview, chans), draw: bandDrawer(pairs), height: 180, xlabel: 's',
        ylabel: units.join(', '), markers: onsets, sync: 'signals', onSelect: (a, b) => zoom(a, b), onReset: () => zoom(null) });
      // Each channel is a band (max and min series): list it once in the legend.
      u.root.querySelectorAll('.u-legend .u-series').forEach((row, i) => { if (i > 0 && i % 2 === 0) row.style.display = 'none'; });
      sigCharts.set(g, u);
    }
    status(overview);
    mark('signalsMs');
    // The spectrogram can show any recorded channel.
    const cur = sgSel.value;
    sgSel.replaceChildren(...overview.channels.map((c) => h('option', { value: c.name }, c.name)));
    sgSel.value = overview.channels.some((c) => c.name === cur) ? cur : overview.channels[0].name;
  } catch (e) {
    sigBox.replaceChildren(errorBox(e, 'the time signals'));
  }
  await sgDone;
  await new Promise((r) => requestAnimationFrame(() => r()));
  performance.mark('run-rendered');
  performance.measure('run-render', 'run-start', 'run-rendered');
  Object.assign(window.hexbenchPerf, { done: true, renderMs: performance.now() - t0 });
  root.append(h('p.muted', { id: 'render-time' }, `Rendered in ${Math.round(performance.now() - t0)} ms.`));
}
