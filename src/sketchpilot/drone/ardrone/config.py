"""`ArdroneConfig`: what the driver sets on the drone, and its timing.

Defaults are the SDK's indoor defaults (config_keys.h) and the timing the developer
guide recommends (a command every 30 ms; the drone's link watchdog is 2 s).
"""

from __future__ import annotations

from dataclasses import dataclass

from sketchpilot.checks import check_positive

# video:video_codec values (SDK VLIB/video_codec.h).
H264_360P_CODEC = 0x81
H264_720P_CODEC = 0x83

DEFAULT_HOST = "192.168.1.1"
# The AR.Drone's ports are 5554 (navdata), 5555 (video), 5556 (AT), 5559 (control):
# a "port base" of 5550 plus a fixed offset each.
DEFAULT_PORT_BASE = 5550
NAVDATA_PORT_OFFSET = 4
VIDEO_PORT_OFFSET = 5
AT_PORT_OFFSET = 6
CONTROL_PORT_OFFSET = 9


@dataclass(frozen=True, slots=True)
class ArdronePorts:
    """The drone's ports. `port_base` 5550 gives the real ones; tests shift them."""

    port_base: int = DEFAULT_PORT_BASE

    def __post_init__(self) -> None:
        if isinstance(self.port_base, bool) or not isinstance(self.port_base, int):
            raise ValueError(f"port base must be an integer, got {self.port_base!r}")
        if not 1 <= self.port_base <= 65535 - CONTROL_PORT_OFFSET:
            raise ValueError(
                f"port base must be in 1..{65535 - CONTROL_PORT_OFFSET}, got {self.port_base}"
            )

    @property
    def navdata(self) -> int:
        return self.port_base + NAVDATA_PORT_OFFSET

    @property
    def video(self) -> int:
        return self.port_base + VIDEO_PORT_OFFSET

    @property
    def at(self) -> int:
        return self.port_base + AT_PORT_OFFSET

    @property
    def control(self) -> int:
        return self.port_base + CONTROL_PORT_OFFSET


@dataclass(frozen=True, slots=True)
class ArdroneConfig:
    """Flight limits sent to the drone at connection, and the driver's timing.

    euler_angle_max_rad: maximum tilt, the scale of PCMD roll and pitch (SDK default
    0.2094 rad = 12 deg; the drone accepts up to about 0.52 rad).
    vz_max_m_s: maximum vertical speed, the scale of PCMD gaz (SDK default 0.7).
    yaw_rate_max_rad_s: maximum yaw rate, the scale of PCMD yaw (SDK default 1.745).
    altitude_max_m: ceiling the drone enforces. outdoor: outdoor flight mode.
    without_shell: flying without the indoor hull. video_codec: H264_360P_CODEC
    (640x360) by default.
    command_period_s: REF + PCMD resend period (the guide's 30 ms).
    command_timeout_s: a command not refreshed for this long is replaced by hover.
    link_timeout_s: no navdata for this long means the link is lost.
    connect_timeout_s: the first navdata must come within this time.
    handshake_timeout_s: once the drone answers, the handshake must complete within
    this time (nine keys, each acknowledged: a few seconds on a lossy link).
    wake_period_s: how often to re-send the navdata wake while none arrives.
    ack_timeout_s: how long one CONFIG waits for its ACK before it is re-sent;
    config_retries: re-sends before it is given up.
    """

    euler_angle_max_rad: float = 0.2094
    vz_max_m_s: float = 0.7
    yaw_rate_max_rad_s: float = 1.745
    altitude_max_m: float = 3.0
    outdoor: bool = False
    without_shell: bool = False
    video_codec: int = H264_360P_CODEC
    command_period_s: float = 0.03
    command_timeout_s: float = 0.25
    link_timeout_s: float = 2.0
    connect_timeout_s: float = 5.0
    handshake_timeout_s: float = 15.0
    wake_period_s: float = 0.2
    ack_timeout_s: float = 0.5
    config_retries: int = 3

    def __post_init__(self) -> None:
        for name in (
            "euler_angle_max_rad",
            "vz_max_m_s",
            "yaw_rate_max_rad_s",
            "altitude_max_m",
            "command_period_s",
            "command_timeout_s",
            "link_timeout_s",
            "connect_timeout_s",
            "handshake_timeout_s",
            "wake_period_s",
            "ack_timeout_s",
        ):
            check_positive(name, getattr(self, name))
        if self.euler_angle_max_rad > 0.52:
            raise ValueError(
                f"euler_angle_max_rad must be at most 0.52 rad (30 deg), "
                f"got {self.euler_angle_max_rad}"
            )
        if self.vz_max_m_s > 2.0:
            raise ValueError(f"vz_max_m_s must be at most 2.0 m/s, got {self.vz_max_m_s}")
        if self.yaw_rate_max_rad_s > 6.11:
            raise ValueError(
                f"yaw_rate_max_rad_s must be at most 6.11 rad/s (350 deg/s), "
                f"got {self.yaw_rate_max_rad_s}"
            )
        if self.altitude_max_m > 100.0:
            raise ValueError(f"altitude_max_m must be at most 100 m, got {self.altitude_max_m}")
        if self.video_codec not in (H264_360P_CODEC, H264_720P_CODEC):
            raise ValueError(f"video_codec must be 0x81 or 0x83, got {self.video_codec:#x}")
        if self.command_period_s > 0.05:
            raise ValueError("command_period_s must be at most 0.05 s to keep the link alive")
        if self.link_timeout_s <= self.command_period_s:
            raise ValueError("link_timeout_s must be longer than command_period_s")
        if isinstance(self.config_retries, bool) or not 0 <= self.config_retries <= 10:
            raise ValueError(f"config_retries must be in 0..10, got {self.config_retries}")

    def config_items(self) -> tuple[tuple[str, str], ...]:
        """The AT*CONFIG (key, value) pairs sent at connection, in order.

        navdata_demo goes first: it takes the drone out of bootstrap mode.
        """
        return (
            ("general:navdata_demo", "TRUE"),
            ("control:outdoor", _bool(self.outdoor)),
            ("control:flight_without_shell", _bool(self.without_shell)),
            ("control:euler_angle_max", f"{self.euler_angle_max_rad:.4f}"),
            ("control:control_vz_max", str(round(self.vz_max_m_s * 1000))),
            ("control:control_yaw", f"{self.yaw_rate_max_rad_s:.4f}"),
            ("control:altitude_max", str(round(self.altitude_max_m * 1000))),
            ("video:video_codec", str(self.video_codec)),
            ("video:video_channel", "0"),
        )


def _bool(value: bool) -> str:
    return "TRUE" if value else "FALSE"
