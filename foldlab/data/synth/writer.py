"""Writing a synthetic dataset to disk in the DATA.md layout, demos rendered in parallel.

::

    <root>/<demo_id>/cam0.mp4 cam1.mp4 cam2.mp4   mp4v, 10 fps, size x size
    <root>/<demo_id>/progress.csv                 frame,progress,phase
    <root>/<demo_id>/meta.json                    fps, scenario, seed, index, split, shirt, phases,
                                                  quality, off_track (spans), look, ...
    <root>/experts.txt                            the clean nominal training demos (5%, at least 3)
    <root>/splits.json                            train / val (nominal) and test (every scenario)
    <root>/synth.json                             how it was generated (preset, seed, size, counts)

Demo ``index`` of a dataset with ``seed`` draws everything from ``SeedSequence([seed, index])``, so a
dataset is the same whatever the number of workers. It is built in ``<root>.partial-<pid>`` and renamed
into place at the end: an interrupted run leaves no half-written ``root``.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import shutil
import sys
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from foldlab.data.format import (
    EXPERTS_FILE,
    META_FILE,
    PROGRESS_FILE,
    SPLITS,
    SPLITS_FILE,
    format_id_list,
    format_meta,
    format_progress_csv,
    format_splits,
    video_file_name,
)
from foldlab.data.synth.looks import LOOKS
from foldlab.data.synth.presets import PRESETS, Job, Preset, plan
from foldlab.data.synth.render import CAMERAS, Scene, make_scene, render_cameras, render_world
from foldlab.data.synth.scenarios import SCENARIOS, Script, build_script
from foldlab.data.synth.steps import STEP_WEIGHTS
from foldlab.errors import FoldlabError

__all__ = ["FPS", "PRESETS", "Job", "Preset", "SynthError", "build_demo", "generate", "plan", "render_demo"]

FPS = 10
GENERATOR_VERSION = 1


class SynthError(FoldlabError):
    """A synthetic dataset cannot be written where or as asked (existing folder, bad option)."""


# scenarios whose demos are the longest: rendered first
_LONG_SCENARIOS = ("speed", "fold_unfold", "two_people", "fold_redo", "flatten_long", "other_method")


def _round(x: float) -> float:
    return round(float(x), 6)


def build_demo(
    job: Job, seed: int, size: int, frame_scale: float, world_scale: float = 1.5, look: str = "train"
) -> tuple[Scene, Script, np.random.Generator]:
    """A demo's scene, script and camera-noise generator, all drawn from
    ``SeedSequence([seed, job.index])``; ``look`` names the ranges (:mod:`.looks`) the scene is drawn from."""
    if look not in LOOKS:
        raise SynthError(f"unknown synth look {look!r}; accepted: {', '.join(LOOKS)}")
    world = int(round(size * world_scale))
    scene_ss, script_ss, noise_ss = np.random.SeedSequence([seed, job.index]).spawn(3)
    scene = make_scene(np.random.default_rng(scene_ss), job.scenario, world, size, LOOKS[look])
    script = build_script(
        job.scenario,
        job.variant,
        scene.shape,
        world,
        np.random.default_rng(script_ss),
        frame_scale,
        clean=job.expert,
    )
    return scene, script, np.random.default_rng(noise_ss)


def render_demo(
    out_dir: Path,
    job: Job,
    seed: int,
    size: int,
    frame_scale: float,
    world_scale: float = 1.5,
    look: str = "train",
) -> int:
    """Render one demo into ``out_dir`` (created); returns its frame count."""
    scene, script, noise = build_demo(job, seed, size, frame_scale, world_scale, look)
    out_dir.mkdir(parents=True)
    fourcc = cv2.VideoWriter_fourcc(*"mp4v")
    writers = []
    for cam in CAMERAS:
        path = out_dir / video_file_name(cam, ".mp4")
        vw = cv2.VideoWriter(str(path), fourcc, float(FPS), (size, size))
        if not vw.isOpened():
            raise SynthError(
                f"OpenCV cannot write {path} with codec 'mp4v'; this OpenCV build lacks an mp4 encoder"
            )
        writers.append(vw)
    try:
        for state in script.frames:
            img, _ = render_world(scene, state, script.shoulders)
            for vw, frame in zip(writers, render_cameras(scene, img, noise), strict=True):
                vw.write(frame)
    finally:
        for vw in writers:
            vw.release()
    progress = [_round(s.progress) for s in script.frames]
    (out_dir / PROGRESS_FILE).write_text(format_progress_csv(progress, [s.phase for s in script.frames]))
    phases: list[dict[str, Any]] = []
    for t, s in enumerate(script.frames):
        if phases and phases[-1]["phase"] == s.phase:
            phases[-1]["end"] = t
        else:
            phases.append({"phase": s.phase, "start": t, "end": t})
    meta = {
        "fps": FPS,
        "scenario": job.scenario,
        "seed": seed,
        "index": job.index,
        "variant": job.variant % 2,
        "split": job.split,
        "expert": job.expert,
        "clean": job.expert,
        "num_frames": len(script.frames),
        "size": size,
        "cameras": list(CAMERAS),
        "final_progress": _round(script.frames[-1].progress),
        "max_progress": _round(max(s.progress for s in script.frames)),
        "step_weights": script.weights,
        "phases": phases,
        **scene.info,
        **script.info,
        "generator": f"foldlab.data.synth/{GENERATOR_VERSION}",
    }
    (out_dir / META_FILE).write_text(format_meta(meta))
    return len(script.frames)


def _work(args: tuple[Path, Job, int, int, float, float, str]) -> tuple[str, int]:
    root, job, seed, size, frame_scale, world_scale, look = args
    return job.demo_id, render_demo(root / job.demo_id, job, seed, size, frame_scale, world_scale, look)


def _init_worker() -> None:
    cv2.setNumThreads(1)  # one demo per process; OpenCV's own threads would only contend for the cores


def _context() -> multiprocessing.context.BaseContext:
    """Worker processes that start clean: a fork of a process that has run OpenCV can deadlock in
    OpenCV's thread pool, so fork from a fresh server that has only imported this module (else spawn)."""
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload([__name__])
        return ctx
    return multiprocessing.get_context("spawn")


