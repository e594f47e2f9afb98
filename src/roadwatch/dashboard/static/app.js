// The roadwatch operator dashboard: login, live site map, live incident list, incident page,
// site health. Talks only to the service's JSON API (docs/dashboard.md).

import { ApiError, api, openStream, token } from "./api.js";
import { IncidentBook, isAlarm, state } from "./incidents.js";
import { IncidentPage } from "./incident.js";
import { SiteMap } from "./map.js";
import { NetworkMap } from "./network.js";

const HEALTH_POLL_MS = 2000;
const TRAFFIC_POLL_MS = 60000;
const TRAFFIC_MINUTES = 60;
const LIVE_RATE_HZ = 10;
const BANNER_MS = 8000;
const AGE_TICK_MS = 1000;
const REPLAY_LAG_S = 86400;
/** s without a frame (wall clock) after which a site that was sending counts as silent. */
const SILENT_S = 10;
const $ = (sel) => document.querySelector(sel);

const ui = {
  sites: {}, // id -> /api/v1/sites entry
  site: null,
  liveStream: null,
  eventStream: null,
  timers: [],
  audio: null,
  book: new IncidentBook(),
  map: null,
  network: null,
  page: null,
  clock: {}, // site -> latest data-clock time seen (s)
};

function beep() {
  if (!ui.audio) return;
  const osc = ui.audio.createOscillator();
  const gain = ui.audio.createGain();
  osc.frequency.value = 880;
  gain.gain.value = 0.15;
  osc.connect(gain).connect(ui.audio.destination);
  osc.start();
  osc.stop(ui.audio.currentTime + 0.4);
}

function showBanner(text) {
  const b = $("#banner");
  b.textContent = text;
  b.hidden = false;
  clearTimeout(showBanner.timer);
  showBanner.timer = setTimeout(() => { b.hidden = true; }, BANNER_MS);
}

const clockOf = (site) => ui.clock[site] ?? NaN;

function renderList() {
  const tbody = $("#incidents tbody");
  const typeSel = $("#f-type");
  const types = ui.book.types();
  if (types.join() !== [...typeSel.options].slice(1).map((o) => o.value).join()) {
    const keep = typeSel.value;
    typeSel.replaceChildren(typeSel.options[0], ...types.map((t) => new Option(t.replaceAll("_", " "), t)));
    typeSel.value = types.includes(keep) ? keep : "";
  }
  const filter = { life: $("#f-life").value, type: typeSel.value };
  ui.book.render(tbody, clockOf, (id) => { location.hash = `#/incident/${encodeURIComponent(id)}`; }, filter);
  renderHealth();
  const hidden = ui.book.withdrawn;
  $("#no-incidents").textContent =
    (tbody.children.length ? "" : "No incidents.") + (hidden ? ` ${hidden} withdrawn claim(s) not listed.` : "");
  const shown = [...ui.book.events.values()].filter(
    (e) => e.site === ui.site && !["withdrawn", "closed", "false_alarm"].includes(state(e)),
  );
  ui.map.setIncidents(shown); // ended ones are drawn faded
}

function onEvent(msg) {
  let ev;
  try {
    ev = JSON.parse(msg.data);
  } catch {
    return;
  }
  const change = ui.book.put(ev, { live: true });
  if (change && isAlarm(ev) && !(change.old && isAlarm(change.old))) {
    showBanner(`New accident at ${ev.site}, lane ${ev.lane_id ?? "-"}, x ${ev.x.toFixed(0)} m`);
    beep();
  }
  if (change) {
    renderList();
    if (ui.page && ui.page.ev && ui.page.ev.id === ev.id) {
      ui.page.update(ev);
      ui.page.loadHistory().catch(() => {});
    }
  }
}

function setStreamState(s) {
  const pill = $("#stream-state");
  pill.textContent = s === "open" ? "live" : s;
  pill.className = `pill ${s === "open" ? "ok" : "bad"}`;
  if (s === "unauthorized") logout("the token was refused");
}

/** The lag, or "replay" where the data clock is not wall time (a replayed recording). */
function lagText(lag) {
  if (lag === null || lag === undefined) return "-";
  return Math.abs(lag) > REPLAY_LAG_S ? "replay clock" : `${lag.toFixed(1)} s`;
}

/** The open incidents of a site. */
function openOf(site) {
  return ui.book.sorted({ life: "open" }).filter((e) => e.site === site);
}

/** "2 accident, 1 breakdown": the open incidents of a site by type ("-": none). */
function openByType(site) {
  const n = {};
  for (const e of openOf(site)) n[e.type] = (n[e.type] || 0) + 1;
  const parts = Object.entries(n).sort().map(([t, k]) => `${k} ${t.replaceAll("_", " ")}`);
  return parts.join(", ") || "-";
}

