// Orbit and dataset collection: buttons that exist only while a target is tracked, the
// orbit's settings (size in photo, radius) and its progress (degrees flown, view coverage).

import { messages } from "./socket.js";

// From this view coverage on, the object counts as photographed all round (as the server says).
const ALL_ROUND = 0.9;

const PHASES = {
  framing: "Framing the object",
  circling: "Circling",
  searching: "Searching for the object",
};

// The orbit's progress line, from the state message's orbit and collection fields;
// stopped: the state's stop latch (the orbit waits for Go, nothing of it flies), and
// grounded: the drone is on the ground (after a landing the take-off resumes it).
export function orbitProgressText(orbit, collection, stopped = false, grounded = false) {
  const parts = [];
  if (orbit) {
    let phase = PHASES[orbit.phase] ?? orbit.phase;
    if (stopped) {
      phase = grounded ? "On the ground: Take off resumes the orbit" : "Stopped: Go resumes the orbit";
    } else if (orbit.phase === "searching" && orbit.search_left_s !== null) {
      phase += ` (${Math.ceil(orbit.search_left_s)} s left)`;
    }
    parts.push(phase);
    const of = orbit.angle_deg === null ? "" : ` of ${Math.round(orbit.angle_deg)}°`;
    parts.push(`${Math.round(orbit.turned_deg)}°${of} flown`);
    if (orbit.radius_m !== null) parts.push(`radius ${orbit.radius_m.toFixed(1)} m`);
  }
  if (collection && (collection.active || collection.images_kept > 0)) {
    parts.push(`view coverage ${Math.round(collection.coverage * 100)}%`);
    if (collection.coverage >= ALL_ROUND) parts.push("photographed all round ✓");
  }
  return parts.join(" · ");
}

export function wireAssist(link, notices) {
  const orbit = document.getElementById("btn-orbit");
  const direction = document.getElementById("orbit-direction");
  const framing = document.getElementById("orbit-framing");
  const framingValue = document.getElementById("orbit-framing-value");
  const radius = document.getElementById("orbit-radius");
  const collect = document.getElementById("btn-collect");
  const label = document.getElementById("collect-label");
  const status = document.getElementById("collect-status");
  const progress = document.getElementById("orbit-progress");
  const turned = document.getElementById("orbit-turned");
  const progressText = document.getElementById("orbit-text");
  let state = null;
  let lastOrbit = null;

  const send = (message) => {
    if (!link.send(message)) notices.show("error", "Not connected to the server.");
  };

  const showFraming = () => { framingValue.textContent = `${Math.round(Number(framing.value) * 100)}%`; };
  framing.addEventListener("input", showFraming);
  showFraming();

  orbit.addEventListener("click", () => {
    if (state?.mode === "ORBIT" || state?.orbit) {
      send(messages.orbit("stop"));
      return;
    }
    const fields = { direction: direction.value, framing_frac: Number(framing.value) };
    if (radius.value.trim() !== "") {
      const metres = Number(radius.value);
      if (!Number.isFinite(metres) || metres <= 0) {
        notices.show("warning", "The radius is a distance in metres (for example 1.0), or empty for auto.");
        radius.focus();
        return;
      }
      fields.radius_m = metres;
    }
    send(messages.orbit("start", fields));
  });

  collect.addEventListener("click", () => {
    if (state?.collection?.active) {
      send(messages.collect("stop"));
      return;
    }
    const text = label.value.trim();
    if (!text) {
      notices.show("warning", "Type what the object is first (for example: soccer ball).");
      label.focus();
      return;
    }
    send(messages.collect("start", { label: text }));
  });

  return (next) => {
    state = next;
    const tracking = next.mode === "TRACKING" || next.mode === "ORBIT";
    const orbiting = next.mode === "ORBIT" || Boolean(next.orbit);
    orbit.disabled = !tracking && !orbiting;
    orbit.textContent = orbiting ? "Stop orbit" : "Orbit";
    orbit.classList.toggle("on", orbiting);
    const collection = next.collection;
    collect.disabled = collection === null;
    const active = Boolean(collection?.active);
    collect.textContent = active ? "Stop collecting" : "Collect photos";
    collect.classList.toggle("on", active);
    label.disabled = active;
    status.textContent = collection && (active || collection.images_kept > 0)
      ? `${collection.images_kept} photos kept · ${collection.images_rejected} rejected`
      : "";
    // The last orbit's progress stays shown after it ends, with the coverage it reached.
    if (next.orbit) lastOrbit = next.orbit;
    const shown = next.orbit ?? lastOrbit;
    const airborne = ["taking_off", "flying", "hovering"].includes(next.drone_state);
    const text = orbitProgressText(next.orbit, collection, next.stopped, !airborne);
    progress.hidden = text === "" && shown === null;
    turned.hidden = shown === null; // coverage alone, before any orbit: no empty bar
    turned.max = shown?.angle_deg ?? 360;
    turned.value = Math.min(shown?.turned_deg ?? 0, turned.max);
    progressText.textContent = text || (shown ? `${Math.round(shown.turned_deg)}° flown` : "");
    progress.classList.toggle("searching", !next.stopped && next.orbit?.phase === "searching");
    progress.classList.toggle("all-round", (collection?.coverage ?? 0) >= ALL_ROUND);
  };
}
