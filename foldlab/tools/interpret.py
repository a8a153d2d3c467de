"""What the embedding has learned, for one demo (paper §6.1, DESIGN.md §7).

* a UMAP projection of the demo's per-frame embeddings to 2-D, coloured by time, with frames shown (Fig. 8);
* agglomerative clustering with Ward linkage and a temporal connectivity matrix (ones on the super- and
  sub-diagonal: only temporal neighbours merge), 5 clusters by default, coloured on the same projection
  (Fig. 9). The clusters are contiguous segments of the demo, numbered in time order: candidate sub-steps.
"""

from __future__ import annotations

import json
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from foldlab.errors import FoldlabError

__all__ = ["Interpretation", "cluster_steps", "interpret_embeddings", "project", "temporal_connectivity"]


def temporal_connectivity(num_frames: int):
    """The (T, T) sparse connectivity matrix with ones on the super- and sub-diagonal."""
    from scipy import sparse

    if num_frames < 2:
        return sparse.csr_matrix((num_frames, num_frames))
    ones = np.ones(num_frames - 1)
    return sparse.diags([ones, ones], [-1, 1], shape=(num_frames, num_frames), format="csr")


def cluster_steps(embeddings: np.ndarray, n_clusters: int = 5) -> np.ndarray:
    """Ward clustering of (T, d) per-frame embeddings with temporal connectivity -> (T,) int labels,
    renumbered so that cluster 0 comes first in time, 1 next, and so on."""
    from sklearn.cluster import AgglomerativeClustering

    x = np.asarray(embeddings, dtype=np.float64)
    if x.ndim != 2:
        raise FoldlabError(f"expected per-frame embeddings (T, d); got shape {x.shape}")
    T = x.shape[0]
    if n_clusters < 1:
        raise FoldlabError(f"n_clusters must be >= 1, got {n_clusters}")
    if T < n_clusters:
        raise FoldlabError(f"a demo of {T} frames cannot be split into {n_clusters} clusters")
    model = AgglomerativeClustering(
        n_clusters=n_clusters, linkage="ward", connectivity=temporal_connectivity(T)
    )
    raw = model.fit_predict(x)
    order = {lab: k for k, lab in enumerate(dict.fromkeys(raw.tolist()))}
    return np.array([order[v] for v in raw.tolist()], dtype=np.int64)


def project(embeddings: np.ndarray, method: str = "umap", seed: int = 0, n_neighbors: int = 15) -> np.ndarray:
    """(T, d) -> (T, 2) with UMAP (the paper's choice; seeded, so repeatable) or PCA (fast)."""
    x = np.asarray(embeddings, dtype=np.float64)
    T = x.shape[0]
    if method not in ("umap", "pca"):
        raise FoldlabError(f"unknown projection {method!r}; accepted: 'umap', 'pca'")
    if method == "umap" and T > 5:
        try:
            import umap
        except ImportError:  # an optional extra: foldlab[interpret]
            warnings.warn(
                "umap-learn is not installed (pip install 'foldlab[interpret]'): projecting with PCA",
                stacklevel=2,
            )
        else:
            with warnings.catch_warnings():
                # umap warns that a seed disables its parallelism and of a future layout change; both known.
                warnings.simplefilter("ignore")
                reducer = umap.UMAP(n_components=2, n_neighbors=min(n_neighbors, T - 1), random_state=seed)
                return np.asarray(reducer.fit_transform(x), dtype=np.float64)
    from sklearn.decomposition import PCA

    if T < 2:
        return np.zeros((T, 2))
    out = PCA(n_components=min(2, x.shape[1], T), random_state=seed).fit_transform(x)
    return np.pad(out, ((0, 0), (0, 2 - out.shape[1])))


@dataclass
class Interpretation:
    """What ``interpret_embeddings`` found and wrote."""

    projection: np.ndarray  # (T, 2)
    clusters: np.ndarray  # (T,) int, in time order
    segments: list[tuple[int, int, int]]  # (cluster, first frame, last frame)
    files: dict[str, Path]


def _segments(labels: np.ndarray) -> list[tuple[int, int, int]]:
    out = []
    start = 0
    for t in range(1, labels.size + 1):
        if t == labels.size or labels[t] != labels[start]:
            out.append((int(labels[start]), start, t - 1))
            start = t
    return out


def interpret_embeddings(
    embeddings: np.ndarray,
    out_dir: str | Path,
    *,
    name: str = "demo",
    frames: np.ndarray | None = None,
    fps: float | None = None,
    n_clusters: int = 5,
    method: str = "umap",
    seed: int = 0,
) -> Interpretation:
    """Project and cluster one demo's (T, d) embeddings; write ``<name>_projection.png`` (by time),
    ``<name>_clusters.png`` (by cluster) and ``<name>_clusters.json`` under ``out_dir``."""
    from foldlab.evaluate.plots import plot_projection

    x = np.asarray(embeddings, dtype=np.float64)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    xy = project(x, method=method, seed=seed)
    labels = cluster_steps(x, n_clusters)
    times = np.arange(x.shape[0]) / fps if fps else None
    files = {
        "projection": plot_projection(
            out / f"{name}_projection.png",
            xy,
            colour_by=times,
            frames=frames,
            title=f"{name}: {method.upper()} of the embedding, coloured by time",
        ),
        "clusters": plot_projection(
            out / f"{name}_clusters.png",
            xy,
            labels=labels,
            frames=frames,
            title=f"{name}: Ward clustering with temporal connectivity ({n_clusters} clusters)",
        ),
    }
    segments = _segments(labels)
    info = {
        "demo": name,
        "method": method,
        "n_clusters": n_clusters,
        "segments": [
            {
                "cluster": c,
                "first_frame": a,
                "last_frame": b,
                **({"start_s": a / fps, "end_s": (b + 1) / fps} if fps else {}),
            }
            for c, a, b in segments
        ],
    }
    files["clusters_json"] = out / f"{name}_clusters.json"
    files["clusters_json"].write_text(json.dumps(info, indent=2))
    return Interpretation(xy, labels, segments, files)
