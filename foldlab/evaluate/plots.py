"""Plots on plain arrays: progress over time with frames shown (paper Fig. 7), 2-D projections of a demo's
embeddings coloured by time or by cluster (Figs. 8, 9).

Figures are drawn with matplotlib's object API on an Agg canvas (no pyplot state), so these functions are
safe to call from any thread or a headless machine.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from foldlab.atomic import atomic_write_with
from foldlab.errors import FoldlabError

if TYPE_CHECKING:
    from foldlab.data import Demo

__all__ = [
    "TIME_CMAP_COLOURS",
    "choose_points",
    "plot_demo",
    "plot_progress",
    "plot_projection",
    "save_figure",
]

# The paper's Fig. 8 colours time "from magenta to red, yellow, green, and blue".
TIME_CMAP_COLOURS = ("magenta", "red", "yellow", "green", "blue")


def choose_points(
    curve: np.ndarray, n: int = 5, mode: str = "changes", min_gap: int | None = None
) -> list[int]:
    """Frame indices to show beside a curve.

    ``mode="changes"``: the frames where the (lightly smoothed) curve changes the most, at least ``min_gap``
    frames apart (default T / (2n)), plus the first and last frame; ``"even"``: evenly spaced frames.
    Returned sorted, at most ``n`` of them (all frames when T <= n).
    """
    c = np.asarray(curve, dtype=np.float64).ravel()
    T = c.size
    if T <= n:
        return list(range(T))
    if mode == "even":
        return sorted({int(round(x)) for x in np.linspace(0, T - 1, n)})
    if mode != "changes":
        raise FoldlabError(f"unknown point mode {mode!r}; accepted: 'changes', 'even'")
    k = max(1, T // 50)
    smooth = np.convolve(c, np.ones(2 * k + 1) / (2 * k + 1), mode="same")
    change = np.abs(np.gradient(smooth))
    gap = max(1, min_gap if min_gap is not None else T // (2 * n))
    chosen = [0, T - 1]
    for idx in np.argsort(-change, kind="stable"):
        if len(chosen) >= n:
            break
        if all(abs(int(idx) - j) >= gap for j in chosen):
            chosen.append(int(idx))
    return sorted(chosen)


def _figure(width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig, path: str | Path) -> Path:
    """Write ``fig`` as PNG (folders created) and return the path."""
    path = Path(path)
    atomic_write_with(path, lambda tmp: fig.savefig(tmp, format="png", bbox_inches="tight"))
    return path


def _add_thumbnails(
    ax,
    points: Sequence[int],
    anchors: np.ndarray,
    frames: np.ndarray,
    boxes,
    boxcoords: str = "offset points",
) -> None:
    from matplotlib.offsetbox import AnnotationBbox, OffsetImage

    zoom = 60.0 / max(frames.shape[1], frames.shape[2])  # ~60 px thumbnails whatever the frame size
    for i, (t, offset) in enumerate(zip(points, boxes, strict=False)):
        box = OffsetImage(frames[t], zoom=zoom)
        ab = AnnotationBbox(
            box,
            tuple(anchors[i]),
            xybox=offset,
            xycoords="data",
            boxcoords=boxcoords,
            pad=0.15,
            arrowprops={"arrowstyle": "->", "color": "0.3", "lw": 0.8},
        )
        ax.add_artist(ab)


def _ring_positions(xy: np.ndarray, points: Sequence[int]) -> list[tuple[float, float]]:
    """Thumbnail places on a ring around the axes (axes fraction), evenly spaced so that none overlap, in
    the angular order of their points around the cloud's centre (arrows do not cross much)."""
    n = len(points)
    if n == 0:
        return []
    centre = xy.mean(axis=0)
    span = np.ptp(xy, axis=0)
    span[span == 0] = 1.0
    rel = (xy[list(points)] - centre) / span
    theta = np.arctan2(rel[:, 1], rel[:, 0])
    order = np.argsort(theta)
    best, best_cost = 0.0, np.inf
    for offset in np.linspace(-np.pi, np.pi, 72, endpoint=False):
        slots = offset + 2 * np.pi * np.arange(n) / n
        cost = np.sum(1 - np.cos(slots - theta[order]))
        if cost < best_cost:
            best, best_cost = offset, cost
    places: list[tuple[float, float]] = [(0.0, 0.0)] * n
    for k, i in enumerate(order):
        phi = best + 2 * np.pi * k / n
        places[i] = (0.5 + 0.44 * np.cos(phi), 0.5 + 0.44 * np.sin(phi))
    return places


