// Plot helpers over uPlot: line charts that fill their box, findings drawn as markers, a
// spectrogram heat map on a canvas and a top view of the platform in SVG.
import uPlot from '../vendor/uplot/uPlot.esm.js';
import { h } from './dom.js';

export const COLORS = ['#1f5fbf', '#d1495b', '#2a9d8f', '#e9a000', '#7b2cbf', '#5c677d', '#0096c7', '#bc4749', '#6a994e', '#ff7f51', '#9d4edd', '#386641'];

/** A tick label: plain for ordinary magnitudes, exponent form for very small or large ones. */
function tick(v) {
  if (v === null || v === undefined) return '';
  const a = Math.abs(v);
  if (a === 0) return '0';
  if (a < 1e-3 || a >= 1e5) return v.toExponential(0);
  return String(Number(v.toPrecision(3)));
}

/** A uPlot chart in `box`, resized with it. `markers`: [{x, label, color}] drawn as vertical lines. */
export function lineChart(box, { series, data, xtime = false, xlog = false, ylog = false, height = 220, markers = [], xlabel = '', ylabel = '', bands, sync, onSelect, onReset }) {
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
      ctx.fillStyle = m.color || '#d00000';
      ctx.font = `${12 * devicePixelRatio}px system-ui, sans-serif`;
      ctx.fillText(m.label, x + 4 * devicePixelRatio, bbox.top + 14 * devicePixelRatio);
    }
    ctx.restore();
  };
  const opts = {
    width, height,
    scales: { x: { time: xtime, distr: xlog ? 3 : 1 }, y: { distr: ylog ? 3 : 1 } },
    axes: [{ label: xlabel, size: xtime ? 50 : 40 }, { label: ylabel, size: 64, values: (u, vals) => vals.map(tick) }],
    series: [{ label: xlabel }, ...series],
    bands,
    cursor: { sync: sync ? { key: sync } : undefined, drag: { x: true, y: false, setScale: !onSelect } },
    legend: { live: true },
    hooks: {
      draw: [drawMarkers],
      setSelect: onSelect ? [(u) => {
        if (u.select.width < 3) return;
        const a = u.posToVal(u.select.left, 'x'), b = u.posToVal(u.select.left + u.select.width, 'x');
        u.setSelect({ width: 0, height: 0 }, false);
        onSelect(a, b);
      }] : [],
    },
  };
  const u = new uPlot(opts, data, box);
  if (onReset) u.over.addEventListener('dblclick', onReset);
  const ro = new ResizeObserver(() => {
    const w = Math.max(280, Math.floor(box.clientWidth) - 8);
    if (Math.abs(w - u.width) > 4) u.setSize({ width: w, height });
  });
  ro.observe(box);
  u.hexbenchStop = () => ro.disconnect();
  return u;
}

/** A perceptual colour map (viridis-like), `t` in 0..1. */
function colormap(t) {
  const stops = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
  const x = Math.min(0.9999, Math.max(0, t)) * (stops.length - 1);
  const i = Math.floor(x), f = x - i;
  return stops[i].map((c, k) => Math.round(c + f * (stops[i + 1][k] - c)));
}

/** Draws a spectrogram (frames x bins, dB of amplitude) with axes and findings as lines. */
export function heatmap(canvas, sg, findings) {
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
  const db = sg.magnitude.map((row) => row.map((v) => { const d = 20 * Math.log10(Math.max(v, 1e-12)); if (d > hi) hi = d; return d; }));
  lo = hi - 80;
  for (const row of db) for (const d of row) if (d > lo && d < lo) lo = d;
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
  ctx.fillText(`${hi.toFixed(0)} dB`, cbx + 15, T + 10);
  ctx.fillText(`${lo.toFixed(0)} dB`, cbx + 15, T + hgt);
}

/** The platform seen from above: its outline, the six leg joints and each finding's location. */
export function topView(platformRadiusM, jointAzimuthsDeg, findings) {
  const NS = 'http://www.w3.org/2000/svg';
  const s = (tag, attrs, text) => { const e = document.createElementNS(NS, tag); for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v); if (text !== undefined) e.textContent = text; return e; };
  const R = 120, c = 160, scale = R / platformRadiusM;
  const svg = s('svg', { viewBox: '0 0 320 320', class: 'topview', role: 'img', 'aria-label': `Top view of the platform with ${findings.length} finding(s)` });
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
    svg.append(s('circle', { cx: x, cy: y, r: 8, fill: COLORS[(k + 1) % COLORS.length], 'fill-opacity': 0.85, stroke: '#000' }));
    svg.append(s('text', { x: x + 11, y: y + 5, 'font-size': 16, 'font-weight': 600, fill: '#000' }, `${k + 1}: ${f.frequency_hz.toFixed(1)} Hz`));
  });
  return svg;
}

export function chartBox(title, id) {
  return h('div.chart', { id }, title ? h('h3', title) : null);
}
