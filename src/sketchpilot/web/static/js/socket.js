// The WebSocket link to the server, and the messages of web/messages.py, field for field.

export const messages = {
  // points: [[x, y], ...] pad-normalised (x / width, y / height), y down.
  stroke: (pad, phase, points) => ({ type: "stroke", pad, phase, points }),
  button: (action) => ({ type: "button", action }),
  // box_px: [x, y, w, h] in camera-image pixels.
  targetBox: (box_px) => ({ type: "target", box_px }),
  // points_px: [[x, y], ...] of a circle stroke, in camera-image pixels.
  targetPoints: (points_px) => ({ type: "target", points_px }),
  settings: (fields) => ({ type: "settings", ...fields }),
  ping: (t_ms) => ({ type: "ping", t_ms }),
  // action: "start" | "stop"; fields: speed_deg_s, direction ("left" | "right"), angle_deg,
  // framing_frac (the box's height as a share of the image, 0.05-0.45), radius_m (metres).
  orbit: (action, fields = {}) => ({ type: "orbit", action, ...fields }),
  // action: "start" | "stop"; fields: label (what the object is), name (folder).
  collect: (action, fields = {}) => ({ type: "collect", action, ...fields }),
  // Continuous sticks, each axis in [-1, 1] with Command's signs; all zeros lets go.
  stick: (roll, pitch, vz, yaw_rate) => ({ type: "stick", roll, pitch, vz, yaw_rate }),
};

// Connects to /ws, reconnects after a drop, and calls onMessage(obj) for every message
// and onStatus(open: boolean) when the link opens or closes.
export class Connection {
  constructor({ onMessage, onStatus }) {
    this.onMessage = onMessage;
    this.onStatus = onStatus;
    this.ws = null;
    this.retryMs = 250;
    this.rttMs = null;
    this.pingTimer = null;
  }

  get open() {
    return this.ws !== null && this.ws.readyState === WebSocket.OPEN;
  }

  connect() {
    // Relative to the page: /ws for `serve`, /d/NAME/ws for a fleet's drone.
    const url = new URL("ws", location.href);
    url.protocol = location.protocol === "https:" ? "wss:" : "ws:";
    url.search = "";
    const ws = new WebSocket(url);
    this.ws = ws;
    ws.addEventListener("open", () => {
      this.retryMs = 250;
      this.onStatus(true);
      this.ping();
      this.pingTimer = setInterval(() => this.ping(), 1000);
    });
    ws.addEventListener("message", (event) => {
      let obj;
      try {
        obj = JSON.parse(event.data);
      } catch {
        return;
      }
      if (obj.type === "pong") {
        this.rttMs = performance.now() - obj.t_ms;
      }
      this.onMessage(obj);
    });
    ws.addEventListener("close", () => {
      clearInterval(this.pingTimer);
      this.rttMs = null;
      this.onStatus(false);
      setTimeout(() => this.connect(), this.retryMs);
      this.retryMs = Math.min(this.retryMs * 2, 4000);
    });
  }

  send(message) {
    if (!this.open) return false;
    this.ws.send(JSON.stringify(message));
    return true;
  }

  ping() {
    this.send(messages.ping(performance.now()));
  }
}