function renderHealth() {
  const rows = Object.entries(ui.sites).map(([id, s]) => {
    const tr = document.createElement("tr");
    tr.dataset.site = id;
    const quiet = (iso) => !iso || (Date.now() - Date.parse(iso)) / 1000 > SILENT_S;
    const silent = !!s.last_frame_at && quiet(s.last_frame_at);
    // a camera is silent while its site sends frames but it sends no images
    const cams = s.last_frame_at && !silent
      ? Object.entries(s.cameras || {}).filter(([, c]) => quiet(c.last_image_at)).map(([n]) => n) : [];
    tr.classList.toggle("silent", silent || cams.length > 0);
    tr.dataset.silentCameras = cams.join(",");
    const last = (s.last_frame_at ? new Date(s.last_frame_at).toLocaleTimeString() : "-")
      + (silent ? " (silent)" : "") + (cams.length ? ` (camera ${cams.join(", ")} silent)` : "");
    for (const text of [id, s.fps === null || s.fps === undefined ? "-" : s.fps.toFixed(1),
      lagText(s.lag_s), last, String(s.frames), openByType(id)]) {
      const td = document.createElement("td");
      td.textContent = text;
      tr.appendChild(td);
    }
    return tr;
  });
  $("#health tbody").replaceChildren(...rows);
  renderNetwork();
}

function renderNetwork() {
  if (!ui.network) return;
  ui.network.draw(ui.sites, (id) => openOf(id).length, (id) => openOf(id).some(isAlarm), ui.site);
}

/** Show site ``id`` below (its map, incidents and traffic). */
function pickSite(id) {
  const sel = $("#site");
  if (sel.value !== id) sel.value = id;
  selectSite(id);
  renderNetwork();
}

async function pollSites() {
  try {
    const doc = await api("/api/v1/sites");
    const first = !Object.keys(ui.sites).length;
    ui.sites = doc.sites;
    for (const [id, s] of Object.entries(ui.sites)) {
      if (s.last_timestamp !== null && s.last_timestamp !== undefined) {
        ui.clock[id] = Math.max(ui.clock[id] ?? -Infinity, s.last_timestamp);
      }
    }
    renderHealth();
    if (first) {
      const sel = $("#site");
      sel.replaceChildren(...Object.keys(ui.sites).map((id) => new Option(id, id)));
      if (sel.options.length) selectSite(sel.value);
    }
  } catch (e) {
    if (e instanceof ApiError && (e.status === 401 || e.status === 403)) logout("the token was refused");
  }
}

/** Per lane over the window: vehicles, flow (veh/h), the vehicle-weighted mean speed and the
 * conflicts, from GET /api/v1/sites/{id}/traffic. */
export function trafficRows(doc) {
  const span = doc.end !== null && doc.start !== null ? doc.end - doc.start : 0;
  const lanes = {};
  for (const r of doc.traffic) {
    const l = (lanes[r.lane_id] ??= { n: 0, speedSum: 0, speedN: 0, conflicts: 0 });
    l.n += r.vehicles;
    if (r.time_mean_speed_kmh !== null && r.vehicles) {
      l.speedSum += r.time_mean_speed_kmh * r.vehicles;
      l.speedN += r.vehicles;
    }
  }
  for (const c of doc.conflicts) {
    (lanes[c.lane_id] ??= { n: 0, speedSum: 0, speedN: 0, conflicts: 0 }).conflicts += 1;
  }
  return Object.keys(lanes).sort().map((id) => {
    const l = lanes[id];
    return [id, String(l.n), span > 0 ? (l.n * 3600 / span).toFixed(0) : "-",
      l.speedN ? (l.speedSum / l.speedN).toFixed(1) : "-", String(l.conflicts)];
  });
}

async function pollTraffic() {
  const id = ui.site;
  if (!id) return;
  try {
    const doc = await api(`/api/v1/sites/${encodeURIComponent(id)}/traffic?minutes=${TRAFFIC_MINUTES}`);
    if (id !== ui.site) return;
    const rows = trafficRows(doc).map((cells) => {
      const tr = document.createElement("tr");
      for (const c of cells) { const td = document.createElement("td"); td.textContent = c; tr.append(td); }
      return tr;
    });
    $("#traffic tbody").replaceChildren(...rows);
    $("#traffic-info").textContent = rows.length
      ? `mid-view cross-section; ${doc.conflicts.length} conflicts (TTC / PET) in the window`
      : "no vehicles in the last hour";
  } catch (e) {
    $("#traffic-info").textContent = `traffic figures unavailable (${e.message ?? e})`;
  }
}

function selectSite(id) {
  ui.site = id;
  ui.map.perf = { draw: [], gap: [] };
  ui.map.lastDraw = null;
  if (ui.liveStream) ui.liveStream.close();
  ui.map.prev = ui.map.cur = null;
  ui.map.userMoved = false;
  ui.map.setLanes(ui.sites[id].lanes);
  ui.liveStream = openStream(`/api/v1/sites/${encodeURIComponent(id)}/live?rate=${LIVE_RATE_HZ}`, {
    onMessage: (msg) => {
      if (msg.event !== "frame") return;
      const frame = JSON.parse(msg.data);
      ui.clock[frame.site] = frame.timestamp;
      ui.map.pushFrame(frame);
    },
  });
  renderList();
  pollTraffic();
}

