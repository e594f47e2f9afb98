// The incident page: facts, operator actions (acknowledge / close / false alarm, through the
// API, history kept), history and deliveries, a replay of the seconds around the incident from
// the durable frame log, and the speed of the vehicles involved.

import { api, download } from "./api.js";
import { eventColour } from "./colours.js";
import { age, duration, lifecycle, state } from "./incidents.js";
import { SiteMap } from "./map.js";

/** Keys of the operator actions on the incident page. */
export const KEY_ACTIONS = { a: "acknowledge", c: "close", f: "false-alarm" };

const BEFORE_S = 8;
const AFTER_S = 6;
const SPAN_MAX_S = 120;
const VIEW_HALF_M = 60;
const KMH = 3.6;
const SPEED_SPAN_S = 0.5;

function fmt(v, unit = "", digits = 2) {
  return v === null || v === undefined ? "-" : `${Number(v).toFixed(digits)}${unit}`;
}

function fillTable(tbody, rows) {
  tbody.replaceChildren(...rows.map((cells) => {
    const tr = document.createElement("tr");
    for (const c of cells) {
      const td = document.createElement("td");
      td.textContent = c;
      tr.appendChild(td);
    }
    return tr;
  }));
}

/**
 * Speeds (km/h) per track over the frames: from the given vx/vy, else the distance travelled
 * over the last SPEED_SPAN_S (a one-frame difference is mostly position noise).
 */
export function speedSeries(frames, ids) {
  const out = new Map(ids.map((id) => [id, []]));
  const past = new Map(ids.map((id) => [id, []]));
  for (const f of frames) {
    for (const o of f.objects) {
      if (!out.has(o.track_id)) continue;
      const hist = past.get(o.track_id);
      hist.push({ t: f.timestamp, x: o.x, y: o.y });
      while (hist.length > 2 && f.timestamp - hist[1].t >= SPEED_SPAN_S) hist.shift();
      let v = null;
      if (Number.isFinite(o.vx) && Number.isFinite(o.vy)) v = Math.hypot(o.vx, o.vy);
      else if (hist.length > 1 && f.timestamp > hist[0].t) {
        v = Math.hypot(o.x - hist[0].x, o.y - hist[0].y) / (f.timestamp - hist[0].t);
      }
      if (v !== null) out.get(o.track_id).push([f.timestamp, v * KMH]);
    }
  }
  return out;
}

const TRACE_COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#8c564b"];

export function drawTraces(canvas, series, ev, cursor) {
  const r = canvas.getBoundingClientRect();
  const dpr = window.devicePixelRatio || 1;
  canvas.width = Math.round(r.width * dpr);
  canvas.height = Math.round(r.height * dpr);
  const ctx = canvas.getContext("2d");
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.clearRect(0, 0, r.width, r.height);
  const pts = [...series.values()].flat();
  if (!pts.length) {
    ctx.fillStyle = "#6b7785";
    ctx.fillText("no speeds in the frame log for these vehicles", 10, 20);
    return;
  }
  const t0 = Math.min(...pts.map((p) => p[0])), t1 = Math.max(...pts.map((p) => p[0]));
  const vmax = Math.max(20, ...pts.map((p) => p[1])) * 1.1;
  const L = 40, R = 10, T = 10, B = 24;
  const X = (t) => L + ((t - t0) / Math.max(t1 - t0, 1e-6)) * (r.width - L - R);
  const Y = (v) => r.height - B - (v / vmax) * (r.height - T - B);
  ctx.strokeStyle = "#8a96a3";
  ctx.strokeRect(L, T, r.width - L - R, r.height - T - B);
  ctx.fillStyle = "#1d2329";
  ctx.font = "11px system-ui";
  for (let k = 0; k <= 4; k++) {
    const v = (vmax / 4) * k;
    ctx.fillText(v.toFixed(0), 4, Y(v) + 4);
  }
  ctx.fillText(`${t0.toFixed(1)} s`, L, r.height - 6);
  ctx.fillText(`${t1.toFixed(1)} s`, r.width - R - 50, r.height - 6);
  ctx.fillText("km/h", 4, T + 10);
  ctx.strokeStyle = eventColour(ev.type);
  for (const [t, dash] of [[ev.start_time, []], [ev.detected_time ?? ev.start_time, [4, 4]]]) {
    ctx.setLineDash(dash);
    ctx.beginPath(); ctx.moveTo(X(t), T); ctx.lineTo(X(t), r.height - B); ctx.stroke();
  }
  ctx.setLineDash([]);
  let k = 0;
  for (const [id, s] of series) {
    ctx.strokeStyle = TRACE_COLOURS[k % TRACE_COLOURS.length];
    ctx.beginPath();
    s.forEach(([t, v], i) => (i ? ctx.lineTo(X(t), Y(v)) : ctx.moveTo(X(t), Y(v))));
    ctx.stroke();
    ctx.fillStyle = ctx.strokeStyle;
    ctx.fillText(`track ${id}`, r.width - R - 90, T + 14 + 13 * k);
    k++;
  }
  if (cursor !== null) {
    ctx.strokeStyle = "#1d2329";
    ctx.beginPath(); ctx.moveTo(X(cursor), T); ctx.lineTo(X(cursor), r.height - B); ctx.stroke();
  }
}

