// The serve API as the panel uses it: HTTP calls and the one ordered WebSocket channel.
// Every request carries the access token when the page was opened with one
// (http://host:port/#token=...; the fragment never leaves the browser).

const TOKEN_KEY = "gimbalctl-token";

/** The access token: from the address's #token=..., kept for this tab, then hidden. */
export function accessToken() {
  const match = /(?:^#|&)token=([^&]+)/.exec(location.hash);
  if (match) {
    sessionStorage.setItem(TOKEN_KEY, decodeURIComponent(match[1]));
    history.replaceState(null, "", location.pathname + location.search);
  }
  return sessionStorage.getItem(TOKEN_KEY) || "";
}

/** An error in the CLI's own words, as serve reported it. */
export class ApiError extends Error {}

export class Api {
  constructor(token) {
    this.token = token;
  }

  /** GET or POST a route; the JSON answer, or an ApiError with serve's message. */
  async call(route, body) {
    const headers = { Accept: "application/json" };
    if (this.token) headers.Authorization = `Bearer ${this.token}`;
    const init = { method: body === undefined ? "GET" : "POST", headers };
    if (body !== undefined) {
      headers["Content-Type"] = "application/json";
      init.body = JSON.stringify(body);
    }
    let response;
    try {
      response = await fetch(`api/${route}`, init);
    } catch {
      throw new ApiError("serve does not answer (is it still running?)");
    }
    const data = await response.json().catch(() => ({}));
    if (!response.ok) {
      throw new ApiError(data.error || `${route}: HTTP ${response.status}`);
    }
    return data;
  }

  /**
   * The stream: status messages at `hz` out ({status, fault, ...}: `onStatus` gets each
   * whole), setpoints in, in the order they are sent.
   */
  stream(hz, handlers) {
    return new Stream(this.token, hz, handlers);
  }
}

/**
 * The WebSocket channel, reopened after a loss. While it is down nothing is queued:
 * a rate sent into a dead link would turn the gimbal later, unasked.
 */
class Stream {
  constructor(token, hz, { onStatus, onAnswer, onOpen, onClose, onError }) {
    const url = new URL(`api/stream?rate_hz=${hz}`, location.href);
    url.protocol = location.protocol === "https:" ? "wss:" : "ws:";
    if (token) url.searchParams.set("token", token);
    this.url = url.href;
    this.handlers = { onStatus, onAnswer, onOpen, onClose, onError };
    this.socket = null;
    this.closed = false;
    this.open();
  }

  get connected() {
    return this.socket !== null && this.socket.readyState === WebSocket.OPEN;
  }

  open() {
    const socket = new WebSocket(this.url);
    this.socket = socket;
    socket.onopen = () => this.handlers.onOpen();
    socket.onmessage = (event) => {
      const message = JSON.parse(event.data);
      if (message.type === "status") this.handlers.onStatus(message);
      else if (message.type === "error") this.handlers.onError(message.error);
      else this.handlers.onAnswer(message); // serve's answer to a setpoint sent here
    };
    socket.onclose = () => {
      if (this.socket !== socket) return;
      this.socket = null;
      this.handlers.onClose();
      if (!this.closed) setTimeout(() => this.open(), 1000);
    };
  }

  /** Send one setpoint; false if the link is down (nothing is sent later). */
  send(message) {
    if (!this.connected) return false;
    this.socket.send(JSON.stringify(message));
    return true;
  }

  /** Turn at `dps` (°/s about x, y, z of `frame`); it lapses unless repeated. */
  rate(dps, frame) {
    return this.send({ type: "rate", rate_dps: dps, frame });
  }

  /** Brake every joint; behind any rate sent before it on the same channel. */
  stop() {
    return this.send({ type: "stop" });
  }

  close() {
    this.closed = true;
    if (this.socket) this.socket.close();
  }
}
