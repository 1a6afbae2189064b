// The server's HTTP/JSON API as the page uses it: one place that adds the bearer token, turns
// the server's error body into an exception with its message and field violations, and asks
// for a token when the server says it needs one.

const TOKEN_KEY = "rovis.token";

/** An error answered by rovisd: `code` is the gRPC code's name, `violations` the bad fields. */
export class ApiError extends Error {
  constructor(status, body) {
    super(body.message || `HTTP ${status}`);
    this.status = status;
    this.code = body.code || `HTTP_${status}`;
    this.violations = body.violations || [];
  }
}

let askToken = async () => null;

/** Installs the function that asks the user for a token (a dialog); it answers null on cancel. */
export function onTokenNeeded(ask) {
  askToken = ask;
}

export function token() {
  return sessionStorage.getItem(TOKEN_KEY);
}

export function setToken(value) {
  if (value) sessionStorage.setItem(TOKEN_KEY, value);
  else sessionStorage.removeItem(TOKEN_KEY);
}

async function errorOf(response) {
  let body = {};
  try {
    body = await response.json();
  } catch {
    body = { message: `${response.status} ${response.statusText}` };
  }
  return new ApiError(response.status, body);
}

/**
 * fetch() with the token; on 401 asks for a token once and retries. Answers the Response of a
 * 2xx, throws ApiError otherwise.
 */
export async function send(method, path, { body, signal, type = "application/json" } = {}) {
  for (let attempt = 0; ; attempt++) {
    const headers = {};
    const bearer = token();
    if (bearer) headers.authorization = `Bearer ${bearer}`;
    let payload;
    if (body !== undefined) {
      headers["content-type"] = type;
      payload = typeof body === "string" ? body : JSON.stringify(body);
    }
    const response = await fetch(path, { method, headers, body: payload, signal });
    if (response.ok) return response;
    if (response.status === 401 && attempt === 0) {
      const entered = await askToken();
      if (entered) {
        setToken(entered);
        continue;
      }
    }
    throw await errorOf(response);
  }
}

export async function json(method, path, body, options = {}) {
  const response = await send(method, path, { ...options, body });
  return response.json();
}

export const get = (path, options) => json("GET", path, undefined, options);
export const post = (path, body, options) => json("POST", path, body, options);
export const put = (path, body, options) => json("PUT", path, body, options);

/** An image route as an object URL for <img>: plain `src` could not carry the token. */
export async function imageUrl(path, options) {
  const response = await send("GET", path, options);
  return URL.createObjectURL(await response.blob());
}

/**
 * A button that runs a server stream while it is pressed: `start(run)` calls `run(signal)` and
 * shows the button pressed until the stream ends; pressing again or `stop()` aborts it.
 */
export class StreamButton {
  constructor(button, { idle, running, onStop = () => {} }) {
    Object.assign(this, { button, idle, running, onStop, controller: null });
  }

  get active() {
    return this.controller !== null;
  }

  async start(run) {
    this.stop();
    const controller = new AbortController();
    this.controller = controller;
    this.button.setAttribute("aria-pressed", "true");
    this.button.textContent = this.running;
    try {
      await run(controller.signal);
    } finally {
      if (this.controller === controller) this.stop();
    }
  }

  stop() {
    this.controller?.abort();
    this.controller = null;
    this.button.setAttribute("aria-pressed", "false");
    this.button.textContent = this.idle;
    this.onStop();
  }
}

/** A Blob or File as base64, for the `data` of an Image message. */
export function base64(blob) {
  return new Promise((resolve, reject) => {
    const reader = new FileReader();
    reader.onload = () => resolve(String(reader.result).split(",", 2)[1]);
    reader.onerror = () => reject(reader.error);
    reader.readAsDataURL(blob);
  });
}

/** The Image message of an uploaded file (PNG or JPEG). */
export async function imageMessage(blob) {
  const encoding = {
    "image/png": "IMAGE_ENCODING_PNG",
    "image/jpeg": "IMAGE_ENCODING_JPEG",
  }[blob.type];
  if (!encoding) {
    throw new ApiError(400, {
      code: "INVALID_ARGUMENT",
      message: `${blob.name || "the file"} is ${blob.type || "of unknown type"}; choose a PNG or JPEG image`,
    });
  }
  return { encoding, data: await base64(blob) };
}

/**
 * Server-Sent Events over fetch (EventSource can neither send a token nor POST a request
 * message): calls onEvent(name, data) for each event until the stream ends or `signal` aborts.
 * With a `body` the request is a POST of it. rovisd ends a failed stream with an `error` event
 * carrying its error body: that rejects with the ApiError.
 */
export async function events(path, onEvent, signal, body) {
  const response = await send(body === undefined ? "GET" : "POST", path, { signal, body });
  const reader = response.body.pipeThrough(new TextDecoderStream()).getReader();
  let buffer = "";
  for (;;) {
    const { value, done } = await reader.read();
    if (done) return;
    buffer += value;
    let end;
    while ((end = buffer.indexOf("\n\n")) >= 0) {
      const block = buffer.slice(0, end);
      buffer = buffer.slice(end + 2);
      let name = "message";
      const data = [];
      for (const line of block.split("\n")) {
        if (line.startsWith("event:")) name = line.slice(6).trim();
        else if (line.startsWith("data:")) data.push(line.slice(5).replace(/^ /, ""));
      }
      if (!data.length) continue;
      const parsed = JSON.parse(data.join("\n"));
      if (name === "error") throw new ApiError(0, parsed);
      onEvent(name, parsed);
    }
  }
}
