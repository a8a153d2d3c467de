"""foldlab's data layer: dataset reader, frame cache, time-contrastive sampler and the DataModule.

Import public names from here. The reader is split by job: :mod:`.demo` (the types), :mod:`.format` (the
DATA.md files, read and written), :mod:`.frames` (frame I/O), :mod:`.cameras` (rules every layout shares),
the layouts :mod:`.demo_folder` (DATA.md) and :mod:`.folding` (the paper's dataset), :mod:`.splits`, and
:mod:`.dataset` (``load_dataset`` and its ``LAYOUTS`` table).

The synthetic generator lives in :mod:`foldlab.data.synth` and is imported only when used. The DataModule is
imported lazily too (``from foldlab.data import FoldDataModule`` works), so reading a dataset does not pull in
Lightning.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from foldlab.data.cache import FrameCache, default_cache_dir
from foldlab.data.dataset import LAYOUTS, load_dataset
from foldlab.data.demo import DatasetError, DatasetWarning, Demo, DemoIndex
from foldlab.data.demo_folder import read_demo_folder, read_recording
from foldlab.data.format import FRAME_EXTENSIONS, VIDEO_EXTENSIONS, read_id_list, read_progress
from foldlab.data.frames import count_frames, frame_files, iter_frames, read_demo_frames, read_frames
from foldlab.data.splits import write_experts, write_splits

if TYPE_CHECKING:
    from foldlab.data.datamodule import FoldDataModule

__all__ = [
    "FRAME_EXTENSIONS",
    "LAYOUTS",
    "VIDEO_EXTENSIONS",
    "DatasetError",
    "DatasetWarning",
    "Demo",
    "DemoIndex",
    "FoldDataModule",
    "FrameCache",
    "count_frames",
    "default_cache_dir",
    "frame_files",
    "iter_frames",
    "load_dataset",
    "read_demo_folder",
    "read_demo_frames",
    "read_frames",
    "read_id_list",
    "read_progress",
    "read_recording",
    "write_experts",
    "write_splits",
]


def __getattr__(name: str) -> Any:
    if name == "FoldDataModule":
        from foldlab.data.datamodule import FoldDataModule

        return FoldDataModule
    raise AttributeError(f"module 'foldlab.data' has no attribute {name!r}")
