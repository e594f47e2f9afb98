// A canvas map of one site in its metric frame: lanes from the GeoJSON lane map, vehicles as
// boxes coloured by speed, incidents as rings. Pan with the mouse, zoom with the wheel.
// Live frames are drawn interpolated between the last two (smooth motion at 5-10 updates/s).

import { DEFAULT_SPEED_MAX_KMH, eventColour, speedColour } from "./colours.js";

const KMH = 3.6;
const LANE_FILL = { driving: "#d5d9de", shoulder: "#b9bfc6", ramp: "#dde1e5" };
const MIN_BOX_PX = 3;
const FIT_PAD = 0.08;
const FIT_MIN_SPAN_M = 60;
const PERF_KEEP = 600;
const ENDED_RING_ALPHA = 0.3; // an ended incident's ring fades
const INCIDENT_RING_PX = 12;

export function parseLanes(geojson) {
  const lanes = [];
  for (const f of (geojson && geojson.features) || []) {
    const p = f.properties || {};
    const coords = (f.geometry && f.geometry.coordinates) || [];
    if (coords.length >= 2) {
      lanes.push({ id: String(p.lane_id), width: Number(p.width) || 3.5,
        kind: p.kind || "driving", limit: p.speed_limit ?? null, coords });
    }
  }
  return lanes;
}

function bounds(points) {
  let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
  for (const [x, y] of points) {
    x0 = Math.min(x0, x); y0 = Math.min(y0, y); x1 = Math.max(x1, x); y1 = Math.max(y1, y);
  }
  return Number.isFinite(x0) ? { x0, y0, x1, y1 } : null;
}

