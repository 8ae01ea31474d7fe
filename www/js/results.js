// The results table at the end of a comparison, with each run's improvement vs IDM.

const $ = (id) => document.getElementById(id);

function pct(base, x) {
  if (!(base > 0) || !Number.isFinite(x)) return { text: '–', cls: '' };
  const p = ((base - x) / base) * 100;
  return { text: `${p >= 0 ? '+' : ''}${p.toFixed(1)}%`, cls: p > 0.05 ? 'better' : p < -0.05 ? 'worse' : '' };
}

export function hideResults() {
  $('results').hidden = true;
}

/** `what`: the scenario, seed and demand the rows come from (shown above the table). */
export function showResults(rows, runs, what) {
  $('results-what').textContent = what;
  const idm = rows.find((r) => r.policy === 'idm');
  const body = $('results-table').tBodies[0];
  body.innerHTML = '';
  rows.forEach((r, i) => {
    const tr = body.insertRow();
    tr.style.setProperty('--c', runs[i].color);
    const cells = [
      { html: `<span class="dot"></span>${r.label}` },
      { text: r.energyKj.toFixed(1) },
      idm && r !== idm ? pct(idm.energyKj, r.energyKj) : { text: '' },
      { text: r.energyRegenKj.toFixed(1) },
      idm && r !== idm ? pct(idm.energyRegenKj, r.energyRegenKj) : { text: '' },
      { text: r.travelTimeS.toFixed(2) },
      idm && r !== idm ? pct(idm.travelTimeS, r.travelTimeS) : { text: '' },
      { text: String(r.stops) },
      { text: r.stoppedS.toFixed(1) },
      { text: String(r.laneChanges) },
      { text: r.exitSpeedKph.toFixed(1) },
      { text: toLimit(r).toFixed(1) },
      idm && r !== idm ? pct(toLimit(idm), toLimit(r)) : { text: '' },
      { text: outcome(r) },
    ];
    for (const c of cells) {
      const td = tr.insertCell();
      if (c.html) td.innerHTML = c.html; else td.textContent = c.text;
      if (c.cls) td.className = c.cls;
    }
  });
  $('results').hidden = false;
}

/** The trip's energy plus its exit debt: what it costs to leave at the speed limit. */
function toLimit(r) {
  return r.energyKj + r.exitDebtKj;
}

function outcome(r) {
  const issues = [];
  if (r.collisions) issues.push(`${r.collisions} collision${r.collisions > 1 ? 's' : ''}`);
  if (r.redLightViolations) issues.push(`${r.redLightViolations} red-light entr${r.redLightViolations > 1 ? 'ies' : 'y'}`);
  const base = r.completed ? 'completed' : r.status;
  return issues.length ? `${base}, ${issues.join(', ')}` : base;
}
