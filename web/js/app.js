// The dashboard: a hash router over the pages, the header (E-STOP, token) and the server-down banner.
import { api, onReachability, watchHealth, setToken, token } from './api.js';
import { h } from './dom.js';
import { jobsPage } from './jobs.js';
import { newJobPage } from './newjob.js';
import { runPage } from './run.js';
import { specimensPage, specimenPage } from './specimens.js';
import { regressionsPage, regressionPage } from './regression.js';
import { signaturesPage } from './signatures.js';
import { comparePage } from './compare.js';
import { studiesPage, studyPage } from './studies.js';

const routes = [
  [/^#\/jobs$/, 'jobs', (m, p) => jobsPage(p)],
  [/^#\/new(?:\?(.*))?$/, 'new', (m, p) => newJobPage(p, new URLSearchParams(m[1] || ''))],
  [/^#\/runs\/(\d+)$/, 'jobs', (m, p) => runPage(p, Number(m[1]))],
  [/^#\/specimens$/, 'specimens', (m, p) => specimensPage(p)],
  [/^#\/specimens\/(\d+)$/, 'specimens', (m, p) => specimenPage(p, Number(m[1]))],
  [/^#\/regressions$/, 'regressions', (m, p) => regressionsPage(p)],
  [/^#\/regressions\/(\d+)$/, 'regressions', (m, p) => regressionPage(p, Number(m[1]))],
  [/^#\/studies$/, 'studies', (m, p) => studiesPage(p)],
  [/^#\/studies\/(\d+)$/, 'studies', (m, p) => studyPage(p, Number(m[1]))],
  [/^#\/signatures$/, 'signatures', (m, p) => signaturesPage(p)],
  [/^#\/compare(?:\?(.*))?$/, 'compare', (m, p) => comparePage(p, new URLSearchParams(m[1] || ''))],
];

let cleanups = [];

async function route() {
  const hash = location.hash || '#/jobs';
  const main = document.getElementById('main');
  for (const f of cleanups) { try { f(); } catch { /* the page is gone anyway */ } }
  cleanups = [];
  main.replaceChildren();
  for (const [re, nav, page] of routes) {
    const m = hash.match(re);
    if (!m) continue;
    for (const a of document.querySelectorAll('[data-nav]')) {
      if (a.dataset.nav === nav) a.setAttribute('aria-current', 'page'); else a.removeAttribute('aria-current');
    }
    const mine = [];
    cleanups = mine;
    // Each page gets its own box: a page still loading when the route changes writes into a detached box.
    const root = h('div.page');
    main.append(root);
    await page(m, { root, onLeave: (f) => mine.push(f), current: () => cleanups === mine });
    return;
  }
  main.append(h('h1', 'Not found'), h('p', 'No such page. ', h('a', { href: '#/jobs' }, 'Go to the jobs.')));
}

function header() {
  const status = document.getElementById('estop-status');
  document.getElementById('estop').addEventListener('click', async () => {
    status.hidden = false;
    status.className = 'estop-status';
    status.textContent = 'Emergency stop: sending…';
    try {
      const r = await api('/api/estop', { method: 'POST', body: {} });
      const ids = (r && r.stopped_jobs) || [];
      status.className = 'estop-status ok';
      status.textContent = `Emergency stop sent: ${ids.length ? 'stopped job' + (ids.length > 1 ? 's ' : ' ') + ids.join(', ') : 'no job was running'}.`;
    } catch (e) {
      status.textContent = e.status === 404
        ? 'Emergency stop FAILED: this server has no /api/estop endpoint. Use the bench\'s hardware stop.'
        : `Emergency stop FAILED: ${e.message}. Use the bench's hardware stop.`;
    }
  });
  const tb = document.getElementById('token-btn');
  const label = () => { tb.textContent = token() ? 'Token ✓' : 'Token'; };
  label();
  tb.addEventListener('click', () => {
    const t = prompt('API token for writes (HEXBENCH_TOKEN); empty to clear:', token());
    if (t !== null) { setToken(t.trim()); label(); }
  });
  const banner = document.getElementById('down');
  onReachability((d) => { banner.hidden = !d; });
}

header();
watchHealth();
window.addEventListener('hashchange', route);
route();
