"""The one door from a checkpoint to a scorer: checkpoint -> dataset -> experts -> progress estimator.

>>> session = open_session("runs/quickstart/checkpoints/best.ckpt")   # experts of the training dataset
>>> session.score_frames(frames)          # (V, T, H, W, 3) uint8 RGB -> progress (T,)
>>> stream = session.stream(); stream.update(session.embed_images(views))   # one frame at a time

``evaluate``, ``progress``, ``monitor``, ``interpret``, the RL reward and the Python API (:mod:`foldlab.api`)
all open one: a :class:`Session` holds the scoring options, the embedder (:mod:`foldlab.embed`), the dataset
index whose experts define progress (by default the one the checkpoint was trained on, read with the
training run's split seed, so the drawn experts are the run's), the expert demos, the cameras the input
streams are, and the :class:`foldlab.progress.ProgressEstimator` over the experts' embeddings of those
cameras. Plugins (``./plugins/``, ``FOLDLAB_PLUGINS``, entry points) are loaded by the embedder before the
checkpoint's model is built, so a plugin backbone, miner or aligner works from Python as from the CLI.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from foldlab.aligners.base import Aligner
from foldlab.bundle import BundleEmbedder, is_bundle, open_bundle
from foldlab.data import Demo, DemoIndex, load_dataset, read_demo_frames, read_id_list
from foldlab.embed import CameraMismatchError, Embedder
from foldlab.errors import FoldlabError
from foldlab.fusion.experts import ExpertFusion
from foldlab.outputs import jsonable, progress_bar
from foldlab.progress import ProgressEstimator, ProgressStream

__all__ = [
    "ScoringOptions",
    "Session",
    "SessionError",
    "build_estimator",
    "load_index_for",
    "open_model",
    "open_session",
    "resolve_options",
    "scoring_record",
    "select_cameras",
    "session_for",
]

AlignerSpec = str | Mapping[str, Any] | Aligner
FusionSpec = str | Mapping[str, Any] | ExpertFusion


class SessionError(FoldlabError):
    """A session that cannot be opened as asked (no dataset, no experts, a bad option)."""


# The aligner's step options that ScoringOptions carries, with the type the aligner takes each as: they belong
# to the aligner they are applied to (an aligner given drops the recorded ones).
STEP_FIELDS: dict[str, type] = {"max_step": int, "free_step": int, "step_penalty": float}


@dataclass
class ScoringOptions:
    """How progress is scored; recorded beside every result.

    aligner / fusion: ``ALIGNERS`` / ``FUSIONS`` specs (name, mapping or class_path), as the progress API
    takes.
    max_step, free_step, step_penalty: the aligner's step (``progress_dtw``: steps up to ``max_step``
    expert frames, the paper's 10; those beyond ``free_step`` cost ``step_penalty`` per frame); ``None``
    keeps the aligner's own (or its spec's) value.
    cameras: multi-camera fusion (``mean``, ``concat``, ``per_camera``); coordinate: the expert progress
    coordinate; band: the confidence band (``calibrated``, ``mad``, or None: calibrated given 2 experts;
    :mod:`foldlab.fusion.band`); smooth: the trailing mean's window over the embeddings, in frames (1: none;
    :mod:`foldlab.progress`).
    """

    error: ClassVar[type[FoldlabError]] = SessionError

    aligner: AlignerSpec = "progress_dtw"
    fusion: FusionSpec = "paper"
    max_step: int | None = None
    free_step: int | None = None
    step_penalty: float | None = None
    cameras: str = "per_camera"  # each camera aligned on its own: beat mean on both sets (README "Training")
    coordinate: str = "arc_length"  # label-free; beat the paper's time on 7 checkpoints (README "Training")
    band: str | None = None
    smooth: int = 1

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> Any:
        """Options from a config mapping; an unknown key is an error naming the accepted ones."""
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(values) - set(names))
        if unknown:
            raise cls.error(
                f"evaluation option(s) {', '.join(unknown)} not known; accepted: {', '.join(names)}"
            )
        return cls(**{k: v for k, v in values.items() if v is not None})

    def aligner_spec(self) -> AlignerSpec:
        """The aligner spec with the step options (``max_step``, ...) applied (a name becomes a mapping)."""
        spec = self.aligner
        steps = self.step_options()
        if not steps:
            return spec
        if isinstance(spec, str):
            return {"name": spec, **steps}
        if isinstance(spec, Mapping):
            spec = dict(spec)
            if "class_path" in spec:
                spec["init_args"] = {**dict(spec.get("init_args") or {}), **steps}
            else:
                spec.update(steps)
            return spec
        given = ", ".join(f"{k}={v}" for k, v in steps.items())
        raise self.error(
            f"{given} cannot be applied to an aligner object {spec!r}; set it on the aligner itself"
        )

    def step_options(self) -> dict[str, Any]:
        """The step options given (not None), as the aligner takes them."""
        return {k: kind(getattr(self, k)) for k, kind in STEP_FIELDS.items() if getattr(self, k) is not None}

    def scoring(self) -> ScoringOptions:
        """Only the scoring fields (a subclass's extra fields dropped)."""
        return ScoringOptions(**{f.name: getattr(self, f.name) for f in fields(ScoringOptions)})

    def record(self) -> dict[str, Any]:
        """Every field as JSON (the aligner with the step options applied)."""
        d = asdict(self)
        d["aligner"] = jsonable(self.aligner_spec())
        d["fusion"] = jsonable(self.fusion)
        return d


def scoring_record(values: Mapping[str, Any]) -> dict[str, Any]:
    """The scoring fields of a config's ``evaluate_args``, as plain data: what a checkpoint of the run records
    (:data:`foldlab.checkpoint.SCORING_KEY`), so that it is scored that way unless told otherwise."""
    names = {f.name for f in fields(ScoringOptions)}
    return {k: jsonable(v) for k, v in values.items() if k in names and v is not None}


def resolve_options(
    given: Mapping[str, Any] | None, recorded: Mapping[str, Any] | None, cls: type = ScoringOptions
) -> Any:
    """The scoring options of a checkpoint (a ``cls``): each field the caller gave, else what the run that
    wrote the checkpoint was scored with (``recorded``), else the default. An aligner given replaces the
    recorded one together with its step options (``max_step``, ...), which belong to it."""
    given = {k: v for k, v in (given or {}).items() if v is not None}
    names = {f.name for f in fields(cls)}
    recorded = {k: v for k, v in (recorded or {}).items() if k in names}  # a newer foldlab's extras: ignored
    if "aligner" in given:
        recorded = {k: v for k, v in recorded.items() if k not in STEP_FIELDS}
    return cls.from_mapping({**recorded, **given})


@dataclass
class Session:
    """A loaded checkpoint (or exported bundle) with its experts: what every scorer of foldlab needs.

    ``cameras`` are the training cameras the input streams are, in input order (all of them by default);
    ``experts`` the expert demos, in the estimator's order. A bundle (:mod:`foldlab.bundle`) has no dataset:
    its ``index`` is None and ``experts`` empty; its experts' embeddings and coordinates come with it.
    """

    options: ScoringOptions
    embedder: Embedder | BundleEmbedder
    index: DemoIndex | None
    experts: list[Demo]
    estimator: ProgressEstimator
    cameras: list[str]
    expert_embeddings: list[np.ndarray] = field(default_factory=list, repr=False)

    def stream(self) -> ProgressStream:
        """A fresh streaming progress state (online aligner over the experts)."""
        return self.estimator.stream()

    def embed_images(self, images: np.ndarray) -> np.ndarray:
        """One frame of every camera, (V, H, W, 3) uint8 RGB -> (V, d)."""
        self.embedder.check_cameras(len(images), expected=self.cameras, what="frame")
        return self.embedder.embed_images(images)

    def embed(self, frames: np.ndarray) -> np.ndarray:
        """(V, T, H, W, 3) uint8 RGB frames of the session's cameras -> (V, T, d) float32 embeddings."""
        frames = np.asarray(frames)
        if frames.ndim == 5:
            self.embedder.check_cameras(frames.shape[0], expected=self.cameras, what="frames")
        return self.embedder.embed_frames(frames)

    def score_embeddings(self, embeddings: np.ndarray) -> np.ndarray:
        """Progress (T,) of (V, T, d) embeddings of the session's cameras."""
        return np.asarray(self.estimator.score(embeddings), dtype=np.float64)

    def score_frames(self, frames: np.ndarray) -> np.ndarray:
        """Progress (T,) of (V, T, H, W, 3) uint8 RGB frames of the session's cameras."""
        return self.score_embeddings(self.embed(frames))

    def embed_demo(self, demo: Demo, *, cache: bool = True) -> np.ndarray:
        """(V, T, d) embeddings of a :class:`foldlab.data.Demo`'s cameras, taken by the session's camera names
        when it has them all, else in order. ``cache``: through the checkpoint embedder's embedding cache
        (:meth:`foldlab.embed.Embedder.embed_demo`); otherwise, as for a bundle, the frames are read and
        embedded."""
        names = list(demo.cameras)
        chosen = [names.index(c) for c in self.cameras] if set(self.cameras) <= set(names) else None
        if cache and isinstance(self.embedder, Embedder):
            emb = self.embedder.embed_demo(demo)
            return emb if chosen is None else emb[chosen]
        cameras = None if chosen is None else self.cameras
        return self.embed(read_demo_frames(demo, size=self.embedder.image_size, cameras=cameras))

    def score_demo(self, demo: Demo) -> np.ndarray:
        """Progress (T,) of a :class:`foldlab.data.Demo` (:meth:`embed_demo`, embeddings cached)."""
        return self.score_embeddings(self.embed_demo(demo))


def select_cameras(
    training: Sequence[str], names: Sequence[str] | None, given: int | None = None
) -> list[int]:
    """Positions of ``names`` among the ``training`` cameras (all of them when ``names`` is None).

    ``given`` is the number of input streams; it must equal the number of cameras selected.
    """
    training = list(training)
    if names:
        unknown = [n for n in names if n not in training]
        if unknown:
            raise CameraMismatchError(
                f"camera(s) {', '.join(unknown)} not among the training cameras ({', '.join(training)})"
            )
        picked = [training.index(n) for n in names]
    else:
        picked = list(range(len(training)))
    if given is not None and given != len(picked):
        chosen = [training[i] for i in picked]
        raise CameraMismatchError(
            f"{given} video stream(s) given, but the model's experts have {len(picked)} camera(s) "
            f"({', '.join(chosen)}); give one video per training camera in that order, or name the cameras "
            f"the videos are with --camera-names (one of {', '.join(training)} each)"
        )
    return picked


def load_index_for(
    embedder: Embedder, data: str | Path | None = None, experts_file: str | Path | None = None
) -> DemoIndex:
    """The dataset a checkpoint is scored on: ``data`` or the training root recorded in the checkpoint,
    read with the training run's split seed and fractions (so the drawn experts and test split are the
    same)."""
    dm = dict(embedder.info.datamodule or {})
    root = data if data is not None else dm.get("root")
    if root is None:
        raise SessionError("the checkpoint does not record its dataset root; pass --data DIR")
    root = Path(root).expanduser()
    if not root.exists():
        hint = "" if data is not None else " (the root recorded in the checkpoint)"
        raise SessionError(f"{root}: dataset folder not found{hint}; pass --data DIR (DATA.md layout)")
    kwargs: dict[str, Any] = {}
    for key in ("fps", "seed", "expert_fraction", "layout"):
        if dm.get(key) is not None:
            kwargs[key] = dm[key]
    if dm.get("split_fractions") is not None:
        kwargs["split_fractions"] = tuple(dm["split_fractions"])
    index = load_dataset(root, **kwargs)
    if experts_file is not None:
        index.experts = _read_experts(Path(experts_file), index)
    else:
        # The experts the training run used, when its data module recorded them and they are in this dataset.
        recorded = (embedder.info.datamodule_state or {}).get("experts")
        if recorded and all(i in index.demos for i in recorded):
            index.experts = [str(i) for i in recorded]
    return index


def _read_experts(path: Path, index: DemoIndex) -> list[str]:
    if not path.is_file():
        raise SessionError(f"{path}: experts file not found")
    ids = read_id_list(path)
    unknown = [i for i in ids if i not in index.demos]
    if unknown:
        raise SessionError(f"{path}: expert ids not in the dataset {index.root}: {', '.join(unknown[:5])}")
    if not ids:
        raise SessionError(f"{path}: lists no expert ids")
    return ids


def build_estimator(
    expert_embeddings: Sequence[np.ndarray], options: ScoringOptions, experts: Sequence[Demo] = ()
) -> ProgressEstimator:
    """A ``ProgressEstimator`` over the experts' (V, M, d) embeddings with the options' aligner and fusion.

    ``coordinate: expert_labels`` labels each expert frame with that expert's own ``progress.csv`` (a few
    labelled expert demos instead of none); ``experts`` are then the expert demos, in the same order.
    """
    coordinate: str | list[np.ndarray] = options.coordinate
    if coordinate == "expert_labels":
        missing = [d.id for d in experts if d.progress is None]
        if missing or len(experts) != len(expert_embeddings):
            raise options.error(
                f"coordinate expert_labels needs a progress.csv for every expert; missing for: "
                f"{', '.join(missing) or '(experts not given)'}. Use coordinate time, arc_length or consensus"
            )
        coordinate = [np.asarray(d.progress, dtype=np.float64) for d in experts]
    return ProgressEstimator(
        list(expert_embeddings),
        aligner=options.aligner_spec(),
        fusion=options.fusion,
        cameras=options.cameras,
        coordinate=coordinate,
        band=options.band,
        smooth=options.smooth,
    )


def session_for(
    embedder: Embedder,
    index: DemoIndex,
    options: ScoringOptions | None = None,
    *,
    camera_names: Sequence[str] | None = None,
    streams: int | None = None,
    progress_bar_enabled: bool | None = None,
) -> Session:
    """A session on a loaded embedder and dataset: embed the experts (cached) of the chosen cameras and
    build the estimator. ``streams`` is the number of input cameras, checked against ``camera_names``.
    Without ``options``, the checkpoint's run's scoring (else the defaults)."""
    if options is None:
        options = resolve_options(None, getattr(getattr(embedder, "info", None), "scoring", None))
    embedder.check_cameras(list(index.cameras), what=f"dataset {index.root}")
    picked = select_cameras(index.cameras, camera_names, streams)
    experts = index.expert_demos()
    if not experts:
        raise SessionError(
            f"{index.root}: no expert demos to measure progress against (write experts.txt, "
            "or keep expert_fraction > 0)"
        )
    bar = progress_bar(experts, "embed experts", len(experts), progress_bar_enabled)
    embs = [embedder.embed_demo(d)[picked] for d in bar]
    estimator = build_estimator(embs, options, experts)
    return Session(options, embedder, index, experts, estimator, [index.cameras[i] for i in picked], embs)


def open_model(
    ckpt: str | Path,
    *,
    data: str | Path | None = None,
    experts_file: str | Path | None = None,
    device: str = "cpu",
    cache_dir: str | Path | None = None,
    trust: bool | None = None,
    required: bool = True,
) -> tuple[Embedder, DemoIndex | None]:
    """The first half of a session: the checkpoint's embedder and its dataset. With ``required=False`` a
    dataset that cannot be found (none given, the recorded one gone) gives ``None`` instead of an error, for
    tools that need the model alone (``foldlab interpret`` on a video)."""
    embedder = Embedder.from_checkpoint(ckpt, device=device, cache_dir=cache_dir, trust=trust)
    try:
        index = load_index_for(embedder, data, experts_file)
    except SessionError:
        if required or data is not None:
            raise
        return embedder, None
    if embedder.info.cameras is None:
        embedder.info.cameras = list(index.cameras)  # an older checkpoint: its dataset tells the cameras
    return embedder, index


def open_session(
    ckpt: str | Path,
    *,
    data: str | Path | None = None,
    experts_file: str | Path | None = None,
    camera_names: Sequence[str] | None = None,
    streams: int | None = None,
    device: str = "cpu",
    cache_dir: str | Path | None = None,
    options: ScoringOptions | Mapping[str, Any] | None = None,
    progress_bar: bool | None = None,
    trust: bool | None = None,
    options_class: type = ScoringOptions,
) -> Session:
    """Load ``ckpt`` (safely: see :meth:`foldlab.embed.Embedder.from_checkpoint` and ``trust``), read the
    experts of ``data`` (default: the training dataset recorded in the checkpoint), embed them (cached) and
    build the progress estimator for ``streams`` input cameras (named by ``camera_names``).

    ``options``: a :class:`ScoringOptions` is used as it is; a mapping (or None) gives only some fields, and
    the others are the ones the checkpoint's run was scored with (:func:`resolve_options`; an
    ``options_class`` instance). ``ckpt`` may also be an exported bundle folder (``foldlab export``): its
    experts and options come with it, so ``data``, ``experts_file`` and ``options`` do not apply."""
    if is_bundle(ckpt):
        return _bundle_session(ckpt, camera_names, streams)
    embedder, index = open_model(
        ckpt, data=data, experts_file=experts_file, device=device, cache_dir=cache_dir, trust=trust
    )
    assert index is not None  # required=True: load_index_for raised otherwise
    if not isinstance(options, ScoringOptions):
        options = resolve_options(options, embedder.info.scoring, options_class)
    return session_for(
        embedder,
        index,
        options,
        camera_names=camera_names,
        streams=streams,
        progress_bar_enabled=progress_bar,
    )


def _bundle_session(path: str | Path, camera_names: Sequence[str] | None, streams: int | None) -> Session:
    bundle = open_bundle(path)
    picked = select_cameras(bundle.cameras, camera_names, streams)
    opts = bundle.options
    estimator = bundle.estimator(picked)
    options = ScoringOptions(aligner=opts["aligner"], fusion=opts["fusion"], cameras=opts["cameras"],
                             coordinate="bundle", smooth=estimator.smooth)
    experts = [e[picked] for e in bundle.experts]
    return Session(options, bundle.embedder, None, [], estimator, [bundle.cameras[i] for i in picked],
                   experts)
