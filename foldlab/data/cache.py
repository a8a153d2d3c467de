"""FrameCache: decode every demo once to a uint8 ``.npy`` at the training resolution, then memory-map it.

Decoding video is the slow part of training on a CPU (a seek lands on a key frame and decodes forward).
The cache holds one (V, T, S, S, 3) uint8 array per demo, cameras in ``index.cameras`` order, so a batch is
a handful of memory reads.

- **Where**: ``cache_dir``, else ``$FOLDLAB_CACHE``, else ``~/.cache/foldlab``; never inside the dataset.
- **Key**: a hash of every source file's (resolved path, size, mtime_ns), the frame count and the resolution,
  so a changed video, frame or resolution gives a new file (the outdated one is removed).
- **Atomic**: an array is written to ``<name>.tmp-<pid>.npy``, fsynced and renamed with ``os.replace`` once
  complete; a build killed half way leaves only a temp file, which is never read and is removed by the next
  build. (This is the one write in foldlab that does not go through :mod:`foldlab.atomic`, see ``_build``.)
"""

from __future__ import annotations

import hashlib
import os
import re
from collections import OrderedDict
from collections.abc import Iterable
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from foldlab.data.demo import DatasetError, Demo, DemoIndex
from foldlab.data.frames import hash_demo_sources, iter_frames
from foldlab.errors import FoldlabError

__all__ = ["FrameCache", "default_cache_dir"]

# Bump when the on-disk format or the decoding changes, so old caches are not read.
CACHE_VERSION = 1
# Open memmaps kept at once; each holds a file descriptor.
MAX_OPEN = 64


