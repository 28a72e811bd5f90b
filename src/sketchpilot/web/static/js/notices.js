// Error, warning and info messages shown to the user (never silence).

const MAX_SHOWN = 4;

export class Notices {
  constructor(element) {
    this.element = element;
    this.lastText = new Map();
  }

  // level: "info" | "warning" | "error". A text shown again under the same key updates
  // the one message (and its level, unless keepLevel) instead of adding a second.
  show(level, text, { ttlMs = 6000, key = text, keepLevel = false } = {}) {
    const existing = this.lastText.get(key);
    if (existing && existing.isConnected) {
      existing.textContent = text;
      if (!keepLevel) existing.className = `message ${level}`;
      clearTimeout(existing.timer);
      existing.timer = setTimeout(() => existing.remove(), ttlMs);
      return;
    }
    const item = document.createElement("div");
    item.className = `message ${level}`;
    item.textContent = text;
    item.timer = setTimeout(() => item.remove(), ttlMs);
    this.element.prepend(item);
    this.lastText.set(key, item);
    while (this.element.children.length > MAX_SHOWN) {
      this.element.lastElementChild.remove();
    }
  }
}
