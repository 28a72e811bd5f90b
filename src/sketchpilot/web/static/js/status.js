// The status bar: drone state, battery, altitude, mode, pilot, link quality, video.

const STATE_NAMES = {
  connecting: "connecting…",
  landed: "landed",
  taking_off: "taking off",
  flying: "flying",
  hovering: "hovering",
  landing: "landing",
  crashed: "CRASHED",
  emergency: "EMERGENCY",
};

function set(id, text, className) {
  const el = document.getElementById(id);
  if (el.textContent !== text) el.textContent = text;
  if (className !== undefined && el.className !== className) el.className = className;
}

// Link quality from the WebSocket round trip and the age of the drone's telemetry.
export function linkQuality(open, rttMs, telemetryAgeMs) {
  if (!open) return { label: "offline", level: "offline" };
  if (telemetryAgeMs === null || telemetryAgeMs > 1500) return { label: "no drone", level: "poor" };
  const rtt = rttMs === null ? null : Math.round(rttMs);
  const worst = Math.max(rtt ?? 0, telemetryAgeMs);
  const level = worst < 150 ? "good" : worst < 500 ? "fair" : "poor";
  return { label: rtt === null ? level : `${level} · ${rtt} ms`, level };
}

export function renderStatus(state, link, you) {
  set("st-state", STATE_NAMES[state.drone_state] ?? state.drone_state, `state-${state.drone_state}`);
  const battery = state.battery_pct;
  set("st-battery", battery === null ? "–" : `${Math.round(battery)}%`, battery !== null && battery < 20 ? "battery-low" : "");
  set("st-altitude", state.altitude_m === null ? "–" : `${state.altitude_m.toFixed(2)} m`);
  const v = state.velocity_m_s;
  set("st-speed", v === null ? "–" : `${Math.hypot(v[0], v[1]).toFixed(1)} m/s`);
  set("st-mode", state.stopped && state.mode !== "MANUAL" ? `${state.mode} (stopped)` : state.mode);
  let pilot = "nobody";
  if (state.pilot) pilot = you && state.pilot.client_id === you.client_id ? "you" : state.pilot.name;
  set("st-pilot", `${pilot} · ${state.client_count} online`);
  const quality = linkQuality(link.open, link.rttMs, state.telemetry_age_ms);
  set("st-link", quality.label, `quality ${quality.level}`);
  let video = "no video";
  if (state.video_fps > 0) {
    const latency = state.video_latency_ms === null ? null : state.video_latency_ms + (link.rttMs ?? 0) / 2;
    video = `${Math.round(state.video_fps)} fps` + (latency === null ? "" : ` · ${Math.round(latency)} ms`);
  }
  set("st-video", video);
  // After a crash or an emergency, Reset is the next step: it stops looking quiet.
  const down = state.drone_state === "emergency" || state.drone_state === "crashed";
  document.getElementById("btn-reset").classList.toggle("btn-quiet", !down);
  const badge = document.getElementById("mode-badge");
  badge.textContent = state.stopped && state.mode !== "MANUAL" ? `${state.mode} · STOPPED` : state.mode;
  badge.className = "mode-badge" + (state.mode === "LOST" ? " lost" : state.mode !== "MANUAL" ? (state.stopped ? " stopped" : " autonomous") : "");
}