def default_cache_dir() -> Path:
    """``$FOLDLAB_CACHE`` if set, else ``~/.cache/foldlab``."""
    env = os.environ.get("FOLDLAB_CACHE")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "foldlab"


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]", "_", name)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class FrameCache:
    """Per-demo frames at ``size x size``, decoded once and memory-mapped read-only.

    >>> cache = FrameCache(index, size=64)
    >>> cache.prepare()                      # optional: build everything now, with a progress bar
    >>> cache.frames("demo_000").shape       # (V, T, 64, 64, 3) uint8, read-only
    """

    def __init__(self, index: DemoIndex, size: int, cache_dir: str | Path | None = None) -> None:
        if not isinstance(size, int) or isinstance(size, bool) or size <= 0:
            raise FoldlabError(f"size={size!r}: expected a positive integer (pixels of the square frames)")
        self.index = index
        self.size = size
        self.cache_dir = Path(cache_dir).expanduser() if cache_dir is not None else default_cache_dir()
        root = index.root.resolve()
        cdir = self.cache_dir.resolve()
        if cdir == root or root in cdir.parents:
            raise DatasetError(
                f"cache_dir={self.cache_dir}: inside the dataset folder {index.root}; choose another"
            )
        self.folder = self.cache_dir / "frames" / hashlib.sha1(str(root).encode()).hexdigest()[:12]
        self._keys: dict[str, str] = {}
        self._open: OrderedDict[str, np.ndarray] = OrderedDict()

    # ------------------------------------------------------------------ keys and paths

    def key(self, demo_id: str) -> str:
        """Hash of the demo's source files (path, size, mtime_ns), frame count, cameras and resolution."""
        if demo_id not in self._keys:
            demo = self._demo(demo_id)
            h = hashlib.sha256(f"v{CACHE_VERSION}|{self.size}|{demo.num_frames}".encode())
            hash_demo_sources(h, demo, self.index.cameras)
            self._keys[demo_id] = h.hexdigest()[:20]
        return self._keys[demo_id]

    def path(self, demo_id: str) -> Path:
        """Where the demo's array lives (whether or not it is built yet)."""
        return self.folder / f"{self._prefix(demo_id)}{self.key(demo_id)}.npy"

    def _prefix(self, demo_id: str) -> str:
        return f"{_safe(demo_id)}-s{self.size}-"

    def _demo(self, demo_id: str) -> Demo:
        try:
            return self.index.demos[demo_id]
        except KeyError:
            raise KeyError(f"demo {demo_id!r} is not in the dataset {self.index.root}") from None

    def _shape(self, demo_id: str) -> tuple[int, ...]:
        return (len(self.index.cameras), self._demo(demo_id).num_frames, self.size, self.size, 3)

    # ------------------------------------------------------------------ reading

    def is_built(self, demo_id: str) -> bool:
        """True when a complete, current array exists for the demo."""
        return self._load(demo_id) is not None

    def _load(self, demo_id: str) -> np.ndarray | None:
        path = self.path(demo_id)
        if not path.exists():
            return None
        try:
            arr = np.load(path, mmap_mode="r")
        except (OSError, ValueError, EOFError):
            return None  # not a complete .npy: rebuild
        if arr.shape != self._shape(demo_id) or arr.dtype != np.uint8:
            return None
        return arr

    def frames(self, demo_id: str) -> np.ndarray:
        """The demo's frames, (V, T, size, size, 3) uint8 RGB, read-only memmap; built on first use."""
        arr = self._open.get(demo_id)
        if arr is not None:
            self._open.move_to_end(demo_id)
            return arr
        arr = self._load(demo_id)
        if arr is None:
            self._build(demo_id, bar=True)
            arr = self._load(demo_id)
            if arr is None:  # pragma: no cover - a concurrent writer removed it
                raise RuntimeError(f"{self.path(demo_id)}: cache file vanished right after it was built")
        self._open[demo_id] = arr
        if len(self._open) > MAX_OPEN:
            self._open.popitem(last=False)
        return arr

    def __getitem__(self, demo_id: str) -> np.ndarray:
        return self.frames(demo_id)

    def __getstate__(self) -> dict:
        # DataLoader workers started by spawn pickle the cache: send paths, not mapped arrays.
        state = self.__dict__.copy()
        state["_open"] = OrderedDict()
        return state

    # ------------------------------------------------------------------ building

    def prepare(self, demo_ids: Iterable[str] | None = None, progress: bool = True) -> int:
        """Build the missing arrays of ``demo_ids`` (default: all demos); returns how many were built."""
        ids = list(self.index.demos) if demo_ids is None else list(demo_ids)
        todo = [d for d in ids if not self.is_built(d)]
        quiet = not progress or not todo
        bar = tqdm(todo, desc=f"caching frames at {self.size}px", unit="demo", disable=quiet)
        for d in bar:
            self._build(d, bar=False)
        return len(todo)

    def _build(self, demo_id: str, bar: bool) -> None:
        demo = self._demo(demo_id)
        final = self.path(demo_id)
        self.folder.mkdir(parents=True, exist_ok=True)
        self._remove_stale_temps(demo_id)
        # Not foldlab.atomic: np.lib.format.open_memmap needs a file name (atomic_open gives a handle),
        # and the temp must carry this process's pid so that a later build can tell a killed build's temp
        # (removed) from a concurrent live one (kept); atomic_write_with's random temp names cannot. The
        # fsync before the rename keeps a crash from leaving a complete-looking array of zeros behind.
        tmp = final.with_name(f"{final.stem}.tmp-{os.getpid()}.npy")
        shape = self._shape(demo_id)
        try:
            out = np.lib.format.open_memmap(tmp, mode="w+", dtype=np.uint8, shape=shape)
            with tqdm(total=shape[0] * shape[1], desc=f"caching {demo_id}", unit="frame", leave=False,
                      disable=not bar) as pbar:
                for v, cam in enumerate(self.index.cameras):
                    frames = iter_frames(demo.cameras[cam], self.size, num_frames=demo.num_frames)
                    for t, frame in enumerate(frames):
                        out[v, t] = frame
                        pbar.update(1)
            out.flush()
            del out
            with open(tmp, "rb+") as f:
                os.fsync(f.fileno())
            os.replace(tmp, final)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        self._remove_outdated(demo_id, keep=final)

    def _remove_stale_temps(self, demo_id: str) -> None:
        # Temp files of builds that were killed: their process is gone.
        pattern = re.compile(re.escape(self._prefix(demo_id)) + r"[0-9a-f]{20}\.tmp-(\d+)\.npy")
        for p in self.folder.glob(f"{self._prefix(demo_id)}*.tmp-*.npy"):
            m = pattern.fullmatch(p.name)
            if m and not _pid_alive(int(m.group(1))):
                p.unlink(missing_ok=True)

    def _remove_outdated(self, demo_id: str, keep: Path) -> None:
        pattern = re.compile(re.escape(self._prefix(demo_id)) + r"[0-9a-f]{20}\.npy")
        for p in self.folder.glob(f"{self._prefix(demo_id)}*.npy"):
            if p != keep and pattern.fullmatch(p.name):
                p.unlink(missing_ok=True)
        self._open.pop(demo_id, None)

    def clear(self) -> None:
        """Remove this dataset's cached arrays (all resolutions); the dataset itself is untouched."""
        self._open.clear()
        if self.folder.exists():
            for p in self.folder.glob("*.npy"):
                p.unlink(missing_ok=True)
