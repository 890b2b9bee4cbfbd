// Plot helpers over uPlot: line charts that fill their box, findings drawn as markers, a
// spectrogram heat map on a canvas and a top view of the platform in SVG.
import uPlot from '../vendor/uplot/uPlot.esm.js';
import { h } from './dom.js';

export const COLORS = ['#1f5fbf', '#d1495b', '#2a9d8f', '#e9a000', '#7b2cbf', '#5c677d', '#0096c7', '#bc4749', '#6a994e', '#ff7f51', '#9d4edd', '#386641'];

/** One number at `p` significant digits: plain for ordinary magnitudes, exponent form otherwise. */
function num(v, p) {
  const a = Math.abs(v);
  if (a === 0) return '0';
  if (a < 1e-3 || a >= 1e5) return v.toExponential(Math.max(0, p - 1)).replace('e+', 'e');
  return String(Number(v.toPrecision(p)));
}

/** Tick labels: the fewest significant digits that keep every label distinct (no "3e+5" twice). */
export function ticks(vals) {
  const shown = vals.filter((v) => v !== null && v !== undefined);
  let step = Infinity;
  for (let i = 1; i < shown.length; i++) step = Math.min(step, Math.abs(shown[i] - shown[i - 1]));
  const tol = Number.isFinite(step) && step > 0 ? step * 0.01 : Math.abs(shown[0] || 0) * 1e-6;
  for (let p = 1; p <= 8; p++) {
    const labels = shown.map((v) => num(v, p));
    if (new Set(labels).size === labels.length && labels.every((l, i) => Math.abs(Number(l) - shown[i]) <= tol)) {
      return vals.map((v) => (v === null || v === undefined ? '' : num(v, p)));
    }
  }
  return vals.map((v) => (v === null || v === undefined ? '' : String(v)));
}

/** A value for the legend's live readout. */
export function readout(v, unit = '') {
  if (v === null || v === undefined || Number.isNaN(v)) return '—';
  return `${num(v, 4)}${unit ? ' ' + unit : ''}`;
}

/** A y range fitted to the data shown: a little margin, not whole decades. */
export function fitRange(log) {
  return (u, min, max) => {
    if (min === null || max === null || !Number.isFinite(min) || !Number.isFinite(max)) return log ? [0.1, 10] : [0, 1];
    if (log) {
      if (!(min > 0)) min = max > 0 ? max / 1e3 : 1e-6;
      if (!(max > 0)) max = min * 10;
      const f = Math.max(1.08, Math.pow(max / min, 0.06));
      return min === max ? [min / 2, max * 2] : [min / f, max * f];
    }
    const pad = (max - min) * 0.06 || Math.abs(max) * 0.05 || 1;
    return [min - pad, max + pad];
  };
}

/** Log-axis ticks: 1, 2, 5 per decade (every mantissa over a narrow range, nice steps within one). */
function logSplits(u, axisIdx, min, max) {
  const out = [];
  for (let e = Math.floor(Math.log10(min)) - 1; e <= Math.ceil(Math.log10(max)); e++) {
    for (let m = 1; m < 10; m++) { const v = m * Math.pow(10, e); if (v >= min && v <= max) out.push(Number(v.toPrecision(3))); }
  }
  const decades = Math.log10(max / min);
  if (decades > 3) return out.filter((v) => Math.abs(Math.log10(v) - Math.round(Math.log10(v))) < 1e-9);
  if (decades > 1.2) return out.filter((v) => [1, 2, 5].includes(Number((v / Math.pow(10, Math.floor(Math.log10(v) + 1e-9))).toPrecision(2))));
  if (out.length >= 3) return out;
  // Within a decade: nice linear steps.
  const step = Math.pow(10, Math.floor(Math.log10((max - min) / 4)));
  const lin = [];
  for (let v = Math.ceil(min / step) * step; v <= max; v += step) lin.push(Number(v.toPrecision(6)));
  return lin.length > 8 ? lin.filter((_, i) => i % 2 === 0) : lin;
}

/**
 * A uPlot chart in `box`, resized with it. `markers`: [{x, label, color}] drawn as vertical lines.
 * `group`: charts whose x zoom follows this one's (and the other way round); `yrange`: a fixed
 * [min, max] (default: fitted to the data shown); `y2`: a second y axis on the right, `{label, log}`
 * for the series with `scale: 'y2'`; `draw`: extra drawing after the series.
 */
