"""`PhotoKeeper`: the flight's side of dataset collection.

The flight offers it every tracked frame while TRACKING or ORBIT; it asks the
`DatasetCollector` whether to keep the frame (its rate, PSR and box rules), counts the
frames it turned down, and writes a kept one in a worker thread, one at a time, so the
event loop (and the 100 Hz control loop on it) never waits for the disk: a frame that
comes while the last image is still being written is not offered. On simulated time
(`in_thread` False) it writes at once instead: simulated time races on while a thread
writes, so which frames were kept would depend on the machine's load, not on the run.
"""

from __future__ import annotations

import asyncio
import functools
import logging
from collections.abc import Callable

from sketchpilot.control.loop import CollectionStatus
from sketchpilot.dataset.collector import DatasetCollector
from sketchpilot.dataset.sample import DatasetSample
from sketchpilot.drone.api import CameraInfo, Frame, Telemetry
from sketchpilot.errors import CollectionError
from sketchpilot.vision.tracker import TrackResult

log = logging.getLogger(__name__)


class PhotoKeeper:
    """collector: None when this flight does not collect. camera: saved with each
    collection. on_saved: called with each sample written. on_failed: called with the
    reason when writing failed (the collector has stopped). in_thread: write in a worker
    thread (False: in the call, for simulated time)."""

    def __init__(
        self,
        collector: DatasetCollector | None,
        camera: CameraInfo | None,
        *,
        on_saved: Callable[[DatasetSample], None],
        on_failed: Callable[[str], None],
        in_thread: bool = True,
    ) -> None:
        self.collector = collector
        self._in_thread = in_thread
        self._camera = camera
        self._on_saved = on_saved
        self._on_failed = on_failed
        self.rejected = 0
        self._saving: asyncio.Task[None] | None = None

    @property
    def active(self) -> bool:
        return self.collector is not None and self.collector.active

    @property
    def failure(self) -> str | None:
        return None if self.collector is None else self.collector.status().failure

    def start(self, name: str, label: str) -> None:
        """Collect as collection `name`, labelled `label`.

        Raises:
            CollectionError: no collector was configured, or the collector refused.
            ValueError: a bad name or label.
        """
        if self.collector is None:
            raise CollectionError("dataset collection is not set up for this flight")
        self.collector.start(name, label, self._camera)
        self.rejected = 0

    def stop(self) -> None:
        """Stop collecting; writes the COCO annotations (safe when not collecting)."""
        if self.collector is not None:
            self.collector.stop()

    def offer(
        self,
        frame: Frame,
        result: TrackResult,
        telemetry: Telemetry | None,
        target_name: str | None,
    ) -> None:
        """Maybe keep `frame` (with its ground truth, `frame.truth`, on the simulator)."""
        collector = self.collector
        if collector is None or not collector.active:
            return
        if self._saving is not None and not self._saving.done():
            return  # the disk is still busy with the last image
        if not result.ok or result.psr < collector.params.psr_threshold:
            self.rejected += 1
        try:
            box = collector.decide(frame.time_s, frame, result)
        except ValueError as exc:
            # A frame time that went backwards (a camera clock reset): skip the frame.
            log.warning("frame %d not offered for collection: %s", frame.frame_id, exc)
            return
        if box is None:
            return
        target = target_name if frame.truth is not None else None
        write = functools.partial(
            collector.save,
            frame,
            box,
            result,
            telemetry=telemetry,
            truth=frame.truth,
            target_name=target,
        )
        if not self._in_thread:
            self._saved(write)
            return
        self._saving = asyncio.get_running_loop().create_task(self._save(write))

    async def flush(self) -> None:
        """Wait until the image being written (if any) is in place."""
        saving, self._saving = self._saving, None
        if saving is not None and not saving.done():
            await asyncio.gather(saving, return_exceptions=True)

    def status(self, coverage: float) -> CollectionStatus | None:
        """What the page shows (None without a collector); coverage: of the views."""
        if self.collector is None:
            return None
        status = self.collector.status()
        directory = self.collector.directory
        return CollectionStatus(
            active=status.active,
            images_kept=status.count,
            images_rejected=self.rejected,
            directory=None if directory is None else str(directory),
            coverage=coverage,
        )

    async def _save(self, write: Callable[[], DatasetSample]) -> None:
        try:
            sample = await asyncio.to_thread(write)
        except CollectionError as exc:
            self._on_failed(str(exc))
            return
        self._on_saved(sample)

    def _saved(self, write: Callable[[], DatasetSample]) -> None:
        """write() gives the sample written, or raises why not; tell whoever listens."""
        try:
            sample = write()
        except CollectionError as exc:
            self._on_failed(str(exc))
            return
        self._on_saved(sample)
