"""fpc-infer on a stream: a video file (whatever OpenCV reads) or a capture device, frame by frame.

The stages of infer.py run unchanged (infer.overlapped): frames are read and batched on a reader
thread (infer.frame_batches), the network and decoding run on the main thread
(infer.decode_batch), and a writer thread draws each frame's overlay (overlay.draw_detections)
into an MP4 and writes its detections as one JSON line. Each frame is an image named
`frame_<index:06d>` (its voting generator follows from that name, as an image file's does), so
its detections equal those of `--images` on the same frame written as `frame_<index:06d>.png`.

Output folder (one fpc-infer run, nocs.output_folder.publish_folder): `overlay.mp4` (input size, the
video's frame rate; none with --no-overlays), `detections.jsonl` (one strict-JSON object per
frame: frame, time_s, detections) and `infer_config.json`. Ctrl-C stops the stream: the frames
read by then are finished and published (the MP4 and the JSON lines hold the same frames); a
second Ctrl-C, or SIGTERM, aborts and publishes nothing.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
from tqdm import tqdm

from nocs import categories
from nocs.output_folder import publish_folder
from nocs.errors import DataError
from nocs.input_files import check_regular_file
from fastposecnn.inference.infer import (COMMAND, Geometry, GeometryRule, decode_batch, detection_list,
                                         frame_batches, overlapped)
from fastposecnn.inference.inputs import InputItem
from fastposecnn.inference.overlay import draw_detections
from nocs.type_aliases import Array, StrPath

if TYPE_CHECKING:
    import torch

VIDEO_FILE = "overlay.mp4"
DETECTIONS_FILE = "detections.jsonl"
CONFIG_FILE = "infer_config.json"
FOURCC = "mp4v"          # MPEG-4 Part 2: the MP4 codec opencv-python-headless's FFmpeg writes
LIVE_FPS = 30.0          # a device that states no frame rate


@dataclass(frozen=True)
class FrameItem(InputItem):
    """One frame of a stream, as an InputItem named `frame_<index:06d>`; time_s: its time
    (a file: index / frame rate; a device: seconds since the capture opened)."""

    index: int = 0
    time_s: float = 0.0


def frame_item(source: str, index: int, time_s: float) -> FrameItem:
    stem = f"frame_{index:06d}"
    return FrameItem(source, None, stem, "results_" + stem, index, time_s)


class Capture:
    """An opened cv2.VideoCapture: `name` (the file, or '--camera N'), `live` (a device), fps,
    frame_count (the count a file states, None for a device) and the first frame, read already
    (a stream without one is refused)."""

    def __init__(self, capture: cv2.VideoCapture, name: str, live: bool) -> None:
        self.capture, self.name, self.live = capture, name, live
        fps = capture.get(cv2.CAP_PROP_FPS)
        self.fps = float(fps) if np.isfinite(fps) and fps > 0 else LIVE_FPS
        count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
        self.frame_count = None if live or count <= 0 else count
        self.opened_at = time.perf_counter()
        ok, first = capture.read()
        if not ok or first is None:
            capture.release()
            raise DataError(name, "holds no frames OpenCV can decode" if not live else
                            "the capture device gave no frame")
        self.first = first
        self.size_wh = (first.shape[1], first.shape[0])

    def frames(self, stop: threading.Event) -> Iterator[tuple[FrameItem, Array]]:
        """Yield (FrameItem, (H, W, 3) uint8 RGB) until the stream ends or `stop` is set."""
        bgr, index = self.first, 0
        while bgr is not None and not stop.is_set():
            if (bgr.shape[1], bgr.shape[0]) != self.size_wh:
                raise DataError(self.name, f"frame {index} is {bgr.shape[1]}x{bgr.shape[0]}, the first "
                                           "is {}x{}".format(*self.size_wh))
            t = time.perf_counter() - self.opened_at if self.live else index / self.fps
            yield frame_item(self.name, index, round(t, 6)), cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
            ok, bgr = self.capture.read()
            bgr, index = (bgr if ok else None), index + 1

    def release(self) -> None:
        self.capture.release()


@contextlib.contextmanager
def _quiet_opencv() -> Iterator[None]:
    """OpenCV's own log lines (FFmpeg's, V4L's) kept off stderr: a failure is our one line."""
    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    try:
        yield
    finally:
        cv2.utils.logging.setLogLevel(level)


def open_video(path: StrPath) -> Capture:
    """Capture of the video file at `path`; DataError naming it when OpenCV cannot read it or
    it holds no frame."""
    check_regular_file(path)
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")   # FFmpeg's own lines (read when it first loads)
    with _quiet_opencv():
        capture = cv2.VideoCapture(os.fspath(path))
        if not capture.isOpened():
            raise DataError(path, "not a video OpenCV can read")
        return Capture(capture, os.fspath(path), live=False)


def open_camera(index: int) -> Capture:
    """Capture of capture device `index` (cv2.VideoCapture(index)); DataError when none opens."""
    name = f"--camera {index}"
    with _quiet_opencv():
        capture = cv2.VideoCapture(int(index))
        if not capture.isOpened():
            raise DataError(name, f"no capture device {index} here (OpenCV could not open it)")
        return Capture(capture, name, live=True)


@contextlib.contextmanager
def first_interrupt_stops() -> Iterator[threading.Event]:
    """Yield an Event that the first Ctrl-C sets (the stream ends there); a second Ctrl-C raises
    KeyboardInterrupt as usual. Only in the main thread (elsewhere the Event is never set)."""
    stop = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def handler(signum: int, frame: object) -> None:
        stop.set()
        signal.signal(signal.SIGINT, signal.default_int_handler)

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield stop
    finally:
        signal.signal(signal.SIGINT, previous)


