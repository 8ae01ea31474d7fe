// Live line charts on canvas 2D: axes, signal-phase bands, one line per run.

export const PHASE_COLORS = ['#28e66e', '#ffc420', '#ff2c24'];
const PHASE_FILL = ['rgba(40,230,110,0.10)', 'rgba(255,196,32,0.16)', 'rgba(255,44,36,0.10)'];

/** Sizes a canvas's backing store to its CSS box in device pixels; returns the ratio. */
export function fitCanvas(canvas) {
  const dpr = window.devicePixelRatio || 1;
  const w = Math.max(1, Math.round(canvas.clientWidth * dpr));
  const h = Math.max(1, Math.round(canvas.clientHeight * dpr));
  if (canvas.width !== w || canvas.height !== h) {
    canvas.width = w;
    canvas.height = h;
  }
  return dpr;
}

/** A 2D context on a fitted canvas, drawing in CSS pixels. */
function context(canvas) {
  const dpr = fitCanvas(canvas);
  const ctx = canvas.getContext('2d');
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  return { ctx, w: canvas.clientWidth, h: canvas.clientHeight };
}

/** A "nice" tick step for a range. */
function step(range, ticks) {
  const raw = range / ticks;
  const mag = 10 ** Math.floor(Math.log10(raw));
  const n = raw / mag;
  return (n < 1.5 ? 1 : n < 3 ? 2 : n < 7 ? 5 : 10) * mag;
}

/**
 * Draws one chart.
 * spec: { title, xMax, yMax, yMin?, xLabel, yLabel, series: [{ color, xs, ys, dash? }],
 *         bands?: [[t0, t1, phase]], phaseBarAt?: y, hLines?: [{ y, label }] }
 */
export function drawChart(canvas, spec) {
  const { ctx, w, h } = context(canvas);
  const pad = { l: 46, r: 10, t: 24, b: 32 };
  const pw = w - pad.l - pad.r;
  const ph = h - pad.t - pad.b;
  const yMin = spec.yMin ?? 0;
  const X = (x) => pad.l + (x / spec.xMax) * pw;
  const Y = (y) => pad.t + ph - ((y - yMin) / (spec.yMax - yMin)) * ph;
  ctx.clearRect(0, 0, w, h);
  ctx.font = '11px system-ui, sans-serif';

  // Signal phases: background bands, or a bar at a given height (the stop line).
  for (const [t0, t1, p] of spec.bands ?? []) {
    if (t0 >= spec.xMax) break;
    const x0 = X(t0);
    const x1 = X(Math.min(t1, spec.xMax));
    if (spec.phaseBarAt === undefined) {
      ctx.fillStyle = PHASE_FILL[p];
      ctx.fillRect(x0, pad.t, x1 - x0, ph);
    } else {
      ctx.fillStyle = PHASE_COLORS[p];
      ctx.fillRect(x0, Y(spec.phaseBarAt) - 2.5, x1 - x0, 5);
    }
  }

  // Grid and ticks.
  ctx.strokeStyle = '#263241';
  ctx.fillStyle = '#8a9bb0';
  ctx.lineWidth = 1;
  const xs = step(spec.xMax, 6);
  ctx.textAlign = 'center';
  for (let x = 0; x <= spec.xMax + 1e-9; x += xs) {
    ctx.beginPath(); ctx.moveTo(X(x), pad.t); ctx.lineTo(X(x), pad.t + ph); ctx.stroke();
    ctx.fillText(String(Math.round(x)), X(x), pad.t + ph + 14);
  }
  const ys = step(spec.yMax - yMin, 5);
  ctx.textAlign = 'right';
  for (let y = yMin; y <= spec.yMax + 1e-9; y += ys) {
    ctx.beginPath(); ctx.moveTo(pad.l, Y(y)); ctx.lineTo(pad.l + pw, Y(y)); ctx.stroke();
    ctx.fillText(String(Math.round(y * 10) / 10), pad.l - 5, Y(y) + 4);
  }
  ctx.textAlign = 'center';
  ctx.fillText(spec.xLabel, pad.l + pw / 2, h - 4);
  ctx.textAlign = 'left';
  ctx.fillStyle = '#dbe4ee';
  ctx.font = '600 12px system-ui, sans-serif';
  ctx.fillText(spec.title, pad.l, 15);
  ctx.font = '11px system-ui, sans-serif';
  ctx.fillStyle = '#8a9bb0';
  ctx.textAlign = 'right';
  ctx.fillText(spec.yLabel, w - pad.r, 15);

  for (const line of spec.hLines ?? []) {
    ctx.strokeStyle = '#8a9bb0';
    ctx.setLineDash([4, 4]);
    ctx.beginPath(); ctx.moveTo(pad.l, Y(line.y)); ctx.lineTo(pad.l + pw, Y(line.y)); ctx.stroke();
    ctx.setLineDash([]);
    ctx.textAlign = 'left';
    ctx.fillText(line.label, pad.l + 4, Y(line.y) - 4);
  }

  // The runs' lines, clipped to the plot.
  ctx.save();
  ctx.beginPath(); ctx.rect(pad.l, pad.t - 2, pw, ph + 4); ctx.clip();
  ctx.lineJoin = 'round';
  for (const s of spec.series) {
    if (s.xs.length < 2) continue;
    ctx.strokeStyle = s.color;
    ctx.lineWidth = s.width ?? 2;
    ctx.setLineDash(s.dash ?? []);
    ctx.beginPath();
    ctx.moveTo(X(s.xs[0]), Y(s.ys[0]));
    for (let i = 1; i < s.xs.length; i++) ctx.lineTo(X(s.xs[i]), Y(s.ys[i]));
    ctx.stroke();
  }
  ctx.restore();
}
