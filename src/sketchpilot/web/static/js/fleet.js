// The fleet list: every drone the ground station found, its video, its safety buttons.
// Messages: {type: "fleet", drones: [...]} from /fleet/ws; we send
// {type: "fleet_button", drone: NAME or "*", action: "stop" | "land" | "emergency"}.

import { EMERGENCY_HOLD_MS } from "./buttons.js";
import { Notices } from "./notices.js";

if (new URLSearchParams(location.search).has("token")) {
  history.replaceState(null, "", location.pathname);
}

const grid = document.getElementById("fleet-grid");
const empty = document.getElementById("fleet-empty");
const count = document.getElementById("fleet-count");
const linkField = document.getElementById("fleet-link");
const notices = new Notices(document.getElementById("messages"));
const tiles = new Map();
let ws = null;
let retryMs = 250;

function send(drone, action) {
  if (!ws || ws.readyState !== WebSocket.OPEN) {
    notices.show("error", "Not connected to the ground station: the drones cannot hear you.");
    return;
  }
  ws.send(JSON.stringify({ type: "fleet_button", drone, action }));
}

function button(label, className, title) {
  const b = document.createElement("button");
  b.type = "button";
  b.className = `btn btn-small ${className}`;
  b.textContent = label;
  b.title = title;
  return b;
}

// Emergency cuts the motors: as on the drone's page, only a held press sends it.
function holdToSend(b, onHeld) {
  let timer = null;
  b.addEventListener("pointerdown", (event) => {
    event.preventDefault();
    timer = setTimeout(() => { timer = null; onHeld(); }, EMERGENCY_HOLD_MS);
  });
  for (const type of ["pointerup", "pointercancel", "pointerleave"]) {
    b.addEventListener(type, () => { if (timer !== null) clearTimeout(timer); timer = null; });
  }
}

function field(parent, label, cls) {
  const span = document.createElement("span");
  const b = document.createElement("b");
  b.textContent = `${label} `;
  const value = document.createElement("span");
  if (cls) value.className = cls;
  span.append(b, value);
  parent.append(span);
  return value;
}

function makeTile(name) {
  const tile = document.createElement("article");
  tile.className = "drone-tile";
  tile.dataset.drone = name;
  const title = document.createElement("h2");
  const nameSpan = document.createElement("span");
  nameSpan.textContent = name;
  const kind = document.createElement("span");
  kind.className = "kind";
  title.append(nameSpan, kind);
  const img = document.createElement("img");
  img.alt = `Live camera of ${name}`;
  img.src = `d/${encodeURIComponent(name)}/video.mjpg`;
  const facts = document.createElement("div");
  facts.className = "facts";
  const parts = {
    kind,
    state: field(facts, "State", "state"),
    battery: field(facts, "Battery", "battery"),
    mode: field(facts, "Mode", "mode"),
    pilot: field(facts, "Pilot", "pilot"),
    link: field(facts, "Link", "link"),
  };
  const actions = document.createElement("div");
  actions.className = "actions";
  const fly = document.createElement("a");
  fly.className = "btn btn-small btn-go-color";
  fly.href = `d/${encodeURIComponent(name)}/`;
  fly.textContent = "Fly";
  fly.title = `Open ${name}'s page: pads, selection, orbit, photos`;
  const stop = button("Stop", "btn-stop", "Hover now");
  stop.addEventListener("click", () => send(name, "stop"));
  const land = button("Land", "", "Land now");
  land.addEventListener("click", () => send(name, "land"));
  const emergency = button("Hold for emergency", "btn-emergency", "Press and hold: motors off at once");
  holdToSend(emergency, () => send(name, "emergency"));
  actions.append(fly, stop, land, emergency);
  tile.append(title, img, facts, actions);
  grid.append(tile);
  return { tile, img, parts, lost: false };
}

function render(drones) {
  count.textContent = String(drones.length);
  empty.hidden = drones.length > 0;
  for (const d of drones) {
    const t = tiles.get(d.name) ?? makeTile(d.name);
    tiles.set(d.name, t);
    const lost = d.link === "link lost";
    t.tile.classList.toggle("link-lost", lost);
    t.parts.kind.textContent = d.kind ?? "";
    t.parts.state.textContent = d.drone_state ?? "–";
    t.parts.battery.textContent = d.battery_pct == null ? "–" : `${Math.round(d.battery_pct)}%`;
    t.parts.mode.textContent = d.mode ?? "–";
    t.parts.pilot.textContent = d.pilot ?? "nobody";
    t.parts.link.textContent = d.link;
    t.parts.link.className = `link ${lost ? "lost" : d.link === "ok" ? "ok" : ""}`;
    if (t.lost && !lost) {
      // Back again: the old video stream ended with the node; open a new one.
      t.img.src = `d/${encodeURIComponent(d.name)}/video.mjpg?t=${Date.now()}`;
    }
    t.lost = lost;
  }
}

function connect() {
  const url = new URL("fleet/ws", location.href);
  url.protocol = location.protocol === "https:" ? "wss:" : "ws:";
  url.search = "";
  ws = new WebSocket(url);
  ws.addEventListener("open", () => {
    retryMs = 250;
    linkField.textContent = "connected";
    linkField.className = "quality good";
  });
  ws.addEventListener("message", (event) => {
    let msg;
    try { msg = JSON.parse(event.data); } catch { return; }
    if (msg.type === "fleet") render(msg.drones);
    else if (msg.type === "event") notices.show(msg.level, msg.text, { key: msg.text });
  });
  ws.addEventListener("close", () => {
    linkField.textContent = "offline";
    linkField.className = "quality offline";
    setTimeout(connect, retryMs);
    retryMs = Math.min(retryMs * 2, 4000);
  });
}

document.getElementById("btn-stop-all").addEventListener("click", () => send("*", "stop"));
connect();
window.sketchpilotFleet = { tiles };
