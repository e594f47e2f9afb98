// The network overview: every georeferenced site's lanes on one canvas (WGS84 outlines from
// GET /api/v1/sites, an equirectangular view fitted to them; no map tiles), a marker per site
// coloured by its open incidents, a click on a site selects it.

const PAD_PX = 24;
const MARK_R_PX = 7;
const HIT_PX = 18;

/** ``[[lat, lon], ...]`` lines -> canvas pixels: a fit of all sites' points, metres alike on
 * both axes (longitude scaled by the cosine of the mean latitude). */
export function project(outlines, width, height) {
  const pts = outlines.flat(2);
  if (!pts.length) return null;
  const lat0 = pts.reduce((a, p) => a + p[0], 0) / pts.length;
  const k = Math.cos((lat0 * Math.PI) / 180);
  const xs = pts.map((p) => p[1] * k);
  const ys = pts.map((p) => p[0]);
  const [x0, x1, y0, y1] = [Math.min(...xs), Math.max(...xs), Math.min(...ys), Math.max(...ys)];
  const span = Math.max(x1 - x0, y1 - y0, 1e-5);
  const scale = Math.min((width - 2 * PAD_PX) / Math.max(x1 - x0, span * 0.05),
    (height - 2 * PAD_PX) / Math.max(y1 - y0, span * 0.05));
  const cx = (x0 + x1) / 2;
  const cy = (y0 + y1) / 2;
  return ([lat, lon]) => [width / 2 + (lon * k - cx) * scale, height / 2 - (lat - cy) * scale];
}

export class NetworkMap {
  /** ``onPick(siteId)``: a site was clicked. */
  constructor(canvas, { onPick }) {
    this.canvas = canvas;
    this.marks = {}; // site -> [x, y] (CSS px)
    canvas.addEventListener("click", (e) => {
      const r = canvas.getBoundingClientRect();
      const x = e.clientX - r.left;
      const y = e.clientY - r.top;
      let best = null;
      for (const [id, [mx, my]] of Object.entries(this.marks)) {
        const d = Math.hypot(mx - x, my - y);
        if (d <= HIT_PX && (!best || d < best[1])) best = [id, d];
      }
      if (best) onPick(best[0]);
    });
  }

  /** Draw ``sites`` (id -> /api/v1/sites entry); ``open(id)``: its open incidents (count),
   * ``alarm(id)``: one of them is an alarm; ``selected``: the site shown below. Hidden when no
   * site is georeferenced. */
  draw(sites, open, alarm, selected) {
    const placed = Object.entries(sites).filter(([, s]) => s.outline && s.outline.length);
    const c = this.canvas;
    c.hidden = !placed.length;
    c.dataset.sites = placed.map(([id]) => id).sort().join(",");
    this.marks = {};
    if (!placed.length) return;
    const w = c.clientWidth;
    const h = c.clientHeight;
    const dpr = window.devicePixelRatio || 1;
    c.width = Math.round(w * dpr);
    c.height = Math.round(h * dpr);
    const g = c.getContext("2d");
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.clearRect(0, 0, w, h);
    const proj = project(placed.map(([, s]) => s.outline), w, h);
    const ink = getComputedStyle(c).color;
    g.font = "12px system-ui, sans-serif";
    for (const [id, s] of placed) {
      g.strokeStyle = ink;
      g.globalAlpha = id === selected ? 1 : 0.55;
      g.lineWidth = id === selected ? 2 : 1;
      let sx = 0;
      let sy = 0;
      let n = 0;
      for (const lane of s.outline) {
        g.beginPath();
        lane.forEach((p, i) => {
          const [x, y] = proj(p);
          sx += x; sy += y; n += 1;
          if (i) g.lineTo(x, y); else g.moveTo(x, y);
        });
        g.stroke();
      }
      const mx = sx / n;
      const my = sy / n;
      this.marks[id] = [mx, my];
      g.globalAlpha = 1;
      g.fillStyle = alarm(id) ? "#d32f2f" : open(id) ? "#f9a825" : "#2e7d32";
      g.beginPath();
      g.arc(mx, my, MARK_R_PX, 0, 2 * Math.PI);
      g.fill();
      g.fillStyle = ink;
      g.fillText(`${id}${open(id) ? ` (${open(id)})` : ""}`, mx + MARK_R_PX + 3, my + 4);
    }
    c.dataset.marks = JSON.stringify(this.marks);
  }
}
