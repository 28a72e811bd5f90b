// Twin sticks for a study's joystick condition: two on-screen sticks (mouse, touch or
// pen) and, when one is plugged in, a gamepad through the browser's Gamepad API.
// Mode 2, as on most drone transmitters: the left stick climbs (up) and turns (sides),
// the right stick flies forward (up) and sideways. Each axis goes to the server's
// `stick` message in Command's signs (roll > 0 left, yaw_rate > 0 left), resent at
// 10 Hz while held (the dead man) and once as zeros when let go. No assistance.

const SEND_MS = 100;
const DEAD_ZONE = 0.08; // gamepads rest a little off centre

function clampUnit(v) {
  return Math.max(-1, Math.min(1, v));
}

// One stick's position from a pointer on its area: x right, y up, each in [-1, 1].
export function stickPosition(rect, clientX, clientY) {
  const r = Math.min(rect.width, rect.height) / 2;
  const x = clampUnit((clientX - (rect.left + rect.width / 2)) / r);
  const y = clampUnit(-(clientY - (rect.top + rect.height / 2)) / r);
  return { x, y };
}

// The stick message's axes from the two sticks (see the header).
export function sticksToAxes(left, right) {
  return {
    roll: -right.x,
    pitch: right.y,
    vz: left.y,
    yaw_rate: -left.x,
  };
}

function deadZone(v) {
  return Math.abs(v) < DEAD_ZONE ? 0 : v;
}

class Stick {
  constructor(parent, label) {
    this.root = document.createElement("div");
    this.root.className = "stick";
    this.root.setAttribute("role", "slider");
    this.root.setAttribute("aria-label", label);
    this.knob = document.createElement("div");
    this.knob.className = "stick-knob";
    const caption = document.createElement("span");
    caption.className = "stick-caption";
    caption.textContent = label;
    this.root.append(this.knob, caption);
    parent.append(this.root);
    this.pos = { x: 0, y: 0 };
    this.pointer = null;
    this.root.addEventListener("pointerdown", (e) => {
      this.pointer = e.pointerId;
      this.root.setPointerCapture(e.pointerId);
      this.move(e);
      e.preventDefault();
    });
    this.root.addEventListener("pointermove", (e) => {
      if (e.pointerId === this.pointer) this.move(e);
    });
    const release = (e) => {
      if (e.pointerId !== this.pointer) return;
      this.pointer = null;
      this.set({ x: 0, y: 0 });
    };
    this.root.addEventListener("pointerup", release);
    this.root.addEventListener("pointercancel", release);
  }

  move(e) {
    this.set(stickPosition(this.root.getBoundingClientRect(), e.clientX, e.clientY));
  }

  set(pos) {
    this.pos = pos;
    this.knob.style.transform = `translate(${pos.x * 40}%, ${-pos.y * 40}%)`;
  }
}

export class TwinSticks {
  // parent: where the sticks go; send(message): the page's connection; makeMessage:
  // socket.js's messages.stick.
  constructor(parent, send, makeMessage) {
    this.root = document.createElement("div");
    this.root.className = "twin-sticks";
    this.root.hidden = true;
    parent.append(this.root);
    this.left = new Stick(this.root, "Climb / turn");
    this.right = new Stick(this.root, "Forward / sideways");
    this.send = send;
    this.makeMessage = makeMessage;
    this.held = false;
    this.timer = null;
  }

  show(on) {
    this.root.hidden = !on;
    if (on && this.timer === null) this.timer = setInterval(() => this.tick(), SEND_MS);
    if (!on && this.timer !== null) {
      clearInterval(this.timer);
      this.timer = null;
      this.letGo();
    }
  }

  // The gamepad overrides the on-screen sticks while it is pushed.
  gamepad() {
    const pads = navigator.getGamepads ? navigator.getGamepads() : [];
    for (const pad of pads) {
      if (!pad || pad.axes.length < 4) continue;
      const [lx, ly, rx, ry] = pad.axes.map(deadZone);
      if (lx || ly || rx || ry) return { left: { x: lx, y: -ly }, right: { x: rx, y: -ry } };
    }
    return null;
  }

  tick() {
    const pad = this.gamepad();
    const left = pad ? pad.left : this.left.pos;
    const right = pad ? pad.right : this.right.pos;
    const axes = sticksToAxes(left, right);
    const moving = Object.values(axes).some((v) => v !== 0);
    if (moving) {
      this.held = true;
      this.send(this.makeMessage(axes.roll, axes.pitch, axes.vz, axes.yaw_rate));
    } else if (this.held) {
      this.letGo();
    }
  }

  letGo() {
    if (!this.held) return;
    this.held = false;
    this.send(this.makeMessage(0, 0, 0, 0));
  }
}