export class SiteMap {
  constructor(canvas, { onView = () => {} } = {}) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.lanes = [];
    this.vmax = DEFAULT_SPEED_MAX_KMH;
    this.scale = 1; // px per m
    this.cx = 0; this.cy = 0; // world point at the canvas centre
    this.userMoved = false;
    this.prev = null; this.cur = null; // {t (wall ms), frame, byId}
    this.interval = 100;
    this.incidents = [];
    this.highlight = new Set();
    this.perf = { draw: [], gap: [] };
    this.lastDraw = null;
    this.dirty = true;
    this.onView = onView;
    this._input();
  }

  setLanes(geojson) {
    this.lanes = parseLanes(geojson);
    const limits = this.lanes.map((l) => Number(l.limit)).filter(Number.isFinite);
    this.vmax = limits.length ? Math.max(...limits) : DEFAULT_SPEED_MAX_KMH;
    if (!this.userMoved) this.fit();
  }

  /** Fit the view to the vehicles and incidents (else the lanes). */
  fit(points = null) {
    let pts = points;
    if (!pts) {
      pts = [];
      if (this.cur) for (const o of this.cur.frame.objects) pts.push([o.x, o.y]);
      for (const e of this.incidents) pts.push([e.x, e.y]);
    }
    let b = bounds(pts);
    const lb = bounds(this.lanes.flatMap((l) => l.coords));
    if (!b) b = lb;
    if (!b) return;
    if (lb) { b = { ...b, y0: Math.min(b.y0, lb.y0), y1: Math.max(b.y1, lb.y1) }; }
    const w = Math.max(b.x1 - b.x0, FIT_MIN_SPAN_M);
    const h = Math.max(b.y1 - b.y0, 10);
    const { width, height } = this._size();
    this.scale = Math.min(width / (w * (1 + 2 * FIT_PAD)), height / (h * (1 + 2 * FIT_PAD)));
    this.cx = (b.x0 + b.x1) / 2; this.cy = (b.y0 + b.y1) / 2;
    this.dirty = true;
  }

  pushFrame(frame) {
    const now = performance.now();
    const byId = new Map(frame.objects.map((o) => [o.track_id, o]));
    if (this.cur) {
      this.interval = Math.min(Math.max(now - this.cur.t, 20), 1000);
      this.prev = this.cur;
    }
    this.cur = { t: now, frame, byId };
    if (!this.userMoved && !this.prev) this.fit();
    this.dirty = true;
  }

  setIncidents(list) { this.incidents = list; this.dirty = true; }

  _size() {
    const r = this.canvas.getBoundingClientRect();
    return { width: Math.max(r.width, 1), height: Math.max(r.height, 1) };
  }

  _input() {
    const c = this.canvas;
    let drag = null;
    c.addEventListener("mousedown", (e) => { drag = { x: e.clientX, y: e.clientY }; });
    window.addEventListener("mouseup", () => { drag = null; });
    window.addEventListener("mousemove", (e) => {
      if (!drag) return;
      this.cx -= (e.clientX - drag.x) / this.scale;
      this.cy += (e.clientY - drag.y) / this.scale;
      drag = { x: e.clientX, y: e.clientY };
      this.userMoved = true; this.dirty = true;
    });
    c.addEventListener("wheel", (e) => {
      e.preventDefault();
      const r = c.getBoundingClientRect();
      const [wx, wy] = this.toWorld(e.clientX - r.left, e.clientY - r.top);
      this.scale *= Math.exp(-e.deltaY * 0.0015);
      const [nx, ny] = this.toWorld(e.clientX - r.left, e.clientY - r.top);
      this.cx += wx - nx; this.cy += wy - ny;
      this.userMoved = true; this.dirty = true;
    }, { passive: false });
  }

  toWorld(px, py) {
    const { width, height } = this._size();
    return [this.cx + (px - width / 2) / this.scale, this.cy - (py - height / 2) / this.scale];
  }

  toScreen(x, y) {
    const { width, height } = this._size();
    return [width / 2 + (x - this.cx) * this.scale, height / 2 - (y - this.cy) * this.scale];
  }

  /** Vehicles as drawn now: positions interpolated from the previous to the latest frame. */
  vehicles(now = performance.now()) {
    if (!this.cur) return [];
    const a = this.prev ? Math.min(Math.max((now - this.cur.t) / this.interval, 0), 1) : 1;
    return this.cur.frame.objects.map((o) => {
      const p = this.prev && this.prev.byId.get(o.track_id);
      if (!p || a >= 1) return o;
      return { ...o, x: p.x + (o.x - p.x) * a, y: p.y + (o.y - p.y) * a };
    });
  }

  /** Draw if anything moved; returns true when it drew. */
  draw(now = performance.now()) {
    const moving = this.prev && now - this.cur.t < this.interval + 20;
    if (!this.dirty && !moving) return false;
    const t0 = performance.now();
    if (this.lastDraw !== null) this._keep(this.perf.gap, t0 - this.lastDraw);
    this.lastDraw = t0;
    const { width, height } = this._size();
    const dpr = window.devicePixelRatio || 1;
    if (this.canvas.width !== Math.round(width * dpr) || this.canvas.height !== Math.round(height * dpr)) {
      this.canvas.width = Math.round(width * dpr);
      this.canvas.height = Math.round(height * dpr);
    }
    const ctx = this.ctx;
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, width, height);
    this._drawLanes(ctx);
    this._drawVehicles(ctx, this.vehicles(now));
    this._drawIncidents(ctx);
    this._drawLegend(ctx, width, height);
    this.dirty = false;
    this._keep(this.perf.draw, performance.now() - t0);
    this.onView(this);
    return true;
  }

  /** The speed colour scale (0 to the site's top speed limit), bottom left. */
  _drawLegend(ctx, width, height) {
    const w = Math.min(160, width / 3), h = 8, x0 = 10, y0 = height - 24;
    for (let i = 0; i < w; i++) {
      ctx.fillStyle = speedColour((i / (w - 1)) * this.vmax, this.vmax);
      ctx.fillRect(x0 + i, y0, 1, h);
    }
    ctx.fillStyle = getComputedStyle(this.canvas).color || "#1d2329";
    ctx.font = "11px system-ui, sans-serif";
    ctx.textBaseline = "top";
    ctx.fillText("0", x0, y0 + h + 2);
    const top = `${Math.round(this.vmax)} km/h`;
    ctx.fillText(top, x0 + w - ctx.measureText(top).width, y0 + h + 2);
  }

  _keep(arr, v) {
    arr.push(v);
    if (arr.length > PERF_KEEP) arr.shift();
  }

  _drawLanes(ctx) {
    ctx.lineCap = "butt";
    ctx.lineJoin = "round";
    for (const lane of this.lanes) {
      ctx.beginPath();
      lane.coords.forEach(([x, y], i) => {
        const [px, py] = this.toScreen(x, y);
        if (i) ctx.lineTo(px, py); else ctx.moveTo(px, py);
      });
      ctx.strokeStyle = LANE_FILL[lane.kind] || LANE_FILL.driving;
      ctx.lineWidth = Math.max(lane.width * this.scale, 1);
      ctx.stroke();
      ctx.setLineDash([6, 6]);
      ctx.strokeStyle = "#ffffff";
      ctx.lineWidth = 1;
      ctx.stroke();
      ctx.setLineDash([]);
    }
  }

  _drawVehicles(ctx, vehicles) {
    for (const o of vehicles) {
      const [px, py] = this.toScreen(o.x, o.y);
      const len = Math.max((o.length || 4.5) * this.scale, MIN_BOX_PX);
      const wid = Math.max((o.width || 1.8) * this.scale, MIN_BOX_PX);
      ctx.save();
      ctx.translate(px, py);
      ctx.rotate(-(o.yaw || 0));
      ctx.fillStyle = speedColour(o.speed === null ? null : o.speed * KMH, this.vmax);
      ctx.fillRect(-len / 2, -wid / 2, len, wid);
      const hot = this.highlight.has(o.track_id);
      ctx.strokeStyle = hot ? "#d62728" : "#1d2329";
      ctx.lineWidth = hot ? 2.5 : 0.8;
      ctx.strokeRect(-len / 2, -wid / 2, len, wid);
      ctx.restore();
    }
  }

  _drawIncidents(ctx) {
    for (const e of this.incidents) {
      const [px, py] = this.toScreen(e.x, e.y);
      ctx.beginPath();
      ctx.arc(px, py, INCIDENT_RING_PX, 0, 2 * Math.PI);
      ctx.strokeStyle = eventColour(e.type);
      ctx.globalAlpha = e.active === false ? ENDED_RING_ALPHA : 1;
      ctx.lineWidth = 3;
      ctx.stroke();
      ctx.globalAlpha = 1;
    }
  }

  /** Median (and 95th percentile) of the kept draw durations and the median interval
   * between draws (ms). */
  stats() {
    const q = (a, f) => {
      if (!a.length) return null;
      const s = [...a].sort((p, r) => p - r);
      return s[Math.floor(f * (s.length - 1))];
    };
    return {
      drawMs: q(this.perf.draw, 0.5), drawP95Ms: q(this.perf.draw, 0.95),
      gapMs: q(this.perf.gap, 0.5), samples: this.perf.draw.length,
    };
  }
}
