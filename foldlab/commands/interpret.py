"""`foldlab interpret`: what the embedding learned on one demo (UMAP by time, Ward sub-step clusters)."""

from __future__ import annotations

import argparse

from foldlab.commands.options import (
    add_input_options,
    add_model_options,
    add_output_options,
    apply_threads,
    guarded,
    trust_of,
    write_json,
)

HELP = "UMAP projection of one demo's embedding coloured by time (Fig. 8) and Ward sub-step clusters (Fig. 9)"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "demo",
        nargs="+",
        metavar="DEMO",
        help="a demo folder, a demo id of --data's dataset, or one video per camera",
    )
    add_model_options(parser)
    add_output_options(
        parser,
        out_default="interpret",
        out_help="output folder",
        json_help="the sub-step segments and the files written",
    )
    add_input_options(parser, what="videos")
    parser.add_argument(
        "--clusters", type=int, default=5, help="number of Ward clusters (default: 5, the paper's)"
    )
    parser.add_argument(
        "--projection", choices=["umap", "pca"], default="umap", help="2-D projection (default: umap)"
    )
    parser.add_argument(
        "--camera", metavar="CAM", help="camera whose embedding is shown (default: the mean over cameras)"
    )
    parser.add_argument("--seed", type=int, default=0, help="UMAP seed (default: 0)")


def run(args: argparse.Namespace) -> int:
    def go() -> int:
        apply_threads(args)

        from pathlib import Path

        from foldlab.data import read_demo_frames
        from foldlab.errors import FoldlabError
        from foldlab.session import open_model, select_cameras
        from foldlab.tools.interpret import interpret_embeddings
        from foldlab.tools.progress_job import resolve_inputs

        inputs = list(args.demo)
        by_id = len(inputs) == 1 and not Path(inputs[0]).exists()  # a demo id of the dataset
        embedder, index = open_model(
            args.ckpt,
            data=args.data,
            device=args.device,
            cache_dir=args.cache_dir,
            trust=trust_of(args),
            required=by_id,
        )
        if by_id:
            assert index is not None
            if inputs[0] not in index.demos:
                raise FoldlabError(f"{inputs[0]}: neither a file/folder nor a demo id of {index.root}")
            inputs = [str(index.demos[inputs[0]].path)]
        recording = resolve_inputs(inputs, fps=args.fps)
        cams = list(recording.cameras)
        if args.camera_names and embedder.info.cameras:
            select_cameras(embedder.info.cameras, args.camera_names, len(cams))
        else:
            embedder.check_cameras(cams, what=f"{recording.id}")
        frames = read_demo_frames(recording, size=embedder.image_size)
        emb = embedder.embed_frames(frames)
        if args.camera is not None:
            if args.camera not in cams:
                raise FoldlabError(
                    f"--camera {args.camera}: not one of the recording's cameras ({', '.join(cams)})"
                )
            x, shown = emb[cams.index(args.camera)], frames[cams.index(args.camera)]
        else:
            x, shown = emb.mean(axis=0), frames[0]
        result = interpret_embeddings(
            x,
            args.out,
            name=recording.id,
            frames=shown,
            fps=recording.fps,
            n_clusters=args.clusters,
            method=args.projection,
            seed=args.seed,
        )
        if args.json:
            write_json(
                {"recording": recording.id, "segments": result.segments, "files": result.files}, args.json
            )
            if args.json == "-":
                return 0
        print(
            f"{recording.id}: {x.shape[0]} frames, {x.shape[1]}-d embedding; sub-step segments (Ward, "
            f"temporal connectivity):"
        )
        for c, a, b in result.segments:
            print(f"  cluster {c}: frames {a}-{b} ({a / recording.fps:.1f}-{(b + 1) / recording.fps:.1f} s)")
        for kind, path in result.files.items():
            print(f"  {kind}: {path}")
        return 0

    return guarded("interpret", go)
