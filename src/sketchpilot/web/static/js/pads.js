// The three sketch pads: Pointer Events in, stroke messages out, drawn feedback.
//
// While a finger (or mouse, or pen) is down the pad sends the stroke from its first
// point to the latest, on every move (at most ~30 a second) and at least 10 times a
// second while held still: the server's dead man hovers the drone when a held stroke
// stops being refreshed for 300 ms. Lifting the finger sends "end": the drone hovers.
// Only "start" opens a stroke on the server: once a stop or the dead man ended it, its
// moves are refused, so the page ends the stroke (finish) and waits for a new touch.

import { arrow, fitCanvas, pointerPosition } from "./canvas.js";
import { DEFAULT_DEAD_ZONE, DIRECTIONS, strokeCommand } from "./sketch.js";
import { messages } from "./socket.js";

const RESEND_MS = 100;
const MIN_SEND_GAP_MS = 33;
const DIRECTION_NAMES = [
  "Right", "Forward-right", "Forward", "Forward-left",
  "Left", "Back-left", "Back", "Back-right",
];

export class SketchPad {
  // pad: "translate" | "yaw" | "altitude". link.send(message); settings.speedLimit();
  // settings.lockedBy(): the name of another pilot, or null.
  constructor(canvas, pad, link, settings) {
    this.canvas = canvas;
    this.pad = pad;
    this.link = link;
    this.settings = settings;
    this.pointerId = null;
    this.start = null;
    this.current = null;
    this.lastSentMs = 0;
    this.timer = null;
    this.ctx = fitCanvas(canvas, () => this.draw());
    canvas.addEventListener("pointerdown", (e) => this.down(e));
    canvas.addEventListener("pointermove", (e) => this.move(e));
    for (const type of ["pointerup", "pointercancel", "lostpointercapture"]) {
      canvas.addEventListener(type, (e) => this.up(e));
    }
    canvas.addEventListener("contextmenu", (e) => e.preventDefault());
  }

  get active() {
    return this.pointerId !== null;
  }

  point(event) {
    const p = pointerPosition(event, this.canvas);
    return [p.u, p.v];
  }

  down(event) {
    if (this.active || event.button > 0) return;
    event.preventDefault();
    this.canvas.setPointerCapture(event.pointerId);
    this.pointerId = event.pointerId;
    this.start = this.point(event);
    this.current = this.start;
    this.send("start");
    this.timer = setInterval(() => this.send("move"), RESEND_MS);
    this.canvas.classList.add("active");
    this.draw();
  }

  move(event) {
    if (event.pointerId !== this.pointerId) return;
    this.current = this.point(event);
    if (performance.now() - this.lastSentMs >= MIN_SEND_GAP_MS) this.send("move");
    this.draw();
  }

  up(event) {
    if (event.pointerId !== this.pointerId) return;
    this.finish();
  }

  // Ends the stroke (finger lifted, tab hidden, link lost): the drone hovers.
  finish() {
    if (!this.active) return;
    clearInterval(this.timer);
    this.timer = null;
    if (this.canvas.hasPointerCapture(this.pointerId)) {
      this.canvas.releasePointerCapture(this.pointerId);
    }
    this.pointerId = null;
    this.link.send(messages.stroke(this.pad, "end", []));
    this.start = this.current = null;
    this.canvas.classList.remove("active");
    this.draw();
  }

  send(phase) {
    const clamp = (v) => Math.max(-9.9, Math.min(9.9, v));
    const points = [this.start, this.current].map(([x, y]) => [clamp(x), clamp(y)]);
    this.link.send(messages.stroke(this.pad, phase, points));
    this.lastSentMs = performance.now();
  }

  command() {
    if (!this.active) return null;
    try {
      return strokeCommand(this.pad, this.start, this.current, this.settings.speedLimit());
    } catch {
      return null;
    }
  }