/**
 * Wall-clock seconds from the first version (raised) to the first acknowledgement and to the
 * first clearance (ended, closed or false alarm); null where that has not happened.
 */
/** A version's alert mark as the history shows it: "sent", "held: reason" or "-". */
export function alertText(version) {
  const a = version.alert;
  if (!a) return "-";
  return a.sent ? "sent" : `held: ${a.reason ?? "by the alert rules"}`;
}

/** One list in time order (wall clock, ISO 8601): every version (detection, changes, operator
 * actions) and every delivery that went through, as [time, text, kind]. */
export function timeline(history, deliveries) {
  const rows = history.map((v) => [v.updated_at, `v${v.version} ${v.change}`
    + (v.operator && ["acknowledged", "closed", "false_alarm"].includes(v.change) && v.operator.note
      ? ` — "${v.operator.note}"` : ""), v.change]);
  for (const d of deliveries) {
    if (d.delivered_at) rows.push([d.delivered_at, `v${d.version} delivered to ${d.sink}`, "delivery"]);
  }
  return rows.sort((a, b) => (a[0] < b[0] ? -1 : a[0] > b[0] ? 1 : 0));
}

export function responseTimes(history) {
  if (!history.length) return { ack: null, clear: null };
  const t0 = Date.parse(history[0].updated_at);
  const after = (changes) => {
    const v = history.find((x) => changes.includes(x.change));
    return v ? (Date.parse(v.updated_at) - t0) / 1000 : null;
  };
  return { ack: after(["acknowledged"]), clear: after(["ended", "closed", "false_alarm"]) };
}

export class IncidentPage {
  constructor(root, { lanesOf, clockOf = () => NaN }) {
    this.root = root;
    this.lanesOf = lanesOf;
    this.clockOf = clockOf; // site -> its data clock now (s): an open incident's live duration
    this.ev = null;
    this.frames = [];
    this.k = 0;
    this.playing = false;
    this.map = new SiteMap(root.querySelector("#replay"));
    this.seek = root.querySelector("#replay-seek");
    this.seek.addEventListener("input", () => { this.playing = false; this.show(Number(this.seek.value)); });
    root.querySelector("#replay-play").addEventListener("click", () => this.toggle());
    for (const b of root.querySelectorAll("[data-action]")) {
      b.addEventListener("click", () => this.act(b.dataset.action));
    }
    root.querySelector("#export").addEventListener("click", () => this.exportBundle());
    // keyboard: a acknowledge, c close, f false alarm (not while typing a note)
    document.addEventListener("keydown", (e) => {
      if (root.hidden || !this.ev || e.ctrlKey || e.metaKey || e.altKey) return;
      if (e.target instanceof HTMLInputElement || e.target instanceof HTMLTextAreaElement) return;
      const action = KEY_ACTIONS[e.key.toLowerCase()];
      if (action) { e.preventDefault(); this.act(action); }
    });
  }

