// The incident book as the page knows it: every event by id at its highest version, from the
// initial GET /api/v1/events and then the live event stream; rendered newest first.

const ROW_NEW_MS = 8000;

export function state(e) {
  return (e.operator && e.operator.state) || e.status || "confirmed";
}

/**
 * Where an incident is in its life: the operator's state (acknowledged, closed, false_alarm)
 * once an operator acted, else "open" while the detector still sees it, "ended" after.
 */
export function lifecycle(e) {
  if (e.operator && e.operator.state) return e.operator.state;
  return e.active === false ? "ended" : "open";
}

/** How long it has lasted (open: up to the site's clock now) or lasted (ended), s. */
export function duration(e, now) {
  if (e.active === false || !Number.isFinite(now)) return e.end_time - e.start_time;
  return Math.max(e.end_time ?? now, now) - e.start_time;
}

/** The site's alert rules held this version back (stored, not sent to any sink; a version
 * no sink takes, at a site without sinks, is not held). */
export function isHeld(e) {
  return !!e.alert && e.alert.held === true;
}

/** An accident an operator is alarmed by: raised (candidate or confirmed), not withdrawn, not
 * held back by the site's alert rules (a drill, roadworks: the operator said so). */
export function isAlarm(e) {
  return e.type === "accident" && e.status !== "withdrawn" && !isHeld(e);
}

export function when(e) {
  return e.detected_time ?? e.start_time;
}

export function age(seconds) {
  if (!Number.isFinite(seconds)) return "-";
  const s = Math.max(0, seconds);
  if (s < 90) return `${s.toFixed(0)} s`;
  if (s < 5400) return `${(s / 60).toFixed(0)} min`;
  return `${(s / 3600).toFixed(1)} h`;
}

/** The age cell: the age of an open incident, how long an ended one lasted. */
function ageText(e, now) {
  return e.active === false ? `lasted ${age(duration(e, now))}` : age(now - e.start_time);
}

export class IncidentBook {
  constructor() {
    this.events = new Map();
    this.firstSeen = new Map(); // id -> wall ms when its row was first shown
    this.fresh = new Map(); // id -> wall ms until which the row is marked new
  }

  /**
   * Merge one event version. Returns null for a version already known, else {old} (the
   * version it replaces, null for a new incident).
   */
  put(e, { live = false } = {}) {
    const old = this.events.get(e.id) || null;
    if (old && (old.version || 0) >= (e.version || 0)) return null;
    this.events.set(e.id, e);
    if (live && isAlarm(e) && (!old || !isAlarm(old))) this.fresh.set(e.id, Date.now() + ROW_NEW_MS);
    return { old };
  }

  /**
   * The incidents listed: newest first, withdrawn ones (dismissed claims) left out; ``filter``
   * ``{life, type}`` keeps one lifecycle state and / or one type ("" or absent: all).
   */
  sorted(filter = {}) {
    return [...this.events.values()]
      .filter((e) => e.status !== "withdrawn")
      .filter((e) => !filter.life || lifecycle(e) === filter.life)
      .filter((e) => !filter.type || e.type === filter.type)
      .sort((a, b) => when(b) - when(a) || (a.id < b.id ? 1 : -1));
  }

  /** The types of the incidents listed (for the type filter). */
  types() {
    return [...new Set(this.sorted().map((e) => e.type))].sort();
  }

  get withdrawn() {
    return [...this.events.values()].filter((e) => e.status === "withdrawn").length;
  }

  /** Refresh the age cells of the rows shown (no rebuild: a click in progress is kept). */
  tick(tbody, clock) {
    for (const tr of tbody.children) {
      const e = this.events.get(tr.dataset.id);
      if (e) tr.lastElementChild.textContent = ageText(e, clock(e.site));
      if ((this.fresh.get(tr.dataset.id) || 0) <= Date.now()) tr.classList.remove("new");
    }
  }

  /** Rebuild the table body; clock(site) gives a site's data-clock time for the age. */
  render(tbody, clock, onOpen, filter = {}) {
    const rows = [];
    const now = Date.now();
    for (const e of this.sorted(filter)) {
      const tr = document.createElement("tr");
      tr.dataset.id = e.id;
      tr.dataset.type = e.type;
      tr.dataset.status = state(e);
      tr.dataset.life = lifecycle(e);
      if (tr.dataset.life !== "open") tr.classList.add("ended");
      if (isHeld(e)) tr.dataset.alert = "held";
      if ((this.fresh.get(e.id) || 0) > now) tr.classList.add("new");
      const cells = [
        lifecycle(e),
        e.type.replaceAll("_", " "),
        e.lane_id ?? "-",
        `${e.x.toFixed(0)}, ${e.y.toFixed(1)}`,
        ageText(e, clock(e.site)),
      ];
      cells.forEach((text, i) => {
        const td = document.createElement("td");
        td.textContent = text;
        if (i === 0) {
          td.className = "status";
          td.title = `${e.status || "confirmed"} (site ${e.site})`
            + (isHeld(e) ? `; alert held: ${e.alert.reason ?? "by the alert rules"}` : "");
        }
        tr.appendChild(td);
      });
      tr.addEventListener("click", () => onOpen(e.id));
      rows.push(tr);
    }
    tbody.replaceChildren(...rows);
    for (const e of this.sorted()) {
      if (!this.firstSeen.has(e.id)) this.firstSeen.set(e.id, now);
    }
  }
}
