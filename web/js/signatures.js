// The fault library: signatures (known faults an operator confirmed), with their frequency band and
// damping range; edit (PATCH) and delete. A finding is confirmed as a known fault from the run page.
import { api } from './api.js';
import { h, fmt, empty, errorBox, field, numberInput } from './dom.js';

export async function signaturesPage(page) {
  const root = page.root;
  root.append(h('h1', 'Fault library'),
    h('p.muted', 'Known faults: a finding confirmed on a run. A later finding inside a signature\'s frequency band and damping range, on its DOFs and region, is reported as that known fault. Confirm a finding from its run page.'));
  const box = h('div', { id: 'signatures-box' });
  const status = h('p', { id: 'signatures-status', role: 'status' });
  root.append(status, box);
  async function load() {
    let list;
    try { list = await api('/api/signatures'); } catch (e) { box.replaceChildren(errorBox(e, 'the signatures')); return; }
    const items = list.items || [];
    if (!items.length) { box.replaceChildren(empty('No known faults yet: confirm a finding on a run page ("Confirm as known fault").')); return; }
    box.replaceChildren(h('div.table-wrap', h('table', { id: 'signatures' },
      h('thead', h('tr', ['Name', 'Frequency (Hz)', 'Band (Hz)', 'Damping (%)', 'DOFs', 'Location', 'Specimen', 'Confirmed on', 'Updated', ''].map((c) => h('th', { scope: 'col' }, c)))),
      h('tbody', items.map((sg) => h('tr', { 'data-signature': sg.id },
        h('td.wrap', h('strong', sg.name), sg.description ? h('div.muted', sg.description) : null),
        h('td.num', fmt.num(sg.frequency_hz, 2)), h('td', `${fmt.num(sg.freq_band_hz[0], 2)}–${fmt.num(sg.freq_band_hz[1], 2)}`),
        h('td', `${fmt.num(sg.damping_range[0] * 100, 2)}–${fmt.num(sg.damping_range[1] * 100, 2)}`), h('td', (sg.dofs || []).join(', ') || '—'),
        h('td', sg.region === 'centre' ? 'centre' : `${sg.region} ${fmt.num(sg.azimuth_deg, 0)}°`),
        h('td', sg.specimen_id ? h('a', { href: `#/specimens/${sg.specimen_id}` }, `#${sg.specimen_id}`) : 'any'),
        h('td', sg.run_id ? h('a', { href: `#/runs/${sg.run_id}` }, `run #${sg.run_id}`) : '—'), h('td', fmt.time(sg.updated_at_ms)),
        h('td', h('button.small', { type: 'button', onclick: () => edit(sg) }, 'Edit'), ' ',
          h('button.small', { type: 'button', onclick: () => remove(sg) }, 'Delete'))))))));
  }
  async function remove(sg) {
    if (!confirm(`Delete the known fault "${sg.name}"? Runs already matched keep its name.`)) return;
    try { await api(`/api/signatures/${sg.id}`, { method: 'DELETE' }); status.textContent = `Deleted ${sg.name}.`; } catch (e) { status.textContent = `Could not delete: ${e.message}`; }
    load();
  }
  function edit(sg) {
    const inputs = {
      name: h('input', { type: 'text', value: sg.name, maxlength: 200 }),
      description: h('input', { type: 'text', value: sg.description || '' }),
      lo: numberInput(sg.freq_band_hz[0]), hi: numberInput(sg.freq_band_hz[1]),
      dlo: numberInput(sg.damping_range[0]), dhi: numberInput(sg.damping_range[1]),
    };
    const err = h('div.form-error', { role: 'alert' });
    const form = h('form', { id: 'edit-signature' },
      h('fieldset', h('legend', `Edit ${sg.name}`), h('div.fields',
        field('Name', 'name', inputs.name), field('Description', 'description', inputs.description),
        field('Band low (Hz)', 'freq_band_hz[0]', inputs.lo), field('Band high (Hz)', 'freq_band_hz[1]', inputs.hi),
        field('Damping low (ratio)', 'damping_range[0]', inputs.dlo), field('Damping high (ratio)', 'damping_range[1]', inputs.dhi)),
      err, h('div.toolbar', h('button.primary', { type: 'submit' }, 'Save'), h('button', { type: 'button', onclick: () => form.remove() }, 'Cancel'))));
    form.addEventListener('submit', async (ev) => {
      ev.preventDefault();
      for (const e of form.querySelectorAll('[data-error-for]')) e.textContent = '';
      const body = { name: inputs.name.value.trim(), description: inputs.description.value, freq_band_hz: [Number(inputs.lo.value), Number(inputs.hi.value)],
        damping_range: [Number(inputs.dlo.value), Number(inputs.dhi.value)] };
      try {
        await api(`/api/signatures/${sg.id}`, { method: 'PATCH', body });
        form.remove(); status.textContent = `Saved ${body.name}.`; load();
      } catch (e) {
        const slot = e.field && form.querySelector(`[data-error-for="${CSS.escape(e.field)}"]`);
        if (slot) slot.textContent = e.message; else err.textContent = e.message;
      }
    });
    box.before(form);
    inputs.name.focus();
  }
  await load();
}

/** A button that confirms finding `f` of run `runId` as a known fault (POST /api/signatures). */
export function confirmButton(runId, f, k, onDone) {
  return h('button.small.confirm', { type: 'button', title: 'Add this finding to the fault library as a known fault', onclick: async (ev) => {
    const name = prompt(`Name of the known fault (finding ${k + 1}, ${f.frequency_hz.toFixed(2)} Hz):`, `fault ${f.frequency_hz.toFixed(1)} Hz`);
    if (!name) return;
    ev.target.disabled = true;
    try {
      const body = { name, run_id: runId };
      if (f.id != null) body.finding_id = f.id; else body.finding_index = k;
      const sg = await api('/api/signatures', { method: 'POST', body });
      onDone(null, sg);
    } catch (e) { ev.target.disabled = false; onDone(e); }
  } }, 'Confirm as known fault');
}