export function lineChart(box, { series, data, xtime = false, xlog = false, ylog = false, height = 220, markers = [], xlabel = '', ylabel = '', bands, sync, onSelect, onReset, group, yrange, y2, draw, ytickFmt, legend = true, rightPad = false, ysplits, xunit }) {
  const width = Math.max(280, Math.floor(box.clientWidth || 400) - 8);
  const drawMarkers = (u) => {
    const { ctx, bbox } = u;
    ctx.save();
    ctx.beginPath();
    ctx.rect(bbox.left, bbox.top, bbox.width, bbox.height);
    ctx.clip();
    for (const m of markers) {
      const x = u.valToPos(m.x, 'x', true);
      if (!Number.isFinite(x) || x < bbox.left || x > bbox.left + bbox.width) continue;
      ctx.strokeStyle = m.color || '#d00000';
      ctx.lineWidth = 2 * devicePixelRatio;
      ctx.setLineDash([6 * devicePixelRatio, 4 * devicePixelRatio]);
      ctx.beginPath();
      ctx.moveTo(x, bbox.top);
      ctx.lineTo(x, bbox.top + bbox.height);
      ctx.stroke();
      ctx.setLineDash([]);
      if (m.label) {
        ctx.fillStyle = m.color || '#d00000';
        ctx.font = `${12 * devicePixelRatio}px system-ui, sans-serif`;
        // Near the right edge the label goes to the line's left, so it is never clipped.
        const w = ctx.measureText(m.label).width;
        const left = x + 4 * devicePixelRatio + w > bbox.left + bbox.width;
        ctx.fillText(m.label, left ? x - 4 * devicePixelRatio - w : x + 4 * devicePixelRatio, bbox.top + 14 * devicePixelRatio);
      }
    }
    ctx.restore();
  };
  const yScale = (log, fixed) => ({ distr: log ? 3 : 1, log: 10, ...(fixed ? { range: fixed, auto: false } : { range: fitRange(log) }) });
  const scales = { x: { time: xtime, distr: xlog ? 3 : 1, log: 10 }, y: yScale(ylog, yrange) };
  const fmtY = ytickFmt || ((u, vals) => ticks(vals));
  const axes = [{ label: xlabel, size: xtime ? 50 : 40, values: xtime ? undefined : (u, vals) => ticks(vals), splits: xlog ? logSplits : undefined },
    { label: ylabel, size: 70, space: 22, values: fmtY, splits: ysplits || (ylog && !yrange ? logSplits : undefined) }];
  if (y2) {
    scales.y2 = yScale(y2.log, y2.range);
    axes.push({ scale: 'y2', side: 1, label: y2.label, size: 64, values: (u, vals) => ticks(vals), grid: { show: false }, splits: y2.log && !y2.range ? logSplits : undefined });
  } else if (rightPad) {
    // A blank right axis as wide as a y2 axis: panels stacked under a two-axis chart line up.
    axes.push({ side: 1, size: 64, values: (u, vals) => vals.map(() => ''), grid: { show: false }, ticks: { show: false }, label: '' });
  }
  let syncing = false;
  const opts = {
    width, height, scales, axes,
    series: [{ label: xunit ?? xlabel, value: (u, v) => readout(v, xunit ?? xlabel) }, ...series],
    bands,
    cursor: { sync: sync ? { key: sync } : undefined, drag: { x: true, y: false, setScale: !onSelect } },
    legend: { live: true, show: legend },
    hooks: {
      draw: [...(draw ? [draw] : []), drawMarkers],
      setScale: group ? [(u, key) => {
        if (key !== 'x' || syncing || group.busy) return;
        const { min, max } = u.scales.x;
        if (min === null || max === null) return;
        group.busy = true;
        try { for (const o of group.charts) if (o !== u) o.setScale('x', { min, max }); } finally { group.busy = false; }
      }] : [],
      setSelect: onSelect ? [(u) => {
        if (u.select.width < 3) return;
        const a = u.posToVal(u.select.left, 'x'), b = u.posToVal(u.select.left + u.select.width, 'x');
        u.setSelect({ width: 0, height: 0 }, false);
        onSelect(a, b);
      }] : [],
    },
  };
  const u = new uPlot(opts, data, box);
  if (group) group.charts.push(u);
  if (onReset) u.over.addEventListener('dblclick', onReset);
  const ro = new ResizeObserver(() => {
    const w = Math.max(280, Math.floor(box.clientWidth) - 8);
    if (Math.abs(w - u.width) > 4) u.setSize({ width: w, height });
  });
  ro.observe(box);
  u.hexbenchStop = () => { ro.disconnect(); if (group) group.charts = group.charts.filter((o) => o !== u); };
  return u;
}

