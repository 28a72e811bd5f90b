"""What holds semi-autonomous flight back, whatever the tracker says.

- The stop latch: after stop (or land, or emergency) only go resumes the autopilot; a
  target selected meanwhile is remembered and waits for go.
- The ground: while the telemetry says the drone is not airborne, the autopilot
  decides nothing and commands hover; tracking starts with the take-off.
- The distance guard's time limit: the guard backs off while the target looks too
  close, but for at most `max_backoff_s` at a time. A target that still looks that
  close after backing off so long is not where the tracker says (a box drawn around
  the whole image, a tracker stuck on a wall): the drone then holds its position
  (pitch hover) rather than reverse into whatever is behind it.

`Holds` is pure state, updated by `Flight`; times are seconds on the flight's clock.
"""

from __future__ import annotations

from dataclasses import dataclass

from sketchpilot.command import PartialCommand


@dataclass(slots=True)
class Holds:
    """max_backoff_s: the guard's time limit (> 0). stopped: the stop latch. airborne:
    from the newest telemetry (None: none yet). backing_off_since_s: since when the
    guard has been backing off (None: it is not).
    """

    max_backoff_s: float
    stopped: bool = False
    airborne: bool | None = None
    backing_off_since_s: float | None = None

    @property
    def grounded(self) -> bool:
        """True when the telemetry says the drone is on the ground."""
        return self.airborne is False

    def on_decision(self, too_close: bool, now_s: float) -> None:
        """The autopilot decided: note whether its guard is backing off."""
        if not too_close:
            self.backing_off_since_s = None
        elif self.backing_off_since_s is None:
            self.backing_off_since_s = now_s

    def backed_off_too_long(self, now_s: float) -> bool:
        since = self.backing_off_since_s
        return since is not None and now_s - since > self.max_backoff_s

    def held(self, command: PartialCommand, now_s: float) -> PartialCommand:
        """`command`, with its pitch held at hover once the guard backed off too long."""
        if not self.backed_off_too_long(now_s):
            return command
        return PartialCommand(command.roll, 0.0, command.vz, command.yaw_rate)

    def warnings(self, autonomous: bool, waiting_for_go: bool, now_s: float) -> list[str]:
        """Texts for the users: autonomous (a target is tracked or searched for),
        waiting_for_go (stopped with a mode to resume)."""
        texts = []
        if autonomous and self.backed_off_too_long(now_s):
            texts.append(
                f"Backed off for {self.max_backoff_s:g} s and the target still looks too "
                "close: holding position. Press Stop and select it again."
            )
        if autonomous and self.grounded:
            texts.append("Tracking waits for the take-off: nothing is flown on the ground.")
        if self.stopped and waiting_for_go:
            # On the ground Go flies nothing: the take-off resumes the target.
            again = "On the ground: take off" if self.grounded else "Stopped: press Go"
            texts.append(f"{again} to track the target again.")
        return texts