def _shade_spans(ax: Any, x: np.ndarray, flags: np.ndarray) -> None:
    """Grey spans over the frames where ``flags`` is set, one legend entry for all of them."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], flags.astype(np.int8), [0]])))
    step = x[1] - x[0] if x.size > 1 else 1.0
    for k, (start, stop) in enumerate(zip(edges[::2], edges[1::2], strict=True)):
        ax.axvspan(x[start] - step / 2, x[stop - 1] + step / 2, color="0.5", alpha=0.2, lw=0,
                   label="off-track alarm" if k == 0 else None)


def plot_progress(
    path: str | Path,
    predicted: np.ndarray,
    true: np.ndarray | None = None,
    *,
    baselines: Mapping[str, np.ndarray] | None = None,
    frames: np.ndarray | None = None,
    points: Sequence[int] | None = None,
    n_points: int = 5,
    fps: float | None = None,
    title: str | None = None,
    band: tuple[np.ndarray, np.ndarray] | None = None,
    off_track: np.ndarray | None = None,
) -> Path:
    """Predicted (and true) progress against time, with frames shown at ``points`` (default: the biggest
    changes of the prediction, as in the paper's Fig. 7). ``frames`` is (T, H, W, 3) uint8 RGB of one camera;
    ``band`` (lower, upper), each (T,), is shaded around the prediction (the confidence band); ``off_track``
    (T,) bool shades the spans the off-track alarm flagged."""
    pred = np.asarray(predicted, dtype=np.float64).ravel()
    T = pred.size
    x = np.arange(T) / fps if fps else np.arange(T)
    fig = _figure(10, 5.2 if frames is not None else 4)
    ax = fig.add_subplot(1, 1, 1)
    if true is not None:
        ax.plot(x, np.asarray(true).ravel(), color="0.2", lw=2, label="true progress")
    for name, curve in (baselines or {}).items():
        ax.plot(x, np.asarray(curve).ravel(), ls="--", lw=1, label=f"{name} baseline")
    if off_track is not None:
        _shade_spans(ax, x, np.asarray(off_track, dtype=bool).ravel())
    if band is not None:
        lo, hi = (np.asarray(b, dtype=np.float64).ravel() for b in band)
        ax.fill_between(x, lo, hi, color="tab:red", alpha=0.18, lw=0, label="confidence band")
    ax.plot(x, pred, color="tab:red", lw=2, label="foldlab")
    ax.set_xlabel("time (s)" if fps else "frame")
    ax.set_ylabel("progress")
    ax.set_xlim(x[0], x[-1] if T > 1 else 1)
    # Headroom above the curves for the thumbnails.
    ax.set_ylim(-0.05, 1.75 if frames is not None else 1.05)
    ax.set_yticks([0, 0.25, 0.5, 0.75, 1.0])
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    if title:
        ax.set_title(title)
    if frames is not None:
        frames = np.asarray(frames)
        if frames.ndim != 4 or frames.shape[0] != T:
            raise FoldlabError(f"frames must be (T={T}, H, W, 3); got {frames.shape}")
        pts = list(points) if points is not None else choose_points(pred, n_points)
        anchors = np.stack([[x[t], pred[t]] for t in pts]) if pts else np.zeros((0, 2))
        # Thumbnails in a band above the curves, evenly spread along x so that close points do not overlap.
        x0, x1 = ax.get_xlim()
        span = x1 - x0
        xs = np.linspace(x0 + 0.07 * span, x1 - 0.07 * span, len(pts)) if len(pts) > 1 else [x0 + span / 2]
        boxes = [(float(bx), 1.42) for bx in xs]
        _add_thumbnails(ax, pts, anchors, frames, boxes, boxcoords="data")
        for t in pts:
            ax.plot([x[t]], [pred[t]], "o", color="tab:red", ms=4)
    path = save_figure(fig, path)
    return path


def plot_projection(
    path: str | Path,
    xy: np.ndarray,
    *,
    colour_by: np.ndarray | None = None,
    labels: np.ndarray | None = None,
    frames: np.ndarray | None = None,
    points: Sequence[int] | None = None,
    n_points: int = 6,
    title: str | None = None,
) -> Path:
    """Scatter of a demo's 2-D projection (T, 2), one point per frame, linked in time order.

    Coloured by ``colour_by`` (e.g. time, magenta -> red -> yellow -> green -> blue as in Fig. 8) or by
    discrete ``labels`` (clusters, Fig. 9); ``frames`` (T, H, W, 3) are shown at ``points``
    (default: evenly spaced).
    """
    from matplotlib.colors import LinearSegmentedColormap

    xy = np.asarray(xy, dtype=np.float64)
    T = xy.shape[0]
    fig = _figure(8, 7)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(xy[:, 0], xy[:, 1], color="0.8", lw=0.6, zorder=1)
    if labels is not None:
        labels = np.asarray(labels)
        uniq = list(dict.fromkeys(labels.tolist()))
        import matplotlib

        cmap = matplotlib.colormaps["tab10"]
        for k, lab in enumerate(uniq):
            m = labels == lab
            ax.scatter(xy[m, 0], xy[m, 1], s=14, color=cmap(k % 10), label=f"cluster {lab}", zorder=2)
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    else:
        values = np.arange(T) if colour_by is None else np.asarray(colour_by)
        cmap = LinearSegmentedColormap.from_list("fold_time", TIME_CMAP_COLOURS)
        sc = ax.scatter(xy[:, 0], xy[:, 1], c=values, cmap=cmap, s=14, zorder=2)
        fig.colorbar(sc, ax=ax, label="frame" if colour_by is None else "time")
    if frames is not None:
        frames = np.asarray(frames)
        pts = list(points) if points is not None else choose_points(np.arange(T), n_points, mode="even")
        _add_thumbnails(ax, pts, xy[pts], frames, _ring_positions(xy, pts), boxcoords="axes fraction")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.margins(0.45 if frames is not None else 0.1)  # room for the ring of thumbnails
    if title:
        ax.set_title(title)
    return save_figure(fig, path)


def plot_demo(
    path: str | Path,
    demo: Demo,
    pred: np.ndarray,
    *,
    n_points: int = 5,
    band: tuple[np.ndarray, np.ndarray] | None = None,
    off_track: np.ndarray | None = None,
) -> Path:
    """``plot_progress`` of one dataset demo: its first camera's frames at the biggest changes (only those
    are decoded), its true progress when labelled, the ``time`` baseline and the confidence ``band``."""
    from foldlab.data import read_frames
    from foldlab.evaluate import baselines

    points = choose_points(pred, n_points)
    cam = next(iter(demo.cameras))
    thumbs = read_frames(demo.cameras[cam], indices=points)
    frames = np.zeros((demo.num_frames, *thumbs.shape[1:]), np.uint8)
    frames[points] = thumbs
    scenario = (demo.meta or {}).get("scenario")
    return plot_progress(
        path,
        pred,
        demo.progress,
        baselines={"time": baselines.time(demo.num_frames)},
        frames=frames,
        points=points,
        fps=demo.fps,
        band=band,
        off_track=off_track,
        title=f"{demo.id}" + (f" ({scenario})" if scenario else "") + f", camera {cam}",
    )