/**
 * Draws min/max envelopes as filled bands: for each `[maxIdx, minIdx, color]`, the polygon along
 * the maxima and back along the minima, filled and outlined (so a flat signal is still a line).
 */
export function bandDrawer(pairs) {
  return (u) => {
    const { ctx, bbox } = u;
    const xs = u.data[0];
    if (!xs || !xs.length) return;
    const i0 = Math.max(0, (u.valToIdx ? u.valToIdx(u.scales.x.min) : 0) - 1), i1 = Math.min(xs.length - 1, (u.valToIdx ? u.valToIdx(u.scales.x.max) : xs.length - 1) + 1);
    ctx.save();
    ctx.beginPath();
    ctx.rect(bbox.left, bbox.top, bbox.width, bbox.height);
    ctx.clip();
    for (const [hi, lo, color] of pairs) {
      if (!u.series[hi].show) continue;
      const top = u.data[hi], bot = u.data[lo];
      ctx.beginPath();
      let started = false;
      for (let i = i0; i <= i1; i++) {
        if (top[i] === null || top[i] === undefined) continue;
        const x = u.valToPos(xs[i], 'x', true), y = u.valToPos(top[i], 'y', true);
        if (!started) { ctx.moveTo(x, y); started = true; } else ctx.lineTo(x, y);
      }
      for (let i = i1; i >= i0; i--) {
        if (bot[i] === null || bot[i] === undefined) continue;
        ctx.lineTo(u.valToPos(xs[i], 'x', true), u.valToPos(bot[i], 'y', true));
      }
      ctx.closePath();
      ctx.fillStyle = color + '66';
      ctx.fill();
      ctx.strokeStyle = color;
      ctx.lineWidth = devicePixelRatio;
      ctx.stroke();
    }
    ctx.restore();
  };
}

/** A perceptual colour map (viridis-like), `t` in 0..1. */
function colormap(t) {
  const stops = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
  const x = Math.min(0.9999, Math.max(0, t)) * (stops.length - 1);
  const i = Math.floor(x), f = x - i;
  return stops[i].map((c, k) => Math.round(c + f * (stops[i + 1][k] - c)));
}

/**
 * Draws a spectrogram (frames x bins, dB of amplitude) with axes and findings as lines. `scale`:
 * `contrast` (default: 2nd to 99.8th percentile of the dB values, so the part's weaker response
 * shows beside the sweep), `full` (the top 80 dB) or `relative` (each frequency in dB above its
 * median over time: what changes during the run stands out).
 */
