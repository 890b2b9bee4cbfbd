// New job: bench, specimen, payload and loose parts, sweep, baseline, seed. The API's validation
// errors appear next to the field they name (`field` is the request's JSON path).
import { api, optional } from './api.js';
import { h, field, numberInput, errorBox } from './dom.js';

const DOFS = ['x', 'y', 'z', 'roll', 'pitch', 'yaw'];

/** A fresh spec: config 1's payload without loose parts, a 90 s z sweep. */
function defaultSpec(model) {
  return {
    version: 1, bench: { model },
    payload: { mass_kg: 20, cog_m: [0, 0, 0.03], inertia_kg_m2: [0.15, 0.15, 0.3], loose_parts: [] },
    excitation: { type: 'sweep', dofs: { z: 1 }, law: 'linear', start_hz: 0, end_hz: 18, duration_s: 90, amplitude: { displacement: 0.001 }, fade_in_s: 2, fade_out_s: 2 },
    sample_rate_hz: 1000, noise: { scale: 1 }, seed: 0,
  };
}

function defaultPart(k) {
  return { name: `part ${k + 1}`, mass_kg: 0.5, position_m: [0, 0, 0.07], freq_hz: { x: 60, y: 60, z: 11, roll: 60, pitch: 60, yaw: 60 }, damping_ratio: 0.02, rigid: false };
}

export async function newJobPage(page, params) {
  const root = page.root;
  root.append(h('h1', 'New job'));
  let benches = [], specimens = [], catalog = null, recent = [];
  try {
    const [b, s, c, j] = await Promise.all([api('/api/benches'), api('/api/specimens'), optional('/api/catalog'), api('/api/jobs?limit=20&state=succeeded')]);
    benches = b || [];
    specimens = (s && s.items) || s || [];
    catalog = c && c.items;
    recent = (j.items || []).filter((x) => x.spec && x.spec.excitation && x.spec.excitation.type === 'sweep');
  } catch (e) {
    root.append(errorBox(e, 'the benches and specimens'));
    return;
  }

  // Where the form starts from: a previous job or a catalog case, else the defaults.
  let start = { spec: defaultSpec((benches[0] && benches[0].model) || 'pneumatic'), from: 'defaults' };
  try {
    if (params.get('from')) {
      const j = await api(`/api/jobs/${Number(params.get('from'))}`);
      start = { spec: j.spec, from: `job #${j.id}`, specimen_id: j.specimen_id, bench_id: j.bench_id, baseline: j.baseline_kind === 'run' ? { kind: 'run', run_id: j.baseline_run_id } : { kind: j.baseline_kind } };
    } else if (params.get('case') && catalog) {
      const c = catalog.find((x) => x.name === params.get('case'));
      if (c) start = { spec: c.job, from: `regression case ${c.name}`, name: c.name };
    }
  } catch (e) {
    root.append(errorBox(e, 'the job to start from'));
  }

  // "Start from": one click on a recent job or a regression case.
  const startFrom = h('details', { id: 'start-from' }, h('summary', 'Start from a previous job or a regression case'),
    h('div.toolbar', h('span.muted', 'Previous jobs:'),
      recent.length ? recent.slice(0, 8).map((j) => h('a.button.small', { href: `#/new?from=${j.id}` }, `#${j.id}`)) : h('span.muted', 'none yet')),
    catalog ? h('div.toolbar', h('span.muted', 'Regression cases:'),
      catalog.map((c) => h('a.button.small', { href: `#/new?case=${encodeURIComponent(c.name)}`, title: c.why || '' }, c.name))) : null);
  root.append(h('p.muted', `Starting from ${start.from}.`), startFrom);

  const form = buildForm(benches, specimens, start);
  root.append(form.el);
}

