// The page's entry point: connect, and wire the modules together.

import { wireAssist } from "./assist.js";
import { wireButtons } from "./buttons.js";
import { CameraView } from "./camera.js";
import { Gallery } from "./gallery.js";
import { Notices } from "./notices.js";
import { SketchPad } from "./pads.js";
import { Connection, messages } from "./socket.js";
import { renderStatus } from "./status.js";

// The token has set its cookie: keep it out of the address bar and the history.
if (new URLSearchParams(location.search).has("token")) {
  history.replaceState(null, "", location.pathname);
}

const page = {
  you: null,
  state: null,
  speedLimit: 0.5,
};

const notices = new Notices(document.getElementById("messages"));
const pads = [];

const link = new Connection({
  onMessage: (msg) => handle(msg),
  onStatus: (open) => {
    if (!open) {
      for (const pad of pads) pad.finish();
      notices.showState([]); // the state's warnings are not known any more
      notices.show("error", "Connection to the server lost: reconnecting…", { key: "link" });
      checkToken();
    } else {
      notices.show("info", "Connected.", { key: "link", ttlMs: 2000 });
    }
    if (page.state) renderStatus(page.state, link, page.you);
  },
});

// After a restart the server has a new token: say so rather than retry in silence.
let tokenWarned = false;
async function checkToken() {
  if (tokenWarned) return;
  try {
    const response = await fetch("api/state", { cache: "no-store" });
    if (response.status === 401) {
      tokenWarned = true;
      notices.show(
        "error",
        "This page's access token is no longer valid (did the server restart?): " +
          "open the new link that sketchpilot serve printed.",
        { key: "token", ttlMs: 600000 },
      );
    }
  } catch {
    // The server is down: the reconnect loop goes on.
  }
}

const lockedBy = () => {
  const pilot = page.state?.pilot;
  if (!pilot || !page.you || pilot.client_id === page.you.client_id) return null;
  return pilot.name;
};

for (const name of ["translate", "yaw", "altitude"]) {
  const canvas = document.getElementById(`pad-${name}`);
  pads.push(new SketchPad(canvas, name, link, { speedLimit: () => page.speedLimit, lockedBy }));
}

const hint = document.getElementById("camera-hint");
const camera = new CameraView(
  document.getElementById("camera"),
  document.getElementById("video"),
  link,
  (show) => { hint.hidden = !show; },
);

wireButtons(link, notices);
const renderAssist = wireAssist(link, notices);
const gallery = new Gallery(document.getElementById("gallery"));

const slider = document.getElementById("speed-limit");
const sliderValue = document.getElementById("speed-value");
// While the slider moves, at most 10 updates a second (the final value always goes).
let sliderSentMs = 0;
const sendSpeedLimit = (force) => {
  page.speedLimit = Number(slider.value);
  sliderValue.textContent = `${Math.round(page.speedLimit * 100)}%`;
  if (!force && performance.now() - sliderSentMs < 100) return;
  sliderSentMs = performance.now();
  link.send(messages.settings({ speed_limit: page.speedLimit }));
};
slider.addEventListener("input", () => sendSpeedLimit(false));
slider.addEventListener("change", () => sendSpeedLimit(true));

// Your name, as the others see it ("Ada is piloting"); kept for the next visit.
const NAME_KEY = "sketchpilot-name";
const nameInput = document.getElementById("your-name");
nameInput.addEventListener("change", () => {
  const name = nameInput.value.trim();
  if (!name) return;
  localStorage.setItem(NAME_KEY, name);
  link.send(messages.settings({ name }));
});

// A hidden tab cannot lift its finger: end every stroke (the server's dead man would
// hover the drone within 300 ms anyway).
document.addEventListener("visibilitychange", () => {
  if (document.hidden) for (const pad of pads) pad.finish();
});
window.addEventListener("blur", () => { for (const pad of pads) pad.finish(); });

const STROKE_ENDERS = new Set(["stop", "land", "emergency", "stroke_closed"]);
// The events that say who pressed a safety button.
const PRESSES = new Set(["stop", "land", "emergency"]);

function handle(msg) {
  switch (msg.type) {
    case "hello": {
      page.you = msg.you;
      camera.setImageSize(msg.camera_width_px, msg.camera_height_px);
      const saved = localStorage.getItem(NAME_KEY);
      if (saved) {
        nameInput.value = saved;
        link.send(messages.settings({ name: saved }));
      } else {
        nameInput.placeholder = msg.you.name;
      }
      break;
    }
    case "state": {
      const before = page.state;
      page.state = msg;
      if (document.activeElement !== slider && Number(slider.value) !== msg.speed_limit) {
        slider.value = String(msg.speed_limit);
        sliderValue.textContent = `${Math.round(msg.speed_limit * 100)}%`;
      }
      page.speedLimit = msg.speed_limit;
      renderStatus(msg, link, page.you);
      renderAssist(msg);
      gallery.update(msg);
      camera.setTarget(msg.target_box_px);
      if (!before || (before.pilot?.client_id ?? null) !== (msg.pilot?.client_id ?? null)) {
        for (const pad of pads) pad.draw();
      }
      // A one-off notice (an orbit's end) comes as an event and among the warnings for a
      // while: one message, at the event's level.
      notices.showState(msg.warnings);
      break;
    }
    case "overlay":
      camera.setTrack(msg);
      break;
    case "event": {
      // A stop (from anyone) ends every held stroke for good, and so does the server
      // refusing a move (the dead man expired it): the finger must lift and start again.
      if (STROKE_ENDERS.has(msg.code)) for (const pad of pads) pad.finish();
      // Who pressed what stays one message each ("Guest 1 pressed stop." and "Guest 2
      // pressed stop." are two people); other texts with new numbers update theirs (no
      // key given: the text less its numbers).
      const key = msg.code === "pilot_busy" ? "busy" : PRESSES.has(msg.code) ? msg.text : undefined;
      notices.show(msg.level, msg.text, { key });
      break;
    }
    default:
      break;
  }
}

link.connect();
window.sketchpilot = { page, link };
