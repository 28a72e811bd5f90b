// The buttons: take off, land, stop, go, reset, and emergency behind press-and-hold.
//
// Emergency cuts the motors: the drone falls. The hold stops a stray tap from doing
// that, and costs nothing when it is meant: the message goes the moment the hold is
// complete, with no dialog to read or dismiss.

import { messages } from "./socket.js";

export const EMERGENCY_HOLD_MS = 500;

export function wireButtons(link, notices) {
  const press = (action) => {
    if (!link.send(messages.button(action))) {
      notices.show("error", "Not connected to the server: the drone cannot hear you.");
    }
  };
  for (const action of ["takeoff", "land", "stop", "go", "reset"]) {
    document.getElementById(`btn-${action}`).addEventListener("click", () => press(action));
  }
  const emergency = document.getElementById("btn-emergency");
  emergency.style.setProperty("--hold-ms", `${EMERGENCY_HOLD_MS}ms`);
  let timer = null;
  const cancel = () => {
    if (timer !== null) {
      clearTimeout(timer);
      timer = null;
      notices.show("info", "Emergency cancelled: hold the button to cut the motors.", { key: "hold" });
    }
    emergency.classList.remove("holding");
  };
  const hold = () => {
    emergency.classList.add("holding");
    timer = setTimeout(() => {
      timer = null;
      press("emergency");
      emergency.classList.remove("holding");
    }, EMERGENCY_HOLD_MS);
  };
  emergency.addEventListener("pointerdown", (event) => {
    event.preventDefault();
    emergency.setPointerCapture(event.pointerId);
    hold();
  });
  for (const type of ["pointerup", "pointercancel", "lostpointercapture"]) {
    emergency.addEventListener(type, cancel);
  }
  // The same hold from the keyboard: Enter or Space held on the focused button.
  emergency.addEventListener("keydown", (event) => {
    if ((event.key !== "Enter" && event.key !== " ") || event.repeat) return;
    event.preventDefault();
    hold();
  });
  emergency.addEventListener("keyup", cancel);
  emergency.addEventListener("blur", cancel);
  // Keyboard: Escape stops (hover now) wherever the focus is.
  window.addEventListener("keydown", (event) => {
    if (event.key === "Escape") press("stop");
  });
}