function loop() {
  if (!$("#live-view").hidden) ui.map.draw();
  requestAnimationFrame(loop);
}

/** The control-room (dark) theme on or off; kept for the tab. */
function setTheme(dark) {
  document.body.classList.toggle("dark", dark);
  $("#theme").setAttribute("aria-pressed", String(dark));
  $("#theme").textContent = dark ? "Light" : "Dark";
  sessionStorage.setItem("roadwatch-theme", dark ? "dark" : "light");
  if (ui.map) ui.map.dirty = true;
}

async function start() {
  $("#login").hidden = true;
  $("#app").hidden = false;
  ui.map = new SiteMap($("#map"), {
    onView: (m) => { $("#map-info").textContent = `${m.cur ? m.cur.frame.objects.length : 0} vehicles · ${(1 / m.scale).toFixed(2)} m/px`; },
  });
  ui.page = new IncidentPage($("#incident-view"), {
    lanesOf: (site) => (ui.sites[site] || {}).lanes,
    clockOf,
  });
  $("#fit").addEventListener("click", () => { ui.map.userMoved = false; ui.map.fit(); });
  $("#theme").addEventListener("click", () => setTheme(!document.body.classList.contains("dark")));
  setTheme(sessionStorage.getItem("roadwatch-theme") === "dark"
    || (sessionStorage.getItem("roadwatch-theme") === null
      && window.matchMedia?.("(prefers-color-scheme: dark)").matches));
  $("#site").addEventListener("change", (e) => pickSite(e.target.value));
  ui.network = new NetworkMap($("#network"), { onPick: pickSite });
  for (const sel of ["#f-life", "#f-type"]) $(sel).addEventListener("change", renderList);
  await pollSites();
  // the stream first, then the book: nothing that changes in between is missed
  ui.eventStream = openStream("/api/v1/events/stream", { onMessage: onEvent, onState: setStreamState, resume: true });
  const doc = await api("/api/v1/events");
  for (const ev of doc.events) ui.book.put(ev);
  renderList();
  ui.timers.push(
    setInterval(pollSites, HEALTH_POLL_MS),
    setInterval(pollTraffic, TRAFFIC_POLL_MS),
    setInterval(() => ui.book.tick($("#incidents tbody"), clockOf), AGE_TICK_MS),
    // an open incident's page: its duration follows the site's clock
    setInterval(() => {
      if (!$("#incident-view").hidden && ui.page.ev && ui.page.ev.active !== false) ui.page.update(ui.page.ev);
    }, AGE_TICK_MS),
  );
  window.addEventListener("hashchange", route);
  await route();
  requestAnimationFrame(loop);
}

async function route() {
  const m = location.hash.match(/^#\/incident\/(.+)$/);
  $("#live-view").hidden = !!m;
  $("#incident-view").hidden = !m;
  if (m) {
    try {
      await ui.page.open(decodeURIComponent(m[1]));
    } catch (e) {
      $("#action-error").textContent = e.message;
    }
  } else {
    ui.map.dirty = true;
  }
}

function logout(reason = "") {
  token.clear();
  if (reason) sessionStorage.setItem("roadwatch.loginMessage", reason);
  location.hash = "";
  location.reload();
}

async function login(event) {
  event.preventDefault();
  const t = $("#token").value.trim();
  $("#login-error").textContent = "";
  if (!t) {
    $("#login-error").textContent = "enter the operator token";
    return;
  }
  token.set(t);
  try {
    await api("/api/v1/sites");
  } catch (e) {
    token.clear();
    $("#login-error").textContent = e.status === 401 || e.status === 403 ? "token refused" : e.message;
    return;
  }
  await start();
}

window.roadwatchDashboard = {
  /** For tests and benchmarks: what the page shows now. */
  stats: () => ({
    vehicles: ui.map && ui.map.cur ? ui.map.cur.frame.objects.length : 0,
    timestamp: ui.map && ui.map.cur ? ui.map.cur.frame.timestamp : null,
    perf: ui.map ? ui.map.stats() : null,
  }),
  firstSeen: (id) => ui.book.firstSeen.get(id) ?? null,
  /** Forget the frame-time samples kept so far (a benchmark's measurement starts now). */
  resetPerf: () => { if (ui.map) ui.map.perf = { draw: [], gap: [] }; },
  positions: () => (ui.map ? ui.map.vehicles().map((o) => [o.track_id, o.x, o.y]) : []),
};

// the sound cue needs an audio context made in a user gesture (the login click, or any click
// after a reload)
document.addEventListener("click", () => {
  if (ui.audio || typeof AudioContext === "undefined") return;
  ui.audio = new AudioContext();
}, { capture: true });
$("#login-form").addEventListener("submit", login);
$("#logout").addEventListener("click", () => logout());
const msg = sessionStorage.getItem("roadwatch.loginMessage");
if (msg) {
  $("#login-error").textContent = msg;
  sessionStorage.removeItem("roadwatch.loginMessage");
}
if (token.get()) start().catch((e) => { token.clear(); $("#login-error").textContent = e.message; });