export function heatmap(canvas, sg, findings, scale = 'contrast') {
  const dpr = devicePixelRatio || 1;
  const cssW = canvas.clientWidth || 600, cssH = canvas.clientHeight || 280;
  canvas.width = Math.round(cssW * dpr);
  canvas.height = Math.round(cssH * dpr);
  const ctx = canvas.getContext('2d');
  ctx.scale(dpr, dpr);
  ctx.fillStyle = '#fff';
  ctx.fillRect(0, 0, cssW, cssH);
  const L = 52, R = 86, T = 8, B = 34;
  const w = cssW - L - R, hgt = cssH - T - B;
  const frames = sg.magnitude.length, bins = sg.freq_hz.length;
  if (!frames || !bins || w < 10 || hgt < 10) return;
  let lo = Infinity, hi = -Infinity;
  let db = sg.magnitude.map((row) => row.map((v) => 20 * Math.log10(Math.max(v, 1e-12))));
  // `ridge`: each frame relative to the sweep ridge's trend (the frame's peak level, running
  // median over about 8 % of the frames). A loose part bends the platform's response where the
  // sweep crosses its frequency: the ridge dips (or rises) there by a few dB against its trend,
  // a step of 1-3 dB that the 40-80 dB of a plain scale hides.
  let ridge = null;
  if (scale === 'ridge') {
    const peak = db.map((row) => row.reduce((m, v, b) => (v > row[m] ? b : m), 0));
    // The ridge's level: the power of the peak bin and its two neighbours (a Hann window
    // spreads a tone over them), so the level does not scallop as the sweep moves between bins.
    const level = sg.magnitude.map((row, f) => {
      let p = 0;
      for (let b = Math.max(0, peak[f] - 1); b <= Math.min(bins - 1, peak[f] + 1); b++) p += row[b] * row[b];
      return 10 * Math.log10(Math.max(p, 1e-24));
    });
    const W = Math.max(3, Math.round(frames * 0.04));
    const trend = level.map((_, f) => { const w = level.slice(Math.max(0, f - W), f + W + 1).sort((x, y) => x - y); return w[Math.floor(w.length / 2)]; });
    db = db.map((row, f) => row.map((d) => d - trend[f]));
    ridge = level.map((v, f) => ({ t_s: sg.times_s[f], freq_hz: sg.freq_hz[peak[f]], dev_db: v - trend[f] }));
  }
  canvas.hexbenchRidge = ridge;
  if (scale === 'relative') {
    const med = [];
    for (let b = 0; b < bins; b++) { const col = db.map((row) => row[b]).sort((x, y) => x - y); med.push(col[Math.floor(col.length / 2)]); }
    db = db.map((row) => row.map((d, b) => d - med[b]));
  }
  const sorted = db.flat().sort((x, y) => x - y);
  const q = (p) => sorted[Math.min(sorted.length - 1, Math.max(0, Math.round(p * (sorted.length - 1))))];
  hi = scale === 'full' ? sorted[sorted.length - 1] : q(0.998);
  lo = scale === 'full' ? hi - 80 : scale === 'relative' ? Math.max(0, q(0.5)) : q(0.02);
  if (scale === 'ridge') { lo = -4; hi = 1; }
  if (!(hi > lo)) hi = lo + 1;
  const img = ctx.createImageData(frames, bins);
  for (let f = 0; f < frames; f++) {
    for (let b = 0; b < bins; b++) {
      const [r, g, bl] = colormap((db[f][b] - lo) / (hi - lo || 1));
      const o = ((bins - 1 - b) * frames + f) * 4;
      img.data[o] = r; img.data[o + 1] = g; img.data[o + 2] = bl; img.data[o + 3] = 255;
    }
  }
  const off = document.createElement('canvas');
  off.width = frames; off.height = bins;
  off.getContext('2d').putImageData(img, 0, 0);
  ctx.imageSmoothingEnabled = false;
  ctx.drawImage(off, L, T, w, hgt);
  const t0 = sg.times_s[0], t1 = sg.times_s[frames - 1] || t0 + 1, fmax = sg.freq_hz[bins - 1] || 1;
  ctx.fillStyle = '#1b1f24';
  ctx.strokeStyle = '#1b1f24';
  ctx.font = '12px system-ui, sans-serif';
  ctx.textAlign = 'center';
  for (let k = 0; k <= 6; k++) {
    const t = t0 + (k / 6) * (t1 - t0), x = L + (k / 6) * w;
    ctx.fillText(t.toFixed(0), x, T + hgt + 14);
  }
  ctx.fillText('time (s)', L + w / 2, T + hgt + 29);
  ctx.textAlign = 'right';
  for (let k = 0; k <= 5; k++) {
    const f = (k / 5) * fmax, y = T + hgt - (k / 5) * hgt;
    ctx.fillText(f.toFixed(0), L - 6, y + 4);
  }
  ctx.save(); ctx.translate(14, T + hgt / 2); ctx.rotate(-Math.PI / 2); ctx.textAlign = 'center'; ctx.fillText('frequency (Hz)', 0, 0); ctx.restore();
  for (const fd of findings) {
    const y = T + hgt - (fd.frequency_hz / fmax) * hgt;
    if (y < T || y > T + hgt) continue;
    ctx.strokeStyle = '#ff3030'; ctx.setLineDash([5, 4]); ctx.lineWidth = 1.5;
    ctx.beginPath(); ctx.moveTo(L, y); ctx.lineTo(L + w, y); ctx.stroke(); ctx.setLineDash([]);
    ctx.fillStyle = '#ff3030'; ctx.textAlign = 'left'; ctx.fillText(`${fd.frequency_hz.toFixed(2)} Hz`, L + 4, y - 4);
  }
  // Colour bar.
  const cbx = L + w + 12;
  for (let i = 0; i < hgt; i++) { const [r, g, b] = colormap(1 - i / hgt); ctx.fillStyle = `rgb(${r},${g},${b})`; ctx.fillRect(cbx, T + i, 12, 1); }
  ctx.fillStyle = '#1b1f24'; ctx.textAlign = 'left';
  const unit = scale === 'relative' ? 'dB above median' : scale === 'ridge' ? 'dB re ridge trend' : 'dB';
  ctx.fillText(`${hi.toFixed(0)}`, cbx + 15, T + 10);
  ctx.fillText(`${lo.toFixed(0)}`, cbx + 15, T + hgt);
  ctx.save(); ctx.translate(cbx + 40, T + hgt / 2); ctx.rotate(-Math.PI / 2); ctx.textAlign = 'center'; ctx.fillText(unit, 0, 0); ctx.restore();
}