def steady_rate(done_s: Sequence[float]) -> float | None:
    """Frames/s of a stream whose frames were done at times `done_s` (seconds, ascending), past
    the warm-up (the first tenth, at least one frame); None with fewer than 3 frames."""
    n = len(done_s)
    start = max(1, n // 10)
    if n - 1 <= start or done_s[-1] <= done_s[start]:
        return None
    return (n - 1 - start) / (done_s[-1] - done_s[start])


class StreamWriter:
    """Stage 3 of a stream into folder `tmp`: per frame one JSON line and (overlays) one MP4
    frame of the overlay at the input size; `done_s` the time each frame was done."""

    def __init__(self, tmp: str, fps: float, size_wh: tuple[int, int], overlays: bool,
                 table: categories.CategoryTable) -> None:
        self.done_s: list[float]
        self.table, self.done_s, self.detections = table, [], 0
        self.lines = open(os.path.join(tmp, DETECTIONS_FILE), "w", encoding="utf-8")
        self.video = None
        if overlays:
            self.video = cv2.VideoWriter(os.path.join(tmp, VIDEO_FILE),
                                         cv2.VideoWriter_fourcc(*FOURCC),  # type: ignore[attr-defined]  # cv2's stubs
                                         fps, size_wh)
            if not self.video.isOpened():
                raise DataError(os.path.join(tmp, VIDEO_FILE), f"OpenCV cannot write {FOURCC} MP4 here")

    def write(self, items: Sequence[FrameItem], colors: Sequence[Array], dets: Sequence[dict[str, Array]],
              geoms: Sequence[Geometry]) -> int:
        for item, color, det, geometry in zip(items, colors, dets, geoms):
            record: dict[str, Any] = {"frame": item.index, "time_s": item.time_s,
                                      "detections": detection_list(det, self.table)}
            self.lines.write(json.dumps(record, allow_nan=False) + "\n")
            if self.video is not None:
                image = draw_detections(color, geometry.input_intrinsics.K, det, self.table)
                self.video.write(cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
            self.detections += len(record["detections"])
            self.done_s.append(time.perf_counter())
        return len(items)

    def close(self) -> None:
        self.lines.close()
        if self.video is not None:
            self.video.release()


def run_stream(capture: Capture, source: Callable[[dict[str, Any]], dict[str, torch.Tensor]], out_dir: StrPath,
               geometry_of: GeometryRule, *, decode_kwargs: dict[str, Any], batch_size: int = 1,
               device: torch.device | str = "cpu", overlays: bool = True, run_info: dict[str, Any] | None = None,
               force: bool = False, inputs: Iterable[StrPath] = (), progress: bool = True,
               table: categories.CategoryTable = categories.NOCS) -> dict[str, Any]:
    """Process every frame of `capture` (a Capture) and publish out_dir (module docstring).
    geometry_of: the run's GeometryRule (called once per frame size). Returns the run record
    (infer_config.json) with "frames", "detections", "stopped" (Ctrl-C ended the stream) and
    "frames_per_s" (whole stream, from opening to the last frame done) and
    "steady_frames_per_s" (steady_rate) added; those two are printed, not written."""
    started = capture.opened_at

    def build(tmp: str) -> dict[str, Any]:
        geometry = geometry_of(capture.name, *capture.size_wh)
        writer = StreamWriter(tmp, capture.fps, capture.size_wh, overlays, table)
        infer = lambda got: decode_batch(source, got[3], got[0], got[2], decode_kwargs, device)  # noqa: E731
        write = lambda got, dets: writer.write(got[0], got[1], dets, got[2])                      # noqa: E731
        try:
            with first_interrupt_stops() as stop, \
                    tqdm(total=capture.frame_count, desc="fpc-infer", unit="frame", disable=not progress) as bar:
                stream = frame_batches(capture.frames(stop), geometry_of, batch_size, device)
                with contextlib.closing(overlapped(stream, infer, write)) as stages:
                    for done in stages:
                        bar.update(done)
        finally:
            writer.close()
        frames = len(writer.done_s)
        if frames == 0:          # stopped before any frame was done: nothing to publish
            raise KeyboardInterrupt
        if not stop.is_set() and capture.frame_count is not None and frames < capture.frame_count:
            tqdm.write(f"warning: {capture.name}: {frames} frame(s) decoded of the {capture.frame_count} "
                       "it states", file=sys.stderr)
        record = dict(run_info or {})
        record.update({"stream": capture.name, "live": capture.live, "stream_fps": capture.fps,
                       "frames": frames, "stopped": stop.is_set(), "device": str(device), "batch": batch_size,
                       "input_size_wh": list(geometry.input_wh), "processed_size_wh": list(geometry.processed_wh),
                       "intrinsics": geometry.input_intrinsics.as_dict(), "intrinsics_source": geometry.source,
                       "intrinsics_rule": geometry_of.describe(), "decode": dict(decode_kwargs),
                       "files": [f for f in (VIDEO_FILE if overlays else None, DETECTIONS_FILE) if f]})
        with open(os.path.join(tmp, CONFIG_FILE), "w", encoding="utf-8") as f:
            json.dump(record, f, indent=1)
        record.update({"detections": writer.detections,
                       "frames_per_s": frames / max(writer.done_s[-1] - started, 1e-9),
                       "steady_frames_per_s": steady_rate(writer.done_s)})
        return record

    try:
        return publish_folder(out_dir, build, force, inputs, COMMAND)
    finally:
        capture.release()
