// The camera view: the MJPEG <img>, and the canvas over it where the user selects a
// target (drag a box, or circle the object) and where the tracked box is drawn.

import { fitCanvas, pointerPosition } from "./canvas.js";
import { messages } from "./socket.js";

// A path this many times longer than its bounding box's diagonal is a circle stroke
// (its enclosing box is sent); anything straighter is a box dragged corner to corner.
const CIRCLE_RATIO = 1.6;
const MIN_SELECTION_PX = 8;
const TRACK_STALE_MS = 1000;

export class CameraView {
  // link.send(message); camera size comes from the hello message (setImageSize).
  constructor(canvas, img, link, onHint) {
    this.canvas = canvas;
    this.img = img;
    this.link = link;
    this.onHint = onHint;
    this.imageWidth = 640;
    this.imageHeight = 360;
    this.path = null;
    this.pointerId = null;
    this.track = null;
    this.trackAtMs = 0;
    this.staleTimer = null;
    this.target = null;
    this.ctx = fitCanvas(canvas, () => this.draw());
    canvas.addEventListener("pointerdown", (e) => this.down(e));
    canvas.addEventListener("pointermove", (e) => this.move(e));
    canvas.addEventListener("pointerup", (e) => this.up(e));
    canvas.addEventListener("pointercancel", () => this.cancel());
    this.watchStream();
  }

  setImageSize(width, height) {
    this.imageWidth = width;
    this.imageHeight = height;
    this.canvas.parentElement.style.aspectRatio = `${width} / ${height}`;
  }

  // A broken stream (server restart, network drop) is retried, never left broken.
  watchStream() {
    this.img.addEventListener("error", () => {
      setTimeout(() => {
        this.img.src = `video.mjpg?t=${Date.now()}`;
      }, 1000);
    });
  }

  toImage(p) {
    return [
      (p.x / p.width) * this.imageWidth,
      (p.y / p.height) * this.imageHeight,
    ];
  }

  down(event) {
    if (this.pointerId !== null || event.button > 0) return;
    event.preventDefault();
    this.canvas.setPointerCapture(event.pointerId);
    this.pointerId = event.pointerId;
    this.path = [this.toImage(pointerPosition(event, this.canvas))];
    this.onHint(false);
    this.draw();
  }

  move(event) {
    if (event.pointerId !== this.pointerId) return;
    const point = this.toImage(pointerPosition(event, this.canvas));
    const clamp = (v, hi) => Math.max(0, Math.min(hi, v));
    this.path.push([clamp(point[0], this.imageWidth), clamp(point[1], this.imageHeight)]);
    if (this.path.length > 2000) this.path.splice(1, 1);
    this.draw();
  }

  up(event) {
    if (event.pointerId !== this.pointerId) return;
    const path = this.path;
    this.cancel();
    const selection = selectionFromPath(path);
    if (selection === null) return;
    this.link.send(selection);
  }

  cancel() {
    this.pointerId = null;
    this.path = null;
    this.draw();
  }

  setTrack(overlay) {
    this.track = overlay;
    this.trackAtMs = performance.now();
    this.draw();
    // When no newer result comes (the target was let go, the video stopped), the box
    // goes stale: draw again then, so that it does not stay on the video.
    clearTimeout(this.staleTimer);
    this.staleTimer = setTimeout(() => this.draw(), TRACK_STALE_MS + 20);
  }

  setTarget(boxPx) {
    const same = JSON.stringify(boxPx) === JSON.stringify(this.target);
    this.target = boxPx;
    if (!same) this.draw();
  }

  draw() {
    const ctx = this.ctx;
    const w = this.canvas.clientWidth;
    const h = this.canvas.clientHeight;
    const sx = w / this.imageWidth;
    const sy = h / this.imageHeight;
    ctx.clearRect(0, 0, w, h);
    if (this.target && !this.trackFresh()) {
      const [x, y, bw, bh] = this.target;
      ctx.setLineDash([6, 4]);
      ctx.strokeStyle = "rgba(79,179,255,0.9)";
      ctx.lineWidth = 2;
      ctx.strokeRect(x * sx, y * sy, bw * sx, bh * sy);
      ctx.setLineDash([]);
    }
    if (this.trackFresh()) {
      const { box_px: [x, y, bw, bh], psr, ok, held } = this.track;
      // held: still followed, but no photo is kept (the target does not look as it did).
      ctx.strokeStyle = ok ? "#3ccf7a" : held ? "#c9d43a" : "#ffb020";
      ctx.lineWidth = 3;
      ctx.strokeRect(x * sx, y * sy, bw * sx, bh * sy);
      ctx.fillStyle = ctx.strokeStyle;
      ctx.font = "600 12px system-ui, sans-serif";
      const label = ok ? "tracking" : held ? "holding, no photos" : "lost";
      ctx.fillText(`${label} · PSR ${psr.toFixed(1)}`, x * sx, Math.max(12, y * sy - 5));
    }
    if (this.path && this.path.length > 1) {
      ctx.strokeStyle = "#fff";
      ctx.lineWidth = 2;
      ctx.beginPath();
      if (isCircle(this.path)) {
        this.path.forEach(([x, y], i) => (i ? ctx.lineTo(x * sx, y * sy) : ctx.moveTo(x * sx, y * sy)));
      } else {
        const [x0, y0] = this.path[0];
        const [x1, y1] = this.path[this.path.length - 1];
        ctx.rect(x0 * sx, y0 * sy, (x1 - x0) * sx, (y1 - y0) * sy);
      }
      ctx.stroke();
    }
  }

  trackFresh() {
    return this.track !== null && performance.now() - this.trackAtMs < TRACK_STALE_MS;
  }
}

function bounds(path) {
  const xs = path.map((p) => p[0]);
  const ys = path.map((p) => p[1]);
  return [Math.min(...xs), Math.min(...ys), Math.max(...xs), Math.max(...ys)];
}

function isCircle(path) {
  const [x0, y0, x1, y1] = bounds(path);
  const diagonal = Math.hypot(x1 - x0, y1 - y0);
  let length = 0;
  for (let i = 1; i < path.length; i++) {
    length += Math.hypot(path[i][0] - path[i - 1][0], path[i][1] - path[i - 1][1]);
  }
  return diagonal > 0 && length > CIRCLE_RATIO * diagonal;
}

// The target message for a finished selection stroke, or null if it is too small.
export function selectionFromPath(path) {
  if (!path || path.length < 2) return null;
  const [x0, y0, x1, y1] = bounds(path);
  if (x1 - x0 < MIN_SELECTION_PX || y1 - y0 < MIN_SELECTION_PX) return null;
  if (isCircle(path) && path.length >= 3) {
    const round = (v) => Math.round(v * 10) / 10;
    return messages.targetPoints(path.map(([x, y]) => [round(x), round(y)]));
  }
  const [ax, ay] = path[0];
  const [bx, by] = path[path.length - 1];
  const box = [Math.min(ax, bx), Math.min(ay, by), Math.abs(bx - ax), Math.abs(by - ay)];
  if (box[2] < MIN_SELECTION_PX || box[3] < MIN_SELECTION_PX) return null;
  return messages.targetBox(box);
}
