"""FrameCache: content, location, rebuild on change, and safety against a build killed half way."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import tiny_frame, write_video

from foldlab.data import DatasetError, FrameCache, load_dataset, read_demo_frames

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def data(tiny_dataset: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(tiny_dataset, tmp_path / "data"))


def test_frames_match_decoding_and_are_read_only(tiny_dataset: Path, _isolated_frame_cache: Path) -> None:
    index = load_dataset(tiny_dataset)
    cache = FrameCache(index, 16)
    assert cache.prepare(progress=False) == 6
    assert cache.prepare(progress=False) == 0  # all built: nothing to do
    arr = cache.frames("demo_003")
    assert arr.shape == (3, 20, 16, 16, 3) and arr.dtype == np.uint8
    assert isinstance(arr, np.memmap) and not arr.flags.writeable
    np.testing.assert_array_equal(arr, read_demo_frames(index.demos["demo_003"], 16, index.cameras))
    path = cache.path("demo_003")
    assert _isolated_frame_cache in path.parents  # $FOLDLAB_CACHE, not the dataset
    assert tiny_dataset not in path.parents


def test_changed_video_rebuilds(data: Path) -> None:
    index = load_dataset(data)
    old = FrameCache(index, 16)
    old.prepare(progress=False)
    before = np.array(old.frames("demo_000"))
    old_path = old.path("demo_000")
    cam = data / "demo_000" / "cam1.mp4"
    write_video(cam, [255 - tiny_frame(t, 1) for t in range(20)])
    st = cam.stat()
    os.utime(cam, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))  # a coarse-mtime file system would hide it
    index = load_dataset(data)
    new = FrameCache(index, 16)
    assert new.path("demo_000") != old_path and not new.is_built("demo_000")
    after = new.frames("demo_000")
    np.testing.assert_array_equal(after[0], before[0])  # cam0 unchanged
    assert np.abs(after[1].astype(int) - before[1].astype(int)).mean() > 50  # cam1 inverted
    np.testing.assert_array_equal(after, read_demo_frames(index.demos["demo_000"], 16))
    assert not old_path.exists()  # outdated array removed
    assert new.is_built("demo_001")  # other demos keep theirs


def test_changed_resolution_builds_another_array(tiny_dataset: Path) -> None:
    index = load_dataset(tiny_dataset)
    a, b = FrameCache(index, 16), FrameCache(index, 8)
    assert a.frames("demo_001").shape[-2] == 16 and b.frames("demo_001").shape[-2] == 8
    assert a.path("demo_001") != b.path("demo_001") and a.path("demo_001").exists()


def test_leftover_temp_file_and_truncated_array_are_not_read(tiny_dataset: Path) -> None:
    index = load_dataset(tiny_dataset)
    cache = FrameCache(index, 16)
    final = cache.path("demo_002")
    final.parent.mkdir(parents=True)
    # A build that died: its temp file (pid that no longer runs) holds a valid header and half the data.
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    temp = final.with_name(f"{final.stem}.tmp-{proc.pid}.npy")
    partial = np.lib.format.open_memmap(temp, mode="w+", dtype=np.uint8, shape=(3, 20, 16, 16, 3))
    partial[:1] = 7
    del partial
    assert not cache.is_built("demo_002")
    # A final file cut short (not something os.replace can produce, but a disk can).
    final.write_bytes(temp.read_bytes()[: 4096])
    assert not cache.is_built("demo_002")
    arr = cache.frames("demo_002")
    np.testing.assert_array_equal(arr, read_demo_frames(index.demos["demo_002"], 16))
    assert not temp.exists()  # the dead build's temp file is cleaned up


KILLED_BUILD = """
import sys, time
import foldlab.data.cache as cache_mod
from foldlab.data import FrameCache, load_dataset

real = cache_mod.iter_frames

def slow(*args, **kwargs):
    for i, frame in enumerate(real(*args, **kwargs)):
        if i == 5:
            print("halfway", flush=True)
            time.sleep(120)
        yield frame

cache_mod.iter_frames = slow
FrameCache(load_dataset(sys.argv[1]), 16, cache_dir=sys.argv[2]).frames("demo_004")
"""


def test_build_killed_half_way_is_rebuilt(tiny_dataset: Path, tmp_path: Path) -> None:
    cache_dir = tmp_path / "cache"
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen(
        [sys.executable, "-c", KILLED_BUILD, str(tiny_dataset), str(cache_dir)],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env, text=True,
    )
    try:
        assert proc.stdout.readline().strip() == "halfway", "the build subprocess did not start"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    index = load_dataset(tiny_dataset)
    cache = FrameCache(index, 16, cache_dir=cache_dir)
    final = cache.path("demo_004")
    leftovers = list(final.parent.glob("*.tmp-*.npy"))
    assert not final.exists() and len(leftovers) == 1  # killed mid-build: only the temp file
    assert not cache.is_built("demo_004")
    np.testing.assert_array_equal(cache.frames("demo_004"), read_demo_frames(index.demos["demo_004"], 16))
    assert final.exists() and not leftovers[0].exists()


def test_cache_dir_inside_dataset_is_refused(tiny_dataset: Path) -> None:
    index = load_dataset(tiny_dataset)
    with pytest.raises(DatasetError, match="inside the dataset"):
        FrameCache(index, 16, cache_dir=tiny_dataset / ".cache")
    with pytest.raises(ValueError, match="size"):
        FrameCache(index, 0)


def test_cache_pickles_without_its_arrays(tiny_dataset: Path) -> None:
    import pickle

    cache = FrameCache(load_dataset(tiny_dataset), 32)
    assert cache.frames("demo_000").nbytes > 150_000
    clone = pickle.loads(pickle.dumps(cache))
    assert len(pickle.dumps(cache)) < 30_000  # paths, not the mapped frames
    np.testing.assert_array_equal(clone.frames("demo_000"), cache.frames("demo_000"))