def _main_importable() -> bool:
    """Whether new worker processes can set up ``__main__`` (they re-run its file, if it has one)."""
    main = sys.modules.get("__main__")
    if getattr(getattr(main, "__spec__", None), "name", None):
        return True
    path = getattr(main, "__file__", None)
    return path is None or os.path.isfile(path)


def _check_root(root: Path, force: bool) -> bool:
    """Whether ``root`` exists and will be replaced; raises where it must not be touched."""
    if not root.exists():
        return False
    if not root.is_dir():
        raise SynthError(f"synth output {root} exists and is not a folder; choose another path")
    if not any(root.iterdir()):
        return True
    if not force:
        raise SynthError(
            f"synth output {root} exists and is not empty; pass --force (force=True) to replace it"
        )
    if not (root / "synth.json").is_file():
        raise SynthError(
            f"refusing to replace {root}: it has no synth.json, so it is not a dataset written by "
            "foldlab synth (remove it yourself, or choose another path)"
        )
    return True


def _resolve_preset(
    preset: str | Preset,
    size: int | None,
    train: int | None = None,
    val: int | None = None,
    look: str | None = None,
) -> tuple[str, Preset]:
    """The preset's name (``"custom"`` for a :class:`Preset`) and its settings, ``size``, ``train``, ``val``
    and ``look`` applied."""
    if isinstance(preset, str):
        if preset not in PRESETS:
            raise SynthError(f"unknown synth preset {preset!r}; accepted: {', '.join(PRESETS)}")
        name, cfg = preset, PRESETS[preset]
    elif isinstance(preset, Preset):
        name, cfg = "custom", preset
    else:
        raise SynthError(f"synth preset must be a name ({', '.join(PRESETS)}) or a Preset, got {preset!r}")
    if size is not None:
        if int(size) != size or size < 32 or size > 1024 or size % 2:
            # mp4v crops odd sides to the even size below, so the video would not be size x size
            raise SynthError(f"synth --size must be an even integer from 32 to 1024 pixels, got {size!r}")
        cfg = replace(cfg, size=int(size))
    for field, count, least in (("train", train, 1), ("val", val, 0)):
        if count is None:
            continue
        if isinstance(count, bool) or int(count) != count or not least <= count <= 10_000:
            raise SynthError(f"synth --{field} must be an integer from {least} to 10000 demos, got {count!r}")
        cfg = replace(cfg, **{field: int(count)})
    if look is not None:
        if look not in LOOKS:
            raise SynthError(f"synth --look must be one of {', '.join(LOOKS)}, got {look!r}")
        cfg = replace(cfg, look=look)
    if cfg.look not in LOOKS:
        raise SynthError(f"synth preset look must be one of {', '.join(LOOKS)}, got {cfg.look!r}")
    return name, cfg


def _check_counts(workers: int | None, seed: int) -> None:
    if workers is not None and (int(workers) != workers or workers < 1):
        raise SynthError(f"synth --workers must be a positive integer, got {workers!r}")
    if int(seed) != seed or seed < 0:
        raise SynthError(f"synth --seed must be a non-negative integer, got {seed!r}")


def _worker_count(workers: int | None, num_jobs: int) -> int:
    """Processes to render with: ``workers`` (default: the CPUs available), at most one per demo, and 1
    where worker processes could not start (warned)."""
    if workers is None:
        workers = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    workers = max(1, min(int(workers), num_jobs))
    if workers > 1 and not _main_importable():
        warnings.warn(
            "foldlab synth: the main script cannot be re-imported by worker processes "
            "(code read from stdin?); rendering in this process",
            stacklevel=3,  # the caller of generate
        )
        workers = 1
    return workers