  /** Save the incident's evidence bundle (ZIP: event, versions, deliveries, lanes, frames). */
  async exportBundle() {
    const ev = this.ev;
    const err = this.root.querySelector("#action-error");
    try {
      await download(`/api/v1/events/${encodeURIComponent(ev.id)}/bundle`, `roadwatch-${ev.type}-${ev.id}.zip`);
    } catch (e) {
      err.textContent = e.message;
    }
  }

  async open(id) {
    this.playing = false;
    this.root.querySelector("#action-error").textContent = "";
    const ev = await api(`/api/v1/events/${encodeURIComponent(id)}`);
    this.update(ev);
    this.map.setLanes(this.lanesOf(ev.site));
    this.map.userMoved = true;
    this.map.fit([[ev.x - VIEW_HALF_M, ev.y], [ev.x + VIEW_HALF_M, ev.y]]);
    this.map.highlight = new Set(ev.track_ids);
    this.map.setIncidents([ev]);
    await Promise.all([this.loadHistory(), this.loadReplay()]);
  }

  update(ev) {
    this.ev = ev;
    const title = this.root.querySelector("#inc-title");
    title.textContent = `${ev.type.replaceAll("_", " ")} - ${state(ev)}`;
    title.dataset.status = state(ev);
    title.dataset.life = lifecycle(ev);
    const op = ev.operator || {};
    const open = ev.active !== false;
    const facts = [
      ["id", ev.id], ["site", ev.site],
      ["state", `${lifecycle(ev)}${open ? " (still seen)" : ""}, lasted ${age(duration(ev, this.clockOf(ev.site)))}`],
      ["status", ev.status],
      ["operator", op.state ? `${op.state} at ${op.at}${op.note ? ` (${op.note})` : ""}` : "-"],
      ["vehicles", ev.track_ids.join(", ")], ["start", fmt(ev.start_time, " s")],
      ["detected", fmt(ev.detected_time, " s")], ["end", open ? `${fmt(ev.end_time, " s")} (last seen; open)` : fmt(ev.end_time, " s")],
      ["lane", ev.lane_id ?? "-"], ["place", `x ${fmt(ev.x, " m", 1)}, y ${fmt(ev.y, " m", 1)}`],
      ["confidence", fmt(ev.confidence)], ["sources", (ev.sources || []).join(", ") || "-"],
      ["version", `${ev.version} (${ev.updated_at})`],
      ["alert", alertText(ev)],
    ];
    const dl = this.root.querySelector("#inc-facts");
    dl.replaceChildren(...facts.flatMap(([k, v]) => {
      const dt = document.createElement("dt"); dt.textContent = k;
      const dd = document.createElement("dd"); dd.textContent = v;
      return [dt, dd];
    }));
  }

  async loadHistory() {
    const id = encodeURIComponent(this.ev.id);
    const [h, d] = await Promise.all([
      api(`/api/v1/events/${id}/history`), api(`/api/v1/events/${id}/deliveries`),
    ]);
    fillTable(this.root.querySelector("#inc-history tbody"),
      h.history.map((v) => [String(v.version), v.change, state(v), v.updated_at, alertText(v)]));
    const times = responseTimes(h.history);
    const el = this.root.querySelector("#inc-times");
    el.dataset.ackS = times.ack ?? "";
    el.textContent = `raised ${h.history[0]?.updated_at ?? "-"}; acknowledged after `
      + `${times.ack === null ? "-" : age(times.ack)}; cleared (ended / closed / false alarm) after `
      + `${times.clear === null ? "-" : age(times.clear)}`;
    this.root.querySelector("#inc-timeline").replaceChildren(...timeline(h.history, d.deliveries)
      .map(([at, text, kind]) => {
        const li = document.createElement("li");
        li.dataset.kind = kind;
        li.textContent = `${at} · ${text}`;
        return li;
      }));
    fillTable(this.root.querySelector("#inc-deliveries tbody"), d.deliveries.length
      ? d.deliveries.map((x) => [x.sink, String(x.version), x.status, String(x.attempts),
        x.delivered_at || "-", x.last_error || "-"])
      : [[h.history.some((v) => v.alert && v.alert.sent === false)
        ? "none: the site's alert rules held these versions back (see the alert column)"
        : "none (no alert sink is configured, or none has been asked yet)"]]);
  }

