"""`foldlab interpret`: what the embedding learned on one demo (UMAP by time, Ward sub-step clusters)."""

from __future__ import annotations

import argparse

from foldlab.commands.evaluate import add_model_options, apply_threads, guarded

HELP = "UMAP projection of one demo's embedding coloured by time (Fig. 8) and Ward sub-step clusters (Fig. 9)"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("demo", nargs="+", metavar="DEMO",
                        help="a demo folder, a demo id of --data's dataset, or one video per camera")
    add_model_options(parser)
    parser.add_argument("--out", default="interpret", metavar="DIR", help="output folder (default: ./interpret)")
    parser.add_argument("--clusters", type=int, default=5, help="number of Ward clusters (default: 5, the paper's)")
    parser.add_argument("--projection", choices=["umap", "pca"], default="umap", help="2-D projection (default: umap)")
    parser.add_argument("--camera", metavar="CAM", help="camera whose embedding is shown (default: the mean over cameras)")
    parser.add_argument("--fps", type=float, help="frame rate when the videos do not state one")
    parser.add_argument("--seed", type=int, default=0, help="UMAP seed (default: 0)")


def run(args: argparse.Namespace) -> int:
    def go() -> int:
        apply_threads(args)

        from pathlib import Path

        import numpy as np

        from foldlab.data import read_frames
        from foldlab.embed import Embedder
        from foldlab.errors import FoldlabError
        from foldlab.tools.interpret import interpret_embeddings
        from foldlab.tools.progress_job import resolve_inputs

        embedder = Embedder.from_checkpoint(args.ckpt, device=args.device, cache_dir=args.cache_dir)
        inputs = list(args.demo)
        if len(inputs) == 1 and not Path(inputs[0]).exists():
            # A demo id of the dataset.
            from foldlab.evaluate.harness import load_index_for

            index = load_index_for(embedder, args.data)
            if inputs[0] not in index.demos:
                raise FoldlabError(f"{inputs[0]}: neither a file/folder nor a demo id of {index.root}")
            inputs = [str(index.demos[inputs[0]].path)]
        recording = resolve_inputs(inputs, fps=args.fps)
        if embedder.info.cameras is None and (args.data or embedder.info.datamodule.get("root")):
            # The checkpoint does not record its cameras: the training dataset tells them.
            from foldlab.evaluate.harness import load_index_for

            try:
                embedder.info.cameras = list(load_index_for(embedder, args.data).cameras)
            except FoldlabError:
                pass  # no dataset at hand: the camera count cannot be checked
        embedder.check_cameras(list(recording.sources), what=f"{recording.name}")
        frames = np.stack([read_frames(s, embedder.image_size, num_frames=recording.num_frames)
                           for s in recording.sources.values()])
        emb = embedder.embed_frames(frames)
        cams = list(recording.sources)
        if args.camera is not None:
            if args.camera not in cams:
                raise FoldlabError(f"--camera {args.camera}: not one of the recording's cameras ({', '.join(cams)})")
            x, shown = emb[cams.index(args.camera)], frames[cams.index(args.camera)]
        else:
            x, shown = emb.mean(axis=0), frames[0]
        result = interpret_embeddings(x, args.out, name=recording.name, frames=shown, fps=recording.fps,
                                      n_clusters=args.clusters, method=args.projection, seed=args.seed)
        print(f"{recording.name}: {x.shape[0]} frames, {x.shape[1]}-d embedding; sub-step segments (Ward, "
              f"temporal connectivity):")
        for c, a, b in result.segments:
            print(f"  cluster {c}: frames {a}-{b} ({a / recording.fps:.1f}-{(b + 1) / recording.fps:.1f} s)")
        for kind, path in result.files.items():
            print(f"  {kind}: {path}")
        return 0

    return guarded("interpret", go)