def _render_all(
    partial: Path, jobs: list[Job], cfg: Preset, seed: int, workers: int, desc: str, progress: bool
) -> dict[str, int]:
    """Render every demo into ``partial`` (with ``workers`` processes); returns each demo's frame count."""
    # the longest demos first, so that no worker is left with a long one at the end
    order = sorted(jobs, key=lambda j: (j.scenario not in _LONG_SCENARIOS, j.index))
    tasks = [(partial, j, seed, cfg.size, cfg.frame_scale, cfg.world_scale, cfg.look) for j in order]
    from tqdm.auto import tqdm

    bar = tqdm(total=len(tasks), desc=desc, unit="demo", disable=not progress, file=sys.stderr)
    frames: dict[str, int] = {}
    if workers == 1:
        for t in tasks:
            demo_id, n = _work(t)
            frames[demo_id] = n
            bar.update()
    else:
        # an executor, not a Pool: a worker that dies raises BrokenProcessPool instead of hanging
        with ProcessPoolExecutor(workers, mp_context=_context(), initializer=_init_worker) as ex:
            futures = [ex.submit(_work, t) for t in tasks]
            try:
                for fut in as_completed(futures):
                    demo_id, n = fut.result()
                    frames[demo_id] = n
                    bar.update()
            except BaseException:
                ex.shutdown(wait=True, cancel_futures=True)
                raise
    bar.close()
    return frames


def _write_index(
    partial: Path, jobs: list[Job], name: str, cfg: Preset, seed: int, frames: dict[str, int]
) -> None:
    """The dataset's splits.json, experts.txt and synth.json (how it was generated)."""
    splits = {s: [j.demo_id for j in jobs if j.split == s] for s in SPLITS}
    (partial / SPLITS_FILE).write_text(format_splits(splits))
    experts = [j.demo_id for j in jobs if j.expert]
    comment = "clean nominal training demos (no pauses, steady speed), written by foldlab synth"
    (partial / EXPERTS_FILE).write_text(format_id_list(experts, comment))
    info = {
        "generator": f"foldlab.data.synth/{GENERATOR_VERSION}",
        "preset": name,
        "config": asdict(cfg),
        "seed": seed,
        "fps": FPS,
        "cameras": list(CAMERAS),
        "scenarios": list(SCENARIOS),
        "step_weights": STEP_WEIGHTS,
        "num_demos": len(jobs),
        "num_frames": sum(frames.values()),
    }
    (partial / "synth.json").write_text(json.dumps(info, indent=1, sort_keys=True) + "\n")


def _move_into_place(partial: Path, root: Path, replacing: bool) -> None:
    """Rename the finished ``partial`` to ``root``, replacing the old dataset there only now."""
    if replacing and any(root.iterdir()):
        old = root.parent / f"{root.name}.old-{os.getpid()}"
        root.rename(old)
        partial.rename(root)
        shutil.rmtree(old)
    else:
        if replacing:
            root.rmdir()  # empty
        partial.rename(root)


def generate(
    root: str | os.PathLike,
    preset: str | Preset = "default",
    seed: int = 0,
    size: int | None = None,
    workers: int | None = None,
    force: bool = False,
    progress: bool = True,
    train: int | None = None,
    val: int | None = None,
    look: str | None = None,
) -> Path:
    """Generate a synthetic multi-camera folding dataset at ``root`` (DATA.md layout) and return its path.

    Args:
        root: output folder; must be missing or empty, or (with ``force``) an earlier ``foldlab synth``
            output, which is replaced only once the new dataset is complete.
        preset: ``"quick"`` (30 short 64 px demos, for tests), ``"default"`` (60 train, 10 val, 42 test at
            128 px), ``"shifted"`` (8 train, 6 val, 23 test at 160 px, every look outside the training
            ranges: :mod:`.looks`), ``"camera"`` (8, 6, 23 at 96 px: the training scene through other
            cameras, with blur, shake, exposure drift and JPEG), or a :class:`Preset`.
        seed: the same seed gives the same dataset (byte-identical csv/json, identical decoded frames).
        size: frame side in pixels (default: the preset's).
        workers: processes rendering demos in parallel (default: the CPUs available; 1 = in this process).
        force: replace an existing dataset at ``root``.
        progress: show a tqdm progress bar.
        train, val: how many training / validation demos (default: the preset's). The test split stays
            the preset's; the experts are the first 5% of the training demos (at least 3).
        look: the ranges every demo's look is drawn from (:data:`.looks.LOOKS`; default: the preset's).
    """
    name, cfg = _resolve_preset(preset, size, train, val, look)
    _check_counts(workers, seed)
    root = Path(root).expanduser().absolute()
    replacing = _check_root(root, force)
    jobs = plan(cfg)
    workers = _worker_count(workers, len(jobs))

    partial = root.parent / f"{root.name}.partial-{os.getpid()}"
    if partial.exists():  # left by a crashed earlier call of this very process
        shutil.rmtree(partial)
    partial.mkdir(parents=True)
    try:
        frames = _render_all(partial, jobs, cfg, int(seed), workers, f"synth {name}", progress)
        _write_index(partial, jobs, name, cfg, int(seed), frames)
        _move_into_place(partial, root, replacing)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    return root
