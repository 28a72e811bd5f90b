"""The error hierarchy.

Every error sketchpilot raises on purpose derives from `SketchpilotError`. Each area
splits "we asked for something illegal" (a local error) from "the peer or the link
failed" (a remote error), in the manner of h11's LocalProtocolError/RemoteProtocolError.
"""

from __future__ import annotations


class SketchpilotError(Exception):
    """Root of every error sketchpilot raises on purpose."""


class CommandRejected(SketchpilotError):
    """We asked the drone (or a component) for something it cannot do now.

    For example a take-off while crashed, or a selection box outside the image.
    """


class LinkLost(SketchpilotError):
    """The drone, the simulator process or the network stopped answering."""


class MalformedPacket(SketchpilotError):
    """The peer sent bytes that do not follow its protocol."""


class CommandTimeout(SketchpilotError):
    """A command got no reply before its deadline (after its retries)."""

    def __init__(self, command: str, timeout_s: float) -> None:
        super().__init__(f"no reply to {command!r} within {timeout_s:g} s")
        self.command = command
        self.timeout_s = timeout_s


class CollectionError(SketchpilotError):
    """A dataset collection cannot be written or read: a full disk, a folder that is not
    a collection, or one that another process is writing."""


class ReconstructionError(SketchpilotError):
    """A collection cannot be turned into a 3D model: too few photos, a collection still
    being written, or photos that share too little to match (the collection is left as
    it was)."""


class FlightLogError(SketchpilotError):
    """A flight log cannot be written or read (not an MCAP file, unknown channel data)."""


class UsageError(SketchpilotError):
    """Bad command-line input: printed as one line, exit status 2."""
