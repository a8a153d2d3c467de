"""Can the alignment's own cost tell how a camera is mounted? A test-time search over zoom and roll, chosen
per demo by the cost, on a checkpoint's test demos ("Training", nineteenth round).

    python benchmarks/camera_search_probe.py CKPT --data DIR --scenarios nominal tiny_shirt diagonal fake_fold

Every demo's frames are read at their own size and seen through each transform (a centred zoom by Z: the
middle 1/Z of the frame, as a camera nearer the table sees it; a roll by D degrees about the centre), resized
to the model's input, embedded and scored against the experts as they are. For each transform it prints the
median of the candidates' alignment costs (per path cell), the mae and the spearman against the truth; a
transform whose lower cost came with a lower error would let a demo pick its own camera without labels.
Through the public API (``foldlab.load``, the session's embedder and estimator).
"""

from __future__ import annotations

import argparse

import cv2
import numpy as np

import foldlab
from foldlab.data import load_dataset, read_demo_frames
from foldlab.evaluate import metrics as M


def transformed(frame: np.ndarray, zoom: float, roll: float, size: int) -> np.ndarray:
    """``frame`` (H, W, 3) zoomed by ``zoom`` about its centre, rolled by ``roll`` degrees, at ``size``."""
    h, w = frame.shape[:2]
    if roll:
        m = cv2.getRotationMatrix2D((w / 2, h / 2), roll, 1.0)
        frame = cv2.warpAffine(frame, m, (w, h), borderMode=cv2.BORDER_REFLECT)
    if zoom != 1:
        ch, cw = round(h / zoom), round(w / zoom)
        y0, x0 = (h - ch) // 2, (w - cw) // 2
        frame = frame[y0 : y0 + ch, x0 : x0 + cw]
    return cv2.resize(frame, (size, size), interpolation=cv2.INTER_AREA)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("ckpt")
    p.add_argument("--data", required=True)
    p.add_argument("--scenarios", nargs="+", default=["nominal", "speed", "tiny_shirt", "diagonal"])
    p.add_argument("--zooms", nargs="+", type=float, default=[1.4, 2.0], help="centred zooms (beside 1)")
    p.add_argument("--rolls", nargs="+", type=float, default=[45.0, -45.0], help="rolls (deg, at zoom 1)")
    args = p.parse_args(argv)
    metric = foldlab.load(args.ckpt, data=args.data)
    embedder, estimator = metric.session.embedder, metric.session.estimator
    views = [(1.0, 0.0)] + [(z, 0.0) for z in args.zooms if z != 1] + [(1.0, r) for r in args.rolls if r]
    demos = load_dataset(args.data).split("test")
    demos = [d for d in demos if (d.meta or {}).get("scenario") in args.scenarios]
    picked_err, own_err = [], []
    for demo in demos:
        frames = read_demo_frames(demo)
        cells = []
        for zoom, roll in views:
            size = embedder.image_size
            seen = np.stack([[transformed(f, zoom, roll, size) for f in cam] for cam in frames])
            details = estimator.score_details(embedder.embed_frames(seen))
            m = M.progress_metrics(np.asarray(details.progress, np.float64), demo.progress)
            cells.append((float(np.median(details.cost[:, 0])), m["mae"], m["spearman"]))
        best = min(range(len(views)), key=lambda i: cells[i][0])
        picked_err.append(cells[best][1])
        own_err.append(cells[0][1])
        row = "  ".join(
            f"z{z:g} r{r:+g}: cost {c:.3f} mae {e:.3f} rho {s:.2f}{' <' if i == best else ''}"
            for i, ((z, r), (c, e, s)) in enumerate(zip(views, cells, strict=True))
        )
        print(f"{demo.id}: {row}", flush=True)
    print(f"{len(demos)} demos: mae {np.mean(own_err):.3f} as filmed, {np.mean(picked_err):.3f} through the "
          "transform of lowest cost")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
