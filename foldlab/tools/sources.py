"""Where ``foldlab monitor`` gets its frames: video files, frame folders, cameras, streams, and a guard
that never lets a camera hang the monitor silently.

* :class:`FrameSource`: one camera's frames as (H, W, 3) uint8 RGB, from a video file, a frame folder, a
  camera index (``0``) or a stream URL (``rtsp://...``). A frame that cannot be decoded raises
  :class:`CorruptFrame` and the source goes on with the next one.
* :class:`IterSource` (any iterable of frames, e.g. a generator) and :class:`LoopSource` (a recording read
  over and over: a long stream for soak tests) behave the same.
* :class:`CameraSet` reads one frame of every camera at a time. With a ``timeout`` each camera is read by its
  own thread, so a camera whose next frame does not arrive is *reported* ("camera cam1: no frame for 5.0 s,
  waiting (1 of 3)"), waited for a bounded number of times, and then given up on: ``read`` returns None and
  ``stopped`` says which camera stalled. A corrupt frame (decode failure, not (H, W, 3) uint8, all NaN) is
  reported with its camera and index and replaced by that camera's previous frame, which keeps the cameras in
  step and gives one progress value per frame of the stream, as a monitoring user reads it; a corrupt first
  frame has nothing to repeat, so that frame of every camera is skipped. Both are counted.

The single-camera readers live in :mod:`foldlab.tools.frame_readers`, the camera set in
:mod:`foldlab.tools.camera_set`; this module gathers them under the one name the monitor imports.
"""

from foldlab.tools.camera_set import STALLED_STATUS, CameraSet, SourceStalled
from foldlab.tools.frame_readers import (
    CorruptFrame,
    FrameSource,
    IterSource,
    LoopSource,
    Source,
    frame_problem,
    open_source,
)

__all__ = [
    "STALLED_STATUS",
    "CameraSet",
    "CorruptFrame",
    "FrameSource",
    "IterSource",
    "LoopSource",
    "Source",
    "SourceStalled",
    "frame_problem",
    "open_source",
]