/** The platform seen from above: its outline, the six leg joints and each finding's location. */
export function topView(platformRadiusM, jointAzimuthsDeg, findings) {
  const NS = 'http://www.w3.org/2000/svg';
  const s = (tag, attrs, text) => { const e = document.createElementNS(NS, tag); for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v); if (text !== undefined) e.textContent = text; return e; };
  const R = 120, c = 160, scale = R / platformRadiusM;
  const svg = s('svg', { viewBox: '-20 -10 360 340', class: 'topview', role: 'img', 'aria-label': `Top view of the platform with ${findings.length} finding(s)` });
  svg.append(s('title', {}, 'Top view of the platform (x to the right, y up) with the estimated location of each finding'));
  svg.append(s('circle', { cx: c, cy: c, r: R, fill: '#f5f7fa', stroke: '#5b6470', 'stroke-width': 2 }));
  svg.append(s('line', { x1: c - R - 10, y1: c, x2: c + R + 10, y2: c, stroke: '#d6dae0' }), s('line', { x1: c, y1: c - R - 10, x2: c, y2: c + R + 10, stroke: '#d6dae0' }));
  svg.append(s('text', { x: c + R + 12, y: c + 4, 'font-size': 11, fill: '#5b6470' }, 'x'), s('text', { x: c + 4, y: c - R - 12, 'font-size': 11, fill: '#5b6470' }, 'y'));
  const legs = new Set(findings.flatMap((f) => f.legs || []));
  jointAzimuthsDeg.forEach((az, i) => {
    const a = (az * Math.PI) / 180, x = c + R * Math.cos(a), y = c - R * Math.sin(a);
    svg.append(s('circle', { cx: x, cy: y, r: 9, fill: legs.has(i + 1) ? '#ffd166' : '#fff', stroke: '#14213d', 'stroke-width': 1.5 }));
    svg.append(s('text', { x, y: y + 4, 'font-size': 10, 'text-anchor': 'middle', fill: '#14213d' }, String(i + 1)));
  });
  findings.forEach((f, k) => {
    if (f.region === 'unknown') return; // not placed: no mark
    const a = ((f.azimuth_deg || 0) * Math.PI) / 180;
    const r = f.region === 'centre' && !f.offset_m ? 0 : Math.min(f.offset_m ?? platformRadiusM * 0.6, platformRadiusM * 1.05) * scale;
    const x = c + r * Math.cos(a), y = c - r * Math.sin(a);
    svg.append(s('circle', { cx: x, cy: y, r: 8, fill: COLORS[(k + 1) % COLORS.length], 'fill-opacity': 0.85, stroke: '#000', class: 'finding-dot' }));
    // The label goes towards the centre, so it stays inside the picture.
    const right = x <= c;
    const label = s('text', { x: right ? x + 12 : x - 12, y: y + 5, 'font-size': 15, 'font-weight': 600, fill: '#000', 'text-anchor': right ? 'start' : 'end',
      stroke: '#fff', 'stroke-width': 3, 'paint-order': 'stroke', class: 'finding-label' }, `${k + 1}: ${f.frequency_hz.toFixed(1)} Hz`);
    svg.append(label);
  });
  return svg;
}

/** The top view's legend: what its markers mean. */
export function topViewLegend(findings) {
  const dot = (fill, stroke = '#14213d') => h('span.swatch', { style: `background:${fill};border-color:${stroke}` });
  return h('ul.legend', { id: 'topview-legend' },
    h('li', dot('#ffd166'), 'leg nearest a finding (its strongest legs)'),
    h('li', dot('#fff'), 'other leg (number: leg 1–6)'),
    findings.length ? h('li', dot(COLORS[1 % COLORS.length], '#000'), 'estimated location of a finding (number: the finding\'s row, with its frequency)') : null,
    h('li', 'Seen from above: x to the right, y up; the circle is the platform\'s joint circle.'));
}

export function chartBox(title, id) {
  return h('div.chart', { id }, title ? h('h3', title) : null);
}