  async loadReplay() {
    const ev = this.ev;
    const start = ev.start_time - BEFORE_S;
    const end = Math.min(Math.max(ev.detected_time ?? ev.start_time, ev.start_time) + AFTER_S,
      start + SPAN_MAX_S);
    const doc = await api(`/api/v1/sites/${encodeURIComponent(ev.site)}/frames?start=${start}&end=${end}`);
    this.frames = doc.frames;
    this.seek.max = String(Math.max(this.frames.length - 1, 0));
    this.series = speedSeries(this.frames, ev.track_ids);
    const at = this.frames.findIndex((f) => f.timestamp >= (ev.detected_time ?? ev.start_time));
    this.show(at < 0 ? 0 : at);
  }

  show(k) {
    this.k = k;
    this.seek.value = String(k);
    const f = this.frames[k];
    const label = this.root.querySelector("#replay-time");
    label.textContent = f ? `t = ${f.timestamp.toFixed(1)} s (${k + 1}/${this.frames.length})` : "no frames";
    if (f) {
      this.map.prev = null;
      this.map.pushFrame({ ...f, objects: f.objects.map((o) => ({ ...o, speed: this._speed(o, k) })) });
      this.map.draw();
    }
    drawTraces(this.root.querySelector("#traces"), this.series || new Map(), this.ev, f ? f.timestamp : null);
  }

  /** Speed (m/s) of an object in frame k: given, else over the last SPEED_SPAN_S of its track. */
  _speed(o, k) {
    if (Number.isFinite(o.vx) && Number.isFinite(o.vy)) return Math.hypot(o.vx, o.vy);
    const t = this.frames[k].timestamp;
    for (let j = k - 1; j >= 0 && t - this.frames[j].timestamp <= 2 * SPEED_SPAN_S; j--) {
      if (t - this.frames[j].timestamp < SPEED_SPAN_S) continue;
      const p = this.frames[j].objects.find((q) => q.track_id === o.track_id);
      if (p) return Math.hypot(o.x - p.x, o.y - p.y) / (t - this.frames[j].timestamp);
    }
    return null;
  }

  toggle() {
    this.playing = !this.playing;
    if (!this.playing || !this.frames.length) return;
    if (this.k >= this.frames.length - 1) this.k = 0;
    const t0 = performance.now();
    const d0 = this.frames[this.k].timestamp;
    const step = () => {
      if (!this.playing) return;
      const target = d0 + (performance.now() - t0) / 1000;
      let k = this.k;
      while (k < this.frames.length - 1 && this.frames[k + 1].timestamp <= target) k++;
      if (k !== this.k) this.show(k);
      if (k >= this.frames.length - 1) { this.playing = false; return; }
      requestAnimationFrame(step);
    };
    requestAnimationFrame(step);
  }

  async act(action) {
    const err = this.root.querySelector("#action-error");
    err.textContent = "";
    const note = this.root.querySelector("#note").value.trim();
    try {
      const ev = await api(`/api/v1/events/${encodeURIComponent(this.ev.id)}/${action}`, {
        method: "POST", body: note ? { note } : {},
      });
      this.update(ev);
      await this.loadHistory();
    } catch (e) {
      err.textContent = e.message;
    }
  }
}
