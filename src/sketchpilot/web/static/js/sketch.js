// Stroke to command: the same maths as sketchpilot/sketch.py, checked against the
// same test vectors. Points are pad-normalised (x / width, y / height), y down.

export const MAX_COORD = 10;
const DIAGONAL = Math.sqrt(0.5);

// The 8 snapped directions, counter-clockwise from "right", as [right, up] unit vectors.
export const DIRECTIONS = [
  [1, 0], [DIAGONAL, DIAGONAL], [0, 1], [-DIAGONAL, DIAGONAL],
  [-1, 0], [-DIAGONAL, -DIAGONAL], [0, -1], [DIAGONAL, -DIAGONAL],
];

export const PAD_AXES = {
  translate: ["roll", "pitch"],
  yaw: ["yaw_rate"],
  altitude: ["vz"],
};

export const DEFAULT_DEAD_ZONE = 0.05;

export function snapDirection(dx, dy) {
  const angle = Math.atan2(-dy, dx);
  return ((Math.floor(angle / (Math.PI / 4) + 0.5) % 8) + 8) % 8;
}

export function strokeSpeed(length, speedLimit, deadZone = DEFAULT_DEAD_ZONE) {
  if (length < deadZone) return 0;
  return Math.min(length, 1, speedLimit);
}

function exact(value) {
  return Math.abs(value) < 1e-12 ? 0 : value;
}

function checkPoint(name, point) {
  if (!Array.isArray(point) || point.length !== 2) throw new RangeError(`${name} must be [x, y]`);
  for (const v of point) {
    if (typeof v !== "number" || !Number.isFinite(v) || Math.abs(v) > MAX_COORD) {
      throw new RangeError(`${name} coordinates must be finite and within ±${MAX_COORD}`);
    }
  }
}

// Returns {roll, pitch, vz, yaw_rate, direction}: direction is the snapped index into
// DIRECTIONS for the translate pad (null when hovering or on the other pads).
export function strokeCommand(pad, start, end, speedLimit, deadZone = DEFAULT_DEAD_ZONE) {
  checkPoint("stroke start", start);
  checkPoint("stroke end", end);
  if (typeof speedLimit !== "number" || !(speedLimit >= 0 && speedLimit <= 1)) {
    throw new RangeError("speed limit must be between 0 and 1");
  }
  const dx = end[0] - start[0];
  const dy = end[1] - start[1];
  const cmd = { roll: 0, pitch: 0, vz: 0, yaw_rate: 0, direction: null };
  if (pad === "translate") {
    const speed = strokeSpeed(Math.hypot(dx, dy), speedLimit, deadZone);
    if (speed === 0) return cmd;
    const direction = snapDirection(dx, dy);
    const [right, up] = DIRECTIONS[direction];
    cmd.roll = exact(-right * speed);
    cmd.pitch = exact(up * speed);
    cmd.direction = direction;
  } else if (pad === "yaw") {
    const speed = strokeSpeed(Math.abs(dx), speedLimit, deadZone);
    cmd.yaw_rate = speed === 0 ? 0 : (dx > 0 ? -speed : speed);
  } else if (pad === "altitude") {
    const speed = strokeSpeed(Math.abs(dy), speedLimit, deadZone);
    cmd.vz = speed === 0 ? 0 : (dy > 0 ? -speed : speed);
  } else {
    throw new RangeError(`unknown pad ${pad}`);
  }
  return cmd;
}
