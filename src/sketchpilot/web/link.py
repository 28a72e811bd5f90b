"""`LinkNotices`: a reconnecting driver's lost and restored link, as page events.

Such a driver keeps its streams open through a loss and says why the link is down in
`link_lost` (see `drone.api.link_lost_of`); the hub asks at each state tick.
"""

from __future__ import annotations

from sketchpilot.drone.api import link_lost_of
from sketchpilot.web.messages import EventLevel, EventMsg


class LinkNotices:
    def __init__(self, drone: object) -> None:
        self._drone = drone
        self.warning: str | None = None  # shown in the state's warnings while down

    def check(self) -> EventMsg | None:
        """The event to tell every page, once per change of the link (else None)."""
        lost = link_lost_of(self._drone)
        if lost is not None and self.warning is None:
            self.warning = f"Link lost: {lost}"
            return EventMsg(EventLevel.ERROR, "link_lost", f"Link to the drone lost: {lost}")
        if lost is None and self.warning is not None:
            self.warning = None
            return EventMsg(EventLevel.INFO, "link_restored", "The drone answers again.")
        return None
