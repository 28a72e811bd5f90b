"""The simulator's child process and the parent's handle on it.

The child (`child_main`) owns a `SimWorld`; the parent (`SimProcess`, used by
`SimDrone`) never imports MuJoCo. They share:

- a pipe for requests and events (small pickled tuples, see `_Msg`), and
- one shared-memory block: a command slot the parent writes at any rate without ever
  blocking, and a ring of frame slots the child renders into. Each frame slot has a
  header holding the id of the frame in it, set to -1 while the child writes it
  (a sequence lock): the parent copies the image out and keeps it only if the header
  still names the same frame afterwards.

Two modes. Paced: the child steps physics to its own wall clock and streams frames and
telemetry by itself. Stepped: simulated time moves only on `advance(t_s)`, which the
child answers once it has stepped to t_s and sent the frames and telemetry due.

The child is started by a fork server that has the simulator imported already (see
`_context`), and exits when the pipe closes, so a dead parent never leaves it running.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import multiprocessing
import multiprocessing.connection
import multiprocessing.context
import os
import time
from collections.abc import Callable
from multiprocessing.shared_memory import SharedMemory
from typing import Any

import numpy as np
import numpy.typing as npt

from sketchpilot.command import Command
from sketchpilot.drone.api import Telemetry
from sketchpilot.errors import CommandRejected, LinkLost, SketchpilotError
from sketchpilot.geometry import Pose
from sketchpilot.sim.config import SimConfig
from sketchpilot.sim.truth import GroundTruth

log = logging.getLogger(__name__)

_RING_SLOTS = 4
# Command slot: [sequence, roll, pitch, vz, yaw_rate, sequence again] as float64.
_CMD_FLOATS = 8
_HEADER_BYTES = 16
# How long the parent waits for a reply to a request before calling the child lost.
_REPLY_TIMEOUT_S = 10.0
_ADVANCE_TIMEOUT_S = 120.0
_PACED_NICENESS = 5

# Messages (tuples, first item the kind):
#   parent -> child: ("verb", id, name, pose|None) | ("advance", id, t_s) | ("close",)
#   child -> parent: ("ready",) | ("failed", text) | ("telemetry", Telemetry)
#                    | ("frame", frame_id, time_s, slot, GroundTruth)
#                    | ("reply", id, None | ("value"|"rejected", text)) | ("advanced", id)
#                    | ("error", text): the child is dying of an unexpected error
_Msg = tuple[Any, ...]


class _Shared:
    """Typed views on the shared block (both processes map it the same way)."""

    def __init__(self, shm: SharedMemory, width_px: int, height_px: int) -> None:
        self.shm = shm
        self.frame_bytes = width_px * height_px * 3
        buf = shm.buf
        assert buf is not None
        self.command: npt.NDArray[np.float64] = np.ndarray((_CMD_FLOATS,), np.float64, buf, 0)
        self.headers: list[npt.NDArray[np.int64]] = []
        self.images: list[npt.NDArray[np.uint8]] = []
        offset = _CMD_FLOATS * 8
        for _ in range(_RING_SLOTS):
            self.headers.append(np.ndarray((2,), np.int64, buf, offset))
            offset += _HEADER_BYTES
            self.images.append(np.ndarray((height_px, width_px, 3), np.uint8, buf, offset))
            offset += self.frame_bytes

    @staticmethod
    def size(width_px: int, height_px: int) -> int:
        return _CMD_FLOATS * 8 + _RING_SLOTS * (_HEADER_BYTES + width_px * height_px * 3)

    def release(self) -> None:
        # Views must go before the mapping can close.
        del self.command
        self.headers.clear()
        self.images.clear()
        self.shm.close()


# ---------------------------------------------------------------------------- child


def child_main(
    config: SimConfig, conn: multiprocessing.connection.Connection, shm_name: str, paced: bool
) -> None:
    """Entry point of the simulator process."""
    if paced:
        # Paced, the simulator stands in for a separate drone: under CPU contention the
        # main process's 100 Hz loop comes first, and the simulator drops frames.
        with contextlib.suppress(OSError):
            os.nice(_PACED_NICENESS)
    try:
        from sketchpilot.sim.engine import SimWorld

        world = SimWorld(config)
    except Exception as exc:  # report any start failure (GL, model) to the parent
        with contextlib.suppress(OSError):
            conn.send(("failed", f"{type(exc).__name__}: {exc}"))
        return
    shm = SharedMemory(name=shm_name)
    shared = _Shared(shm, config.camera.width_px, config.camera.height_px)
    host = _ChildHost(world, conn, shared)
    try:
        conn.send(("ready",))
        if paced:
            host.run_paced()
        else:
            host.run_stepped()
    except (EOFError, OSError, KeyboardInterrupt):
        pass  # the parent went away
    except Exception as exc:
        # Say why before dying, so the parent's LinkLost names the cause.
        with contextlib.suppress(OSError):
            conn.send(("error", f"{type(exc).__name__}: {exc}"))
        raise
    finally:
        world.close()
        shared.release()


class _ChildHost:
    def __init__(
        self, world: Any, conn: multiprocessing.connection.Connection, shared: _Shared
    ) -> None:
        from sketchpilot.sim.engine import SimWorld

        assert isinstance(world, SimWorld)
        self.world = world
        self.conn = conn
        self.shared = shared
        self.cmd_seq = 0.0
        self.slot = 0
        self.telemetry_dt_s = 1.0 / world.config.telemetry_rate_hz
        self.next_telemetry_s = 0.0
        self.running = True

    def poll_command(self) -> None:
        c = self.shared.command
        seq = float(c[0])
        if seq == self.cmd_seq:
            return
        values = (float(c[1]), float(c[2]), float(c[3]), float(c[4]))
        if float(c[5]) != seq:
            return  # torn: the parent is writing it right now; read it next time
        self.cmd_seq = seq
        self.world.send(Command.clamped(*values))

    def handle(self, msg: _Msg) -> None:
        kind = msg[0]
        if kind == "verb":
            _, req_id, name, pose = msg
            error: tuple[str, str] | None = None
            try:
                if name == "takeoff":
                    self.world.takeoff()
                elif name == "land":
                    self.world.land()
                elif name == "emergency":
                    self.world.emergency()
                elif name == "reset":
                    self.world.reset(pose)
                else:
                    error = ("rejected", f"unknown request {name!r}")
            except ValueError as exc:
                error = ("value", str(exc))
            except SketchpilotError as exc:
                error = ("rejected", str(exc))
            self.conn.send(("reply", req_id, error))
            if name == "reset" and error is None:
                self.send_telemetry()
        elif kind == "close":
            self.running = False

    def publish(self, t_s: float, latest_only: bool) -> None:
        """Step to t_s and send what fell due."""
        self.poll_command()
        for frame in self.world.advance_to(t_s, latest_frame_only=latest_only):
            slot = self.slot
            self.slot = (self.slot + 1) % _RING_SLOTS
            header = self.shared.headers[slot]
            header[0] = -1
            self.shared.images[slot][...] = frame.image
            header[0] = frame.frame_id
            self.conn.send(("frame", frame.frame_id, frame.time_s, slot, frame.truth))
        if self.world.time_s + 1e-9 >= self.next_telemetry_s:
            self.send_telemetry()

    def send_telemetry(self) -> None:
        self.conn.send(("telemetry", self.world.telemetry()))
        self.next_telemetry_s = self.world.time_s + self.telemetry_dt_s

    def run_stepped(self) -> None:
        while self.running:
            msg = self.conn.recv()
            if msg[0] == "advance":
                self.publish(float(msg[2]), latest_only=False)
                self.conn.send(("advanced", msg[1]))
            else:
                self.handle(msg)

    def run_paced(self) -> None:
        start = time.monotonic()
        frame_dt = 1.0 / self.world.config.camera.fps
        while self.running:
            now = time.monotonic() - start
            # A renderer that falls behind drops frames rather than lagging.
            self.publish(now, latest_only=True)
            t = self.world.time_s
            next_frame = (math.floor(t / frame_dt + 1e-9) + 1) * frame_dt
            wake = min(next_frame, self.next_telemetry_s)
            timeout = max(0.0, wake - (time.monotonic() - start))
            if self.conn.poll(timeout):
                while self.running and self.conn.poll():
                    self.handle(self.conn.recv())


# ---------------------------------------------------------------------------- parent


def _context() -> multiprocessing.context.ForkServerContext | multiprocessing.context.SpawnContext:
    """The start method for simulator processes.

    'forkserver' where there is one (Linux): children fork from a server process that
    has already imported the simulator (MuJoCo included), so each starts in a fraction of
    the time a fresh interpreter takes (measured: about 0.3 s against 1.2 s). Elsewhere
    'spawn'. Never plain 'fork': the parent runs asyncio and may hold threads.
    """
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    ctx = multiprocessing.get_context("forkserver")
    # Only takes effect when this process starts its fork server; harmless after.
    ctx.set_forkserver_preload(["sketchpilot.sim.engine"])
    return ctx


FrameHandler = Callable[[int, float, npt.NDArray[np.uint8], GroundTruth], None]
TelemetryHandler = Callable[[Telemetry], None]
LostHandler = Callable[[LinkLost], None]


class SimProcess:
    """The parent's side: start the child, pump its events, send it requests.

    Events are delivered on the event loop through the handlers; times are simulated
    seconds since the child started. After the child is lost every call raises LinkLost.
    """

    def __init__(
        self,
        config: SimConfig,
        *,
        paced: bool,
        on_frame: FrameHandler,
        on_telemetry: TelemetryHandler,
        on_lost: LostHandler,
    ) -> None:
        self._config = config
        self._paced = paced
        self._on_frame = on_frame
        self._on_telemetry = on_telemetry
        self._on_lost = on_lost
        self._proc: multiprocessing.process.BaseProcess | None = None
        self._conn: multiprocessing.connection.Connection | None = None
        self._shm: SharedMemory | None = None
        self._shared: _Shared | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._pending: dict[int, asyncio.Future[Any]] = {}
        self._ready: asyncio.Future[None] | None = None
        self._next_id = 0
        self._cmd_seq = 0
        self._lost: LinkLost | None = None
        self._closed = False
        self._advancing = False
        self._held: list[_Msg] = []
        self._advance_lock = asyncio.Lock()

    @property
    def pid(self) -> int | None:
        return None if self._proc is None else self._proc.pid

    @property
    def lost(self) -> LinkLost | None:
        return self._lost

    async def start(self) -> None:
        """Start the child and wait until it is ready.

        Raises:
            LinkLost: it failed to start, or did not answer within start_timeout_s.
        """
        cam = self._config.camera
        loop = asyncio.get_running_loop()
        self._loop = loop
        self._shm = SharedMemory(create=True, size=_Shared.size(cam.width_px, cam.height_px))
        self._shared = _Shared(self._shm, cam.width_px, cam.height_px)
        self._shared.command[:] = 0.0
        for header in self._shared.headers:
            header[:] = -1
        ctx = _context()
        parent_conn, child_conn = ctx.Pipe(duplex=True)
        self._conn = parent_conn
        self._proc = ctx.Process(
            target=child_main,
            args=(self._config, child_conn, self._shm.name, self._paced),
            name="sketchpilot-sim",
            daemon=True,
        )
        # In a worker thread: the first start also starts the fork server, which imports
        # MuJoCo before it answers (about a second the event loop need not stall for).
        await loop.run_in_executor(None, self._proc.start)
        child_conn.close()  # so that the child's death closes the pipe here
        self._ready = loop.create_future()
        loop.add_reader(parent_conn.fileno(), self._pump)
        timeout_s = self._config.start_timeout_s
        timer = loop.call_later(
            timeout_s, self._lose, f"the simulator did not start within {timeout_s:g} s"
        )
        try:
            await self._ready
        finally:
            timer.cancel()

    def _pump(self) -> None:
        conn = self._conn
        if conn is None:
            return
        try:
            while conn.poll():
                self._dispatch(conn.recv())
        except (EOFError, OSError):
            if self._ready is not None and not self._ready.done():
                self._lose(
                    "the simulator process ended while starting (see its error above; a "
                    "script that starts a SimDrone must keep its work under "
                    "`if __name__ == '__main__':`)"
                )
            else:
                self._lose("the simulator process ended")

    def _dispatch(self, msg: _Msg) -> None:
        kind = msg[0]
        if kind in ("telemetry", "frame") and self._advancing:
            # Stepped: deliver what an advance produced only after the advance has
            # returned, so a SimClock has moved to the new time before readers wake.
            self._held.append(msg)
            return
        if kind == "advanced":
            fut = self._pending.pop(int(msg[1]), None)
            if fut is not None and not fut.done():
                fut.set_result(None)
            return
        if kind == "telemetry":
            self._on_telemetry(msg[1])
        elif kind == "frame":
            _, frame_id, time_s, slot, truth = msg
            image = self._read_slot(int(slot), int(frame_id))
            if image is not None:
                self._on_frame(int(frame_id), float(time_s), image, truth)
        elif kind == "reply":
            fut = self._pending.pop(int(msg[1]), None)
            if fut is not None and not fut.done():
                fut.set_result(msg[2])
        elif kind == "ready":
            if self._ready is not None and not self._ready.done():
                self._ready.set_result(None)
        elif kind == "failed":
            self._lose(f"the simulator could not start: {msg[1]}")
        elif kind == "error":
            self._lose(f"the simulator stopped: {msg[1]}")

    def _read_slot(self, slot: int, frame_id: int) -> npt.NDArray[np.uint8] | None:
        shared = self._shared
        if shared is None:
            return None
        header = shared.headers[slot]
        if int(header[0]) != frame_id:
            return None  # already overwritten: this frame is dropped
        image = shared.images[slot].copy()
        if int(header[0]) != frame_id:
            return None
        return image

    def _lose(self, reason: str) -> None:
        if self._lost is not None:
            return
        self._lost = LinkLost(reason)
        self._teardown()
        futures: list[asyncio.Future[Any]] = list(self._pending.values())
        if self._ready is not None:
            futures.append(self._ready)
        for fut in futures:
            if not fut.done():
                fut.set_exception(self._lost)
                # Retrieved here so an unawaited request does not warn at exit.
                fut.exception()
        self._pending.clear()
        if not self._closed:
            self._on_lost(self._lost)

    def _teardown(self) -> None:
        if self._conn is not None:
            if self._loop is not None:
                with contextlib.suppress(Exception):
                    self._loop.remove_reader(self._conn.fileno())
            self._conn.close()
            self._conn = None
        if self._proc is not None:
            self._proc.join(timeout=2.0)
            if self._proc.is_alive():
                self._proc.kill()
                self._proc.join(timeout=2.0)
            self._proc.close()
            self._proc = None
        if self._shared is not None:
            self._shared.release()
            self._shared = None
        if self._shm is not None:
            with contextlib.suppress(FileNotFoundError):
                self._shm.unlink()
            self._shm = None

    def _check(self) -> multiprocessing.connection.Connection:
        if self._lost is not None:
            raise LinkLost(str(self._lost))
        if self._conn is None:
            raise CommandRejected("the simulator is not running: connect first")
        return self._conn

    def send_command(self, command: Command) -> None:
        """Write the command slot (never blocks)."""
        self._check()
        assert self._shared is not None
        self._cmd_seq += 1
        c = self._shared.command
        c[5] = -1.0
        c[1:5] = command.as_tuple()
        c[0] = float(self._cmd_seq)
        c[5] = float(self._cmd_seq)

    async def request(self, name: str, pose: Pose | None = None) -> None:
        """Ask the child to take off, land, enter emergency or reset.

        Raises:
            CommandRejected: the simulated drone refused (for example a take-off while
                crashed).
            ValueError: the pose given to a reset is not usable (inside furniture).
            LinkLost: the child is gone or did not answer.
        """
        error = await self._round_trip(("verb", name, pose), _REPLY_TIMEOUT_S)
        if error is not None:
            kind, text = error
            raise ValueError(text) if kind == "value" else CommandRejected(text)

    async def advance(self, t_s: float) -> None:
        """Stepped mode: step the child to simulated time t_s; returns once the frames
        and telemetry due are delivered."""
        async with self._advance_lock:
            await self._advance_locked(t_s)

    async def _advance_locked(self, t_s: float) -> None:
        self._advancing = True
        try:
            await self._round_trip(("advance", t_s), _ADVANCE_TIMEOUT_S)
        finally:
            self._advancing = False
            held, self._held = self._held, []
        # Delivered here, with no await before the caller resumes: a SimClock sets its
        # new time before any reader woken by these runs.
        for msg in held:
            self._dispatch(msg)

    async def _round_trip(self, body: tuple[Any, ...], timeout_s: float) -> Any:
        conn = self._check()
        assert self._loop is not None
        self._next_id += 1
        req_id = self._next_id
        fut: asyncio.Future[Any] = self._loop.create_future()
        self._pending[req_id] = fut
        try:
            conn.send((body[0], req_id, *body[1:]))
        except (OSError, EOFError):
            self._lose("the simulator process ended")
            raise LinkLost(str(self._lost)) from None
        # Not asyncio.wait_for: before Python 3.12 it can swallow a cancellation that
        # arrives as the reply does, and a cancelled SimClock driver would run on.
        timer = self._loop.call_later(timeout_s, self._reply_overdue, timeout_s)
        try:
            return await fut
        finally:
            timer.cancel()
            self._pending.pop(req_id, None)

    def _reply_overdue(self, timeout_s: float) -> None:
        self._lose(f"the simulator did not answer within {timeout_s:g} s")

    async def close(self) -> None:
        """Stop the child and free the shared memory (safe to call twice)."""
        if self._closed:
            return
        self._closed = True
        if self._conn is not None:
            # Stop pumping first: the child's exit closes the pipe, which is no loss now.
            if self._loop is not None:
                with contextlib.suppress(Exception):
                    self._loop.remove_reader(self._conn.fileno())
            with contextlib.suppress(OSError, EOFError):
                self._conn.send(("close",))
        proc = self._proc
        if proc is not None:
            # Give the child a moment to exit by itself; _teardown kills it otherwise.
            deadline = time.monotonic() + 2.0
            while proc.exitcode is None and time.monotonic() < deadline:
                await asyncio.sleep(0.005)
        self._teardown()
        for fut in self._pending.values():
            if not fut.done():
                fut.cancel()
        self._pending.clear()
