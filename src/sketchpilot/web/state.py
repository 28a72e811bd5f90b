"""The state message: what every page shows, assembled from the station and the page.

One function, `state_message`, reads the station (telemetry, the flight's status, the
arbiter's stop latch and pilot, the last decision, the loop's timing), the video fan-out
and what only the page holds (its clients, the speed limit, the target box drawn, the
link warning), and builds one `StateMsg`. It reads and never changes anything.
"""

from __future__ import annotations

from collections.abc import Mapping

from sketchpilot.control.loop import AssistStatus
from sketchpilot.control.station import Station
from sketchpilot.geometry import BoxPx
from sketchpilot.web.messages import ClientInfo, SimPose, StateMsg
from sketchpilot.web.video import MjpegBroadcaster


def state_message(
    station: Station,
    video: MjpegBroadcaster,
    clients: Mapping[str, ClientInfo],
    *,
    speed_limit: float,
    target_box_px: BoxPx | None,
    link_warning: str | None,
) -> StateMsg:
    """The shared state now. clients: each connected page's info by client id."""
    now_s = station.clock.now_s()
    telemetry = station.drone.last_telemetry
    assist = station.assist
    status = assist.status() if assist is not None else AssistStatus()
    pilot_id = station.arbiter.pilot(now_s)
    pilot = clients.get(pilot_id) if pilot_id is not None else None
    frame = station.last_frame
    newest = None if frame is None else frame.truth  # the simulator's, beside its frame
    warnings = status.warnings
    if link_warning is not None:
        warnings = (link_warning, *warnings)
    return StateMsg(
        time_s=now_s,
        drone_state=telemetry.state.value if telemetry is not None else "connecting",
        battery_pct=telemetry.battery_pct if telemetry is not None else None,
        altitude_m=telemetry.altitude_m if telemetry is not None else None,
        yaw_rad=telemetry.yaw_rad if telemetry is not None else None,
        velocity_m_s=None
        if telemetry is None
        else (telemetry.vx_m_s, telemetry.vy_m_s, telemetry.vz_m_s),
        mode=status.mode,
        pilot=pilot,
        client_count=len(clients),
        track=status.track,
        target_box_px=None if status.no_target else target_box_px,
        stopped=station.arbiter.stopped,
        speed_limit=speed_limit,
        warnings=warnings,
        collection=status.collection,
        sim_pose=None
        if newest is None
        else SimPose(newest.pose.x_m, newest.pose.y_m, newest.pose.z_m, newest.pose.yaw_rad),
        telemetry_age_ms=None
        if telemetry is None
        else max(0.0, 1000.0 * (now_s - telemetry.time_s)),
        command=station.last_decision.command.as_tuple(),
        video_fps=video.fps(),
        video_latency_ms=video.latency_ms(),
        video_viewers=video.viewers,
        loop_p99_ms=1000.0 * station.loop.lateness.percentile_s(99.0),
        orbit=status.orbit,
    )
