// The speed colour scale of the reports (matplotlib's RdYlGn): red standing, green fast.

const STOPS = [
  "#a50026", "#d73027", "#f46d43", "#fdae61", "#fee08b", "#ffffbf",
  "#d9ef8b", "#a6d96a", "#66bd63", "#1a9850", "#006837",
].map((h) => [1, 3, 5].map((i) => parseInt(h.slice(i, i + 2), 16)));

export const DEFAULT_SPEED_MAX_KMH = 130;
export const NO_SPEED = "#ffffff";

/** CSS colour of a speed in km/h on the scale 0..vmax (null: unknown speed). */
export function speedColour(kmh, vmax = DEFAULT_SPEED_MAX_KMH) {
  if (kmh === null || kmh === undefined || !Number.isFinite(kmh)) return NO_SPEED;
  const f = Math.min(Math.max(kmh / vmax, 0), 1) * (STOPS.length - 1);
  const i = Math.min(Math.floor(f), STOPS.length - 2);
  const t = f - i;
  const c = STOPS[i].map((a, k) => Math.round(a + (STOPS[i + 1][k] - a) * t));
  return `rgb(${c[0]},${c[1]},${c[2]})`;
}

export const EVENT_COLOURS = {
  accident: "#d62728", near_miss: "#ff7f0e", breakdown: "#9467bd",
  standing_vehicle: "#1f77b4", standing_shoulder: "#17becf", traffic_jam: "#8c564b",
  speeding: "#e377c2", wrong_way: "#000000", pedestrian_on_road: "#bcbd22",
};

export function eventColour(type) {
  return EVENT_COLOURS[type] || "#7f7f7f";
}
