// Canvas helpers: keep a canvas's pixel size matched to its CSS size.

// Resizes the canvas's backing store to its displayed size times the device pixel
// ratio and calls redraw() after every change. Returns the 2D context.
export function fitCanvas(canvas, redraw) {
  const ctx = canvas.getContext("2d");
  const fit = () => {
    const ratio = window.devicePixelRatio || 1;
    const width = Math.max(1, Math.round(canvas.clientWidth * ratio));
    const height = Math.max(1, Math.round(canvas.clientHeight * ratio));
    if (canvas.width !== width || canvas.height !== height) {
      canvas.width = width;
      canvas.height = height;
    }
    ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
    redraw();
  };
  // The observer also fires once right away, after the caller has kept the context.
  new ResizeObserver(fit).observe(canvas);
  return ctx;
}

// The pointer event's position relative to the element, in CSS pixels and as a
// fraction of the element's size.
export function pointerPosition(event, element) {
  const rect = element.getBoundingClientRect();
  const x = event.clientX - rect.left;
  const y = event.clientY - rect.top;
  return {
    x, y,
    u: rect.width > 0 ? x / rect.width : 0,
    v: rect.height > 0 ? y / rect.height : 0,
    width: rect.width,
    height: rect.height,
  };
}

export function arrow(ctx, x0, y0, x1, y1, head) {
  const angle = Math.atan2(y1 - y0, x1 - x0);
  ctx.beginPath();
  ctx.moveTo(x0, y0);
  ctx.lineTo(x1, y1);
  ctx.stroke();
  ctx.beginPath();
  ctx.moveTo(x1, y1);
  ctx.lineTo(x1 - head * Math.cos(angle - 0.5), y1 - head * Math.sin(angle - 0.5));
  ctx.lineTo(x1 - head * Math.cos(angle + 0.5), y1 - head * Math.sin(angle + 0.5));
  ctx.closePath();
  ctx.fill();
}