function buildForm(benches, specimens, start) {
  const spec = structuredClone(start.spec);
  const ex = spec.excitation || {};
  const pay = spec.payload || {};
  const formError = h('div.form-error', { id: 'form-error', role: 'alert' });

  const benchSel = h('select', {}, benches.map((b) => h('option', { value: b.id, 'data-model': b.model, 'data-kind': b.kind }, `${b.name} (${b.model}, ${b.kind})`)));
  if (start.bench_id) benchSel.value = String(start.bench_id);
  else { const m = benches.find((b) => b.model === (spec.bench && spec.bench.model)); if (m) benchSel.value = String(m.id); }
  const specSel = h('select', {}, h('option', { value: '' }, '(none)'), specimens.map((s) => h('option', { value: s.id }, `${s.name} (${s.mass_kg} kg)`)));
  if (start.specimen_id) specSel.value = String(start.specimen_id);

  const num = (name, label, v, hint) => field(label, name, numberInput(v), hint);
  const vec = (name, label, v, unit) => [0, 1, 2].map((i) => num(`${name}[${i}]`, `${label} ${'xyz'[i]} (${unit})`, v ? v[i] : 0));

  // Loose parts (simulated benches only).
  const parts = h('div', { id: 'loose-parts' });
  let partData = (pay.loose_parts || []).map((p) => structuredClone(p));
  function renderParts() {
    parts.replaceChildren(...partData.map((p, k) => {
      const base = `job.payload.loose_parts[${k}]`;
      return h('fieldset.part', { 'data-part': k }, h('legend', `Loose part ${k + 1}`),
        h('div.fields',
          field('Name', `${base}.name`, h('input', { type: 'text', value: p.name || '' })),
          num(`${base}.mass_kg`, 'Mass (kg)', p.mass_kg),
          vec(`${base}.position_m`, 'Position', p.position_m, 'm'),
          DOFS.map((d) => num(`${base}.freq_hz.${d}`, `Natural freq. ${d} (Hz)`, p.freq_hz && p.freq_hz[d])),
          num(`${base}.damping_ratio`, 'Damping ratio', p.damping_ratio, 'e.g. 0.02'),
          num(`${base}.onset_s`, 'Onset (s, optional)', p.onset_s),
          h('div.field.check', h('input', { type: 'checkbox', id: `f-part-${k}-rigid`, name: `${base}.rigid`, 'data-field': `${base}.rigid`, checked: p.rigid || null }),
            h('label', { for: `f-part-${k}-rigid` }, 'Rigid (fixed, no rattle)'))),
        h('button.small', { type: 'button', onclick: () => { collectParts(); partData.splice(k, 1); renderParts(); } }, `Remove loose part ${k + 1}`));
    }));
  }
  function collectParts() { partData = partData.map((p, k) => readPart(p, k)); }
  function readPart(p, k) {
    const base = `job.payload.loose_parts[${k}]`;
    const out = structuredClone(p);
    out.name = val(`${base}.name`, 'text') || undefined;
    out.mass_kg = val(`${base}.mass_kg`);
    out.position_m = [0, 1, 2].map((i) => val(`${base}.position_m[${i}]`));
    out.freq_hz = Object.fromEntries(DOFS.map((d) => [d, val(`${base}.freq_hz.${d}`)]));
    out.damping_ratio = val(`${base}.damping_ratio`);
    const onset = val(`${base}.onset_s`);
    if (onset === null) delete out.onset_s; else out.onset_s = onset;
    out.rigid = form.querySelector(`[name="${base}.rigid"]`).checked;
    return out;
  }
  const addPart = h('button', { type: 'button', id: 'add-part', onclick: () => { collectParts(); partData.push(defaultPart(partData.length)); renderParts(); } }, 'Add loose part');

  const law = h('select', {}, h('option', { value: 'linear' }, 'linear'), h('option', { value: 'logarithmic' }, 'logarithmic'));
  law.value = ex.law || 'linear';
  const ampKind = h('select', {}, h('option', { value: 'displacement' }, 'displacement (m or rad)'), h('option', { value: 'acceleration' }, 'acceleration (m/s² or rad/s²)'));
  const amp = ex.amplitude || { displacement: 0.001 };
  ampKind.value = amp.acceleration !== undefined ? 'acceleration' : 'displacement';

  const baseline = start.baseline || { kind: 'rigid_twin' };
  const baseSel = h('select', {}, h('option', { value: 'rigid_twin' }, 'rigid twin (simulated)'), h('option', { value: 'run' }, 'a stored run'),
    h('option', { value: 'specimen_baseline' }, 'the specimen\'s baselines'));
  baseSel.value = baseline.kind;

  const submit = h('button.primary', { type: 'submit', id: 'submit-job' }, 'Submit job');
  const form = h('form', { id: 'new-job', novalidate: true, 'aria-describedby': 'form-error' },
    h('fieldset', h('legend', 'Bench and specimen'), h('div.fields',
      field('Job name (optional)', 'name', h('input', { type: 'text', maxlength: 100, value: start.name || '', placeholder: 'e.g. seed 001 config 1' }), 'shown in the job list'),
      field('Operator (optional)', 'operator', h('input', { type: 'text', maxlength: 100, value: start.operator || '', placeholder: 'who runs the test' }), 'printed on the report'),
      field('Notes (optional)', 'notes', h('textarea', { rows: 2, maxlength: 4000, placeholder: 'e.g. after re-torquing the bracket' }, start.notes || ''), 'kept with the job; searchable'),
      field('Bench', 'bench_id', benchSel), field('Specimen', 'specimen_id', specSel),
      num('priority', 'Priority (-100..100)', start.priority ?? 0))),
    h('fieldset', h('legend', 'Payload (the specimen on the platform)'), h('div.fields',
      num('job.payload.mass_kg', 'Mass (kg)', pay.mass_kg),
      vec('job.payload.cog_m', 'Centre of gravity', pay.cog_m, 'm'),
      vec('job.payload.inertia_kg_m2', 'Inertia', pay.inertia_kg_m2, 'kg m²'))),
    h('fieldset', { id: 'parts-fs' }, h('legend', 'Loose parts (simulated benches)'), parts, addPart),
    h('fieldset', h('legend', 'Sweep'), h('div.fields',
      DOFS.map((d) => num(`job.excitation.dofs.${d}`, `DOF ${d} weight`, (ex.dofs || {})[d] ?? 0)),
      field('Law', 'job.excitation.law', law),
      num('job.excitation.start_hz', 'Start (Hz)', ex.start_hz), num('job.excitation.end_hz', 'End (Hz)', ex.end_hz),
      num('job.excitation.duration_s', 'Duration (s)', ex.duration_s),
      field('Amplitude kind', 'amplitude_kind', ampKind),
      num('job.excitation.amplitude.value', 'Amplitude', amp.displacement ?? amp.acceleration),
      num('job.excitation.amplitude.max_displacement', 'Max displacement (acceleration only)', amp.max_displacement),
      num('job.excitation.fade_in_s', 'Fade in (s)', ex.fade_in_s ?? 1), num('job.excitation.fade_out_s', 'Fade out (s)', ex.fade_out_s ?? 1),
      num('job.sample_rate_hz', 'Sample rate (Hz)', spec.sample_rate_hz ?? 1000),
      num('job.noise.scale', 'Noise scale', (spec.noise || {}).scale ?? 1))),
    h('fieldset', h('legend', 'Baseline and seed'), h('div.fields',
      field('Baseline', 'baseline.kind', baseSel),
      num('baseline.run_id', 'Baseline run id (for a stored run)', baseline.run_id),
      num('job.seed', 'Seed', spec.seed ?? 0, 'every random number of the run'))),
    formError, h('div.toolbar', submit, h('a.button', { href: '#/jobs' }, 'Cancel')));

  function val(name, type) {
    const el = form.querySelector(`[name="${CSS.escape(name)}"]`);
    if (!el) return null;
    if (type === 'text') return el.value.trim();
    if (el.value.trim() === '') return null;
    const v = Number(el.value);
    return Number.isFinite(v) ? v : el.value;
  }

  function toggleParts() {
    const kind = benchSel.selectedOptions[0] && benchSel.selectedOptions[0].dataset.kind;
    form.querySelector('#parts-fs').hidden = kind && kind !== 'simulated';
  }
  benchSel.addEventListener('change', toggleParts);

  function body() {
    collectParts();
    const job = structuredClone(spec);
    const opt = benchSel.selectedOptions[0];
    job.bench = { ...(job.bench || {}), model: opt ? opt.dataset.model : 'pneumatic' };
    job.payload = { ...(job.payload || {}), mass_kg: val('job.payload.mass_kg'),
      cog_m: [0, 1, 2].map((i) => val(`job.payload.cog_m[${i}]`)), inertia_kg_m2: [0, 1, 2].map((i) => val(`job.payload.inertia_kg_m2[${i}]`)) };
    if (!form.querySelector('#parts-fs').hidden) job.payload.loose_parts = partData; else delete job.payload.loose_parts;
    const e = { ...(job.excitation && job.excitation.type === 'sweep' ? job.excitation : {}), type: 'sweep' };
    e.dofs = Object.fromEntries(DOFS.map((d) => [d, val(`job.excitation.dofs.${d}`) ?? 0]).filter(([, v]) => v !== 0));
    e.law = law.value;
    e.start_hz = val('job.excitation.start_hz'); e.end_hz = val('job.excitation.end_hz');
    e.duration_s = val('job.excitation.duration_s');
    delete e.rate_hz_per_s; delete e.rate_oct_per_min;
    const a = val('job.excitation.amplitude.value');
    e.amplitude = ampKind.value === 'displacement' ? { displacement: a } : { acceleration: a, max_displacement: val('job.excitation.amplitude.max_displacement') };
    e.fade_in_s = val('job.excitation.fade_in_s'); e.fade_out_s = val('job.excitation.fade_out_s');
    job.excitation = e;
    job.sample_rate_hz = val('job.sample_rate_hz');
    job.noise = { ...(job.noise || {}), scale: val('job.noise.scale') };
    job.seed = val('job.seed');
    const out = { job, bench_id: Number(benchSel.value) || undefined, priority: val('priority') ?? 0 };
    const name = val('name', 'text');
    if (name) out.name = name;
    const operator = val('operator', 'text');
    if (operator) out.operator = operator;
    const notes = val('notes', 'text');
    if (notes) out.notes = notes;
    if (specSel.value) out.specimen_id = Number(specSel.value);
    out.baseline = baseSel.value === 'run' ? { kind: 'run', run_id: val('baseline.run_id') } : { kind: baseSel.value };
    return out;
  }

  function clearErrors() {
    formError.replaceChildren();
    for (const e of form.querySelectorAll('[data-error-for]')) e.textContent = '';
    for (const e of form.querySelectorAll('[aria-invalid]')) e.removeAttribute('aria-invalid');
  }

  /** Puts the API's message next to the field it names (or the nearest enclosing one). */
  function showError(e) {
    let name = e.field || '';
    if (name === 'job.excitation.amplitude.displacement' || name === 'job.excitation.amplitude.acceleration') name = 'job.excitation.amplitude.value';
    if (name === 'job.excitation.amplitude') name = 'job.excitation.amplitude.value';
    let target = null;
    for (let n = name; n;) {
      target = form.querySelector(`[data-error-for="${CSS.escape(n)}"]`);
      const shorter = n.replace(/(\.[^.[\]]+|\[\d+\])$/, '');
      if (target || shorter === n) break;
      n = shorter;
    }
    const msg = `${e.message}${e.field ? ` (${e.field})` : ''}`;
    if (target) {
      target.textContent = e.message;
      const input = form.querySelector(`[data-field="${CSS.escape(target.dataset.errorFor)}"]`);
      if (input) { input.setAttribute('aria-invalid', 'true'); input.focus(); }
      formError.replaceChildren(h('div.error-box', `The job was refused: ${msg}`));
    } else {
      formError.replaceChildren(h('div.error-box', `The job was refused: ${msg}`));
    }
  }

  form.addEventListener('submit', async (ev) => {
    ev.preventDefault();
    clearErrors();
    submit.disabled = true;
    try {
      const job = await api('/api/jobs', { method: 'POST', body: body() });
      location.hash = `#/jobs`;
      sessionStorage.setItem('hexbench.submitted', String(job.id));
    } catch (e) {
      showError(e);
    } finally {
      submit.disabled = false;
    }
  });

  renderParts();
  toggleParts();
  return { el: form };
}
