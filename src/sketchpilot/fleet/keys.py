"""Key expressions of the fleet: ROS 2 topic names as zenoh-bridge-ros2dds maps them.

The bridge maps the ROS name `/drone1/cmd_vel` to the Zenoh key `drone1/cmd_vel` (the
name without its leading slash; no domain, no type, no `rt/` prefix), and carries the
CDR bytes as they are. So a drone named NAME publishes and subscribes under `NAME/`,
and a ROS 2 machine running the bridge sees `/NAME/...` topics.

Discovery, liveness and the page's control channel are sketchpilot's own, under
`sketchpilot/@v1/`: a chunk starting with `@` is never matched by `*` or `**`, so no
ROS-side wildcard subscription picks them up by accident.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

PREFIX = "sketchpilot/@v1"
DRONE_TOKENS = f"{PREFIX}/fleet/*"
GROUND_TOKENS = f"{PREFIX}/ground/*"
# The page channel of every drone, as the ground station subscribes to it.
ALL_PAGE_DOWN = f"{PREFIX}/fleet/*/page/*/down"

# A ROS 2 name token: a letter, then letters, digits or underscores (REP-144 / rcl).
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,62}")
# Client and station ids are ours: short lowercase hex or word characters.
_ID = re.compile(r"[A-Za-z0-9_-]{1,64}")


def check_name(name: str) -> str:
    """`name` if it can be a drone's name (a ROS 2 namespace token).

    Raises:
        ValueError: empty, too long (> 63), or not a letter followed by letters,
            digits and underscores.
    """
    if not isinstance(name, str) or _NAME.fullmatch(name) is None:
        raise ValueError(
            f"a drone name must be a letter followed by up to 62 letters, digits or "
            f"underscores (a ROS 2 namespace), got {name!r}"
        )
    return name


def check_id(value: str) -> str:
    """`value` if it can be a client or station id inside a key (1-64 of A-Z a-z 0-9 _ -).

    Raises:
        ValueError: otherwise.
    """
    if not isinstance(value, str) or _ID.fullmatch(value) is None:
        raise ValueError(f"an id must be 1-64 letters, digits, _ or -, got {value!r}")
    return value


@dataclass(frozen=True, slots=True)
class DroneKeys:
    """Every key of the drone called `name`.

    Raises:
        ValueError: a name that is not a ROS 2 namespace token (`check_name`).
    """

    name: str

    def __post_init__(self) -> None:
        check_name(self.name)

    # Published by the node (ROS names relative to the drone's namespace).
    @property
    def image(self) -> str:
        return f"{self.name}/camera/image_raw/compressed"

    @property
    def camera_info(self) -> str:
        return f"{self.name}/camera/camera_info"

    @property
    def odom(self) -> str:
        return f"{self.name}/odom"

    @property
    def imu(self) -> str:
        return f"{self.name}/imu"

    @property
    def battery(self) -> str:
        return f"{self.name}/battery"

    @property
    def target(self) -> str:
        return f"{self.name}/target"

    @property
    def state(self) -> str:
        return f"{self.name}/state"

    # Subscribed by the node, with ardrone_autonomy's meaning.
    @property
    def cmd_vel(self) -> str:
        return f"{self.name}/cmd_vel"

    @property
    def takeoff(self) -> str:
        return f"{self.name}/takeoff"

    @property
    def land(self) -> str:
        return f"{self.name}/land"

    @property
    def emergency(self) -> str:
        return f"{self.name}/emergency"

    @property
    def reset(self) -> str:
        return f"{self.name}/reset"

    # sketchpilot's own: discovery and the page's channel.
    @property
    def token(self) -> str:
        """The node's liveliness token: present while the node runs and is reachable."""
        return f"{PREFIX}/fleet/{self.name}"

    @property
    def info(self) -> str:
        """The queryable that answers with the node's description (JSON)."""
        return f"{PREFIX}/fleet/{self.name}/info"

    @property
    def http(self) -> str:
        """The queryable that answers the gallery's GET requests (`fleet/gallery.py`)."""
        return f"{PREFIX}/fleet/{self.name}/http"

    def page_up(self, client_id: str) -> str:
        """Browser -> node: one page client's messages, relayed by the ground station."""
        return f"{PREFIX}/fleet/{self.name}/page/{check_id(client_id)}/up"

    @property
    def all_page_up(self) -> str:
        return f"{PREFIX}/fleet/{self.name}/page/*/up"

    def page_down(self, client_id: str) -> str:
        """Node -> browser: the messages for one page client."""
        return f"{PREFIX}/fleet/{self.name}/page/{check_id(client_id)}/down"


# The topics' ROS 2 types, for zenoh-bridge-ros2dds' discovery tokens.
PUBLISHED_TYPES = (
    ("image", "sensor_msgs/msg/CompressedImage"),
    ("camera_info", "sensor_msgs/msg/CameraInfo"),
    ("odom", "nav_msgs/msg/Odometry"),
    ("imu", "sensor_msgs/msg/Imu"),
    ("battery", "sensor_msgs/msg/BatteryState"),
    ("target", "sensor_msgs/msg/RegionOfInterest"),
    ("state", "std_msgs/msg/String"),
)
SUBSCRIBED_TYPES = (
    ("cmd_vel", "geometry_msgs/msg/Twist"),
    ("takeoff", "std_msgs/msg/Empty"),
    ("land", "std_msgs/msg/Empty"),
    ("emergency", "std_msgs/msg/Empty"),
    ("reset", "std_msgs/msg/Empty"),
)


def ros2dds_tokens(zid: str, keys: DroneKeys) -> tuple[str, ...]:
    """Liveliness tokens that announce the drone's topics the way zenoh-bridge-ros2dds
    announces a ROS node's (`liveliness_mgt.rs`): `@/<zid>/@ros2_lv/MP|MS/<key>/<type>/:::`
    with `/` written `§` and default QoS. A bridge that sees a publisher (MP) makes the
    topic a ROS one before anyone subscribes, so it shows in `ros2 topic list`.
    (Checked against the bridge's source, not against a running bridge.)
    """

    def token(kind: str, key: str, typename: str) -> str:
        return f"@/{zid}/@ros2_lv/{kind}/{key.replace('/', '§')}/{typename.replace('/', '§')}/:::"

    return tuple(
        [token("MP", getattr(keys, attr), t) for attr, t in PUBLISHED_TYPES]
        + [token("MS", getattr(keys, attr), t) for attr, t in SUBSCRIBED_TYPES]
    )


def ground_token(station_id: str) -> str:
    """A ground station's liveliness token."""
    return f"{PREFIX}/ground/{check_id(station_id)}"


def name_of_token(key: str) -> str | None:
    """The drone name of a node token key (`sketchpilot/@v1/fleet/NAME`), else None."""
    head = f"{PREFIX}/fleet/"
    if not key.startswith(head):
        return None
    name = key[len(head) :]
    return name if _NAME.fullmatch(name) else None


def page_key_parts(key: str) -> tuple[str, str, str] | None:
    """(drone name, client id, "up" or "down") of a page channel key, else None."""
    head = f"{PREFIX}/fleet/"
    if not key.startswith(head):
        return None
    parts = key[len(head) :].split("/")
    if len(parts) != 4 or parts[1] != "page" or parts[3] not in ("up", "down"):
        return None
    name, client_id, direction = parts[0], parts[2], parts[3]
    if _NAME.fullmatch(name) is None or _ID.fullmatch(client_id) is None:
        return None
    return name, client_id, direction