  draw() {
    const ctx = this.ctx;
    const w = this.canvas.clientWidth;
    const h = this.canvas.clientHeight;
    ctx.clearRect(0, 0, w, h);
    this.drawGuide(ctx, w, h);
    const cmd = this.command();
    const locked = this.settings.lockedBy();
    this.canvas.classList.toggle("locked", Boolean(locked));
    if (locked && !this.active) {
      ctx.fillStyle = "rgba(255,176,32,0.9)";
      ctx.font = "600 12px system-ui, sans-serif";
      ctx.textAlign = "center";
      ctx.fillText(`${locked} is piloting`, w / 2, h / 2 + 4);
    }
    if (!cmd) return;
    const [sx, sy] = [this.start[0] * w, this.start[1] * h];
    const [cx, cy] = [this.current[0] * w, this.current[1] * h];
    // The raw stroke, thin.
    ctx.strokeStyle = "rgba(255,255,255,0.55)";
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.moveTo(sx, sy);
    ctx.lineTo(cx, cy);
    ctx.stroke();
    ctx.fillStyle = "#fff";
    ctx.beginPath();
    ctx.arc(sx, sy, 4, 0, 2 * Math.PI);
    ctx.fill();
    // What the drone is told: the snapped direction, as long as the speed.
    const speed = Math.max(Math.abs(cmd.roll), Math.abs(cmd.pitch)) > 0
      ? Math.hypot(cmd.roll, cmd.pitch)
      : Math.abs(cmd.vz) + Math.abs(cmd.yaw_rate);
    ctx.strokeStyle = "#4fb3ff";
    ctx.fillStyle = "#4fb3ff";
    ctx.lineWidth = 5;
    let label = "Hover";
    if (this.pad === "translate" && cmd.direction !== null) {
      const [right, up] = DIRECTIONS[cmd.direction];
      const size = Math.min(w, h);
      arrow(ctx, sx, sy, sx + right * speed * size, sy - up * speed * size, 14);
      label = `${DIRECTION_NAMES[cmd.direction]} ${Math.round(speed * 100)}%`;
    } else if (this.pad === "yaw" && cmd.yaw_rate !== 0) {
      const sign = cmd.yaw_rate < 0 ? 1 : -1;
      arrow(ctx, sx, h / 2, sx + sign * speed * w, h / 2, 12);
      label = `Turn ${sign > 0 ? "right" : "left"} ${Math.round(speed * 100)}%`;
    } else if (this.pad === "altitude" && cmd.vz !== 0) {
      const sign = cmd.vz > 0 ? -1 : 1;
      arrow(ctx, w / 2, sy, w / 2, sy + sign * speed * h, 12);
      label = `${sign < 0 ? "Up" : "Down"} ${Math.round(speed * 100)}%`;
    }
    ctx.fillStyle = "#e8eef4";
    ctx.font = "600 12px system-ui, sans-serif";
    ctx.textAlign = "left";
    if (this.pad === "altitude") {
      ctx.save();
      ctx.translate(w / 2 + 4, h - 8);
      ctx.rotate(-Math.PI / 2);
      ctx.fillText(label, 0, 0);
      ctx.restore();
    } else {
      ctx.fillText(label, 8, 16);
    }
  }

  drawGuide(ctx, w, h) {
    ctx.strokeStyle = "rgba(147,163,179,0.25)";
    ctx.fillStyle = "rgba(147,163,179,0.45)";
    ctx.lineWidth = 1;
    if (this.pad === "translate") {
      const r = Math.min(w, h) * 0.42;
      for (const [right, up] of DIRECTIONS) {
        ctx.beginPath();
        ctx.moveTo(w / 2 + right * r * 0.25, h / 2 - up * r * 0.25);
        ctx.lineTo(w / 2 + right * r, h / 2 - up * r);
        ctx.stroke();
      }
      ctx.beginPath();
      ctx.arc(w / 2, h / 2, DEFAULT_DEAD_ZONE * Math.min(w, h), 0, 2 * Math.PI);
      ctx.stroke();
      ctx.font = "11px system-ui, sans-serif";
      ctx.textAlign = "center";
      ctx.fillText("forward", w / 2, 14);
      ctx.fillText("back", w / 2, h - 6);
      ctx.save();
      ctx.translate(12, h / 2);
      ctx.rotate(-Math.PI / 2);
      ctx.fillText("left", 0, 0);
      ctx.restore();
      ctx.save();
      ctx.translate(w - 12, h / 2);
      ctx.rotate(Math.PI / 2);
      ctx.fillText("right", 0, 0);
      ctx.restore();
    } else if (this.pad === "yaw") {
      ctx.beginPath();
      ctx.moveTo(w / 2, 8);
      ctx.lineTo(w / 2, h - 8);
      ctx.stroke();
      ctx.font = "16px system-ui, sans-serif";
      ctx.textAlign = "center";
      ctx.fillText("⟲", 16, h / 2 + 6);
      ctx.fillText("⟳", w - 16, h / 2 + 6);
    } else {
      ctx.beginPath();
      ctx.moveTo(8, h / 2);
      ctx.lineTo(w - 8, h / 2);
      ctx.stroke();
      ctx.font = "14px system-ui, sans-serif";
      ctx.textAlign = "center";
      ctx.fillText("▲", w / 2, 18);
      ctx.fillText("▼", w / 2, h - 8);
    }
  }
}
