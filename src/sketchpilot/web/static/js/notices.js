// Error, warning and info messages shown to the user (never silence).

const MAX_SHOWN = 4;
// How long a state warning stays once the state no longer lists it.
const STATE_LINGER_MS = 1500;

// One message per kind of text: the same text with other numbers in it (a countdown, a
// photo count) updates the message instead of adding another.
export function noticeKey(text) {
  return text.replace(/\d+(\.\d+)?/g, "#");
}

export class Notices {
  constructor(element) {
    this.element = element;
    this.lastText = new Map();
    // The keys of the messages that show the state's warnings now.
    this.stateKeys = new Set();
  }

  // level: "info" | "warning" | "error". A text shown again under the same key updates
  // the one message (and its level, unless keepLevel) instead of adding a second.
  // ttlMs: how long it stays (null: until removed).
  show(level, text, { ttlMs = 6000, key = noticeKey(text), keepLevel = false } = {}) {
    const existing = this.lastText.get(key);
    if (existing && existing.isConnected) {
      existing.textContent = text;
      if (!keepLevel) existing.className = `message ${level}`;
      this.expire(existing, ttlMs);
      return;
    }
    const item = document.createElement("div");
    item.className = `message ${level}`;
    item.textContent = text;
    this.expire(item, ttlMs);
    this.element.prepend(item);
    this.lastText.set(key, item);
    while (this.element.children.length > MAX_SHOWN) {
      this.element.lastElementChild.remove();
    }
  }

  expire(item, ttlMs) {
    clearTimeout(item.timer);
    item.timer = ttlMs === null ? null : setTimeout(() => item.remove(), ttlMs);
  }

  // The state's warnings: each stays while the state lists it and goes soon after it
  // does not (STATE_LINGER_MS, so that a warning the state lists on and off, as the
  // distance guard's, does not flicker); a message an event showed first keeps the
  // event's level.
  showState(texts) {
    const keys = new Set();
    for (const text of texts) {
      const key = noticeKey(text);
      keys.add(key);
      this.show("warning", text, { key, keepLevel: true, ttlMs: null });
    }
    for (const key of this.stateKeys) {
      const item = this.lastText.get(key);
      if (!keys.has(key) && item) this.expire(item, STATE_LINGER_MS);
    }
    this.stateKeys = keys;
  }
}
