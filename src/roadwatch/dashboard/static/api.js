// The service API: JSON requests and Server-Sent Events read with fetch() streaming (an
// EventSource cannot send the Authorization header). The operator token lives in
// sessionStorage (this tab only) and travels only in the Authorization header.

const TOKEN_KEY = "roadwatch.operatorToken";
const RETRY_MIN_MS = 500;
const RETRY_MAX_MS = 5000;

export const token = {
  get: () => sessionStorage.getItem(TOKEN_KEY),
  set: (t) => sessionStorage.setItem(TOKEN_KEY, t),
  clear: () => sessionStorage.removeItem(TOKEN_KEY),
};

export class ApiError extends Error {
  constructor(status, message) {
    super(message);
    this.status = status;
  }
}

function headers(extra = {}) {
  return { Authorization: `Bearer ${token.get() || ""}`, ...extra };
}

/** One JSON request; throws ApiError (status, the service's one-line error) when not 2xx. */
export async function api(path, { method = "GET", body } = {}) {
  const init = { method, headers: headers() };
  if (body !== undefined) {
    init.headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(body);
  }
  const res = await fetch(path, init);
  const text = await res.text();
  let doc = null;
  try {
    doc = text ? JSON.parse(text) : null;
  } catch {
    doc = null;
  }
  if (!res.ok) {
    throw new ApiError(res.status, (doc && doc.error) || `${res.status} ${res.statusText}`);
  }
  return doc;
}

/** A binary download (GET, with the token) saved by the browser as ``filename``. */
export async function download(path, filename) {
  const res = await fetch(path, { headers: headers() });
  if (!res.ok) {
    let msg = `${res.status} ${res.statusText}`;
    try { msg = (await res.json()).error || msg; } catch { /* not JSON */ }
    throw new ApiError(res.status, msg);
  }
  const url = URL.createObjectURL(await res.blob());
  const a = document.createElement("a");
  a.href = url;
  a.download = filename;
  document.body.appendChild(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 60_000);
}

/** Parse one SSE block ("field: value" lines) into {id, event, data}; null for comments. */
export function parseBlock(block) {
  let id = null;
  let event = "message";
  const data = [];
  for (const line of block.split(/\r?\n/)) {
    if (!line || line.startsWith(":")) continue;
    const at = line.indexOf(":");
    const field = at < 0 ? line : line.slice(0, at);
    let value = at < 0 ? "" : line.slice(at + 1);
    if (value.startsWith(" ")) value = value.slice(1);
    if (field === "id") id = value;
    else if (field === "event") event = value;
    else if (field === "data") data.push(value);
  }
  return data.length ? { id, event, data: data.join("\n") } : null;
}

/**
 * Read an SSE endpoint until close(); reconnects (with Last-Event-ID when `resume`) after an
 * error. onMessage({id, event, data}); onState("open" | "retrying" | "unauthorized").
 */
export function openStream(path, { onMessage, onState = () => {}, resume = false }) {
  let closed = false;
  let controller = null;
  let lastId = null;
  let delay = RETRY_MIN_MS;

  async function once() {
    controller = new AbortController();
    const extra = resume && lastId ? { "Last-Event-ID": lastId } : {};
    const res = await fetch(path, { headers: headers(extra), signal: controller.signal });
    if (res.status === 401 || res.status === 403) {
      onState("unauthorized");
      closed = true;
      return;
    }
    if (!res.ok || !res.body) throw new Error(`stream ${path}: ${res.status}`);
    onState("open");
    delay = RETRY_MIN_MS;
    const reader = res.body.getReader();
    const decoder = new TextDecoder();
    let buffer = "";
    for (;;) {
      const { value, done } = await reader.read();
      if (done) break;
      buffer += decoder.decode(value, { stream: true });
      let cut;
      while ((cut = buffer.search(/\r?\n\r?\n/)) >= 0) {
        const block = buffer.slice(0, cut);
        buffer = buffer.slice(cut).replace(/^\r?\n\r?\n/, "");
        const msg = parseBlock(block);
        if (msg) {
          if (msg.id) lastId = msg.id;
          onMessage(msg);
        }
      }
    }
  }

  (async () => {
    while (!closed) {
      try {
        await once();
      } catch (err) {
        if (closed) break;
      }
      if (closed) break;
      onState("retrying");
      await new Promise((r) => setTimeout(r, delay));
      delay = Math.min(delay * 2, RETRY_MAX_MS);
    }
  })();

  return {
    close() {
      closed = true;
      if (controller) controller.abort();
    },
  };
}
