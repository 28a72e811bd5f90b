// Orbit and dataset collection: buttons that exist only while a target is tracked.

import { messages } from "./socket.js";

export function wireAssist(link, notices) {
  const orbit = document.getElementById("btn-orbit");
  const direction = document.getElementById("orbit-direction");
  const collect = document.getElementById("btn-collect");
  const label = document.getElementById("collect-label");
  const status = document.getElementById("collect-status");
  let state = null;

  const send = (message) => {
    if (!link.send(message)) notices.show("error", "Not connected to the server.");
  };

  orbit.addEventListener("click", () => {
    const orbiting = state?.mode === "ORBIT";
    send(orbiting
      ? messages.orbit("stop")
      : messages.orbit("start", { direction: direction.value }));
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
    orbit.disabled = !tracking;
    orbit.textContent = next.mode === "ORBIT" ? "Stop orbit" : "Orbit";
    orbit.classList.toggle("on", next.mode === "ORBIT");
    const collection = next.collection;
    collect.disabled = collection === null;
    const active = Boolean(collection?.active);
    collect.textContent = active ? "Stop collecting" : "Collect photos";
    collect.classList.toggle("on", active);
    label.disabled = active;
    status.textContent = collection && (active || collection.images_kept > 0)
      ? `${collection.images_kept} photos kept · ${collection.images_rejected} rejected`
      : "";
  };
}
