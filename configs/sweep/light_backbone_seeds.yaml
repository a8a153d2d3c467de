# Issue 11, fifteenth round: the detached guide (experiment/guided) on a cheaper backbone, so that it fits the
# quickstart's 10 minutes. The last backbone layer (96 -> 96, 3 x 3 at 16 x 16) is about 45% of the quickstart's
# training step; with a 1 x 1 kernel there (`kernels: [3, 3, 3, 1]`) or without it (`kernels: [3, 3, 3]`) a guided
# step costs 1.04x or 0.93x the quickstart's plain one, against 1.31x with the full backbone
# (benchmarks/bench_recipes.py). Seeds 0, 1, 2 on both looks; the training look comes first in the grid.
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/light_backbone_seeds.yaml     # run it twice at once for two workers
base: ../quickstart.yaml
space:
  look:
    map:
      default: {data.root: data/synth-default}
      shifted: {data.root: data/synth-shifted60, data.synthesize: null}
  recipe:
    map:
      guided_last_1x1:
        model.backbone: {name: small_cnn, reduction: 4, width: 24, standardize: true, kernels: [3, 3, 3, 1]}
        model.guide_negative_seconds: 2.0
        model.guide_detached: true
        evaluate_args.aligner: {name: guided_dtw, max_step: 6, free_step: 2, step_penalty: 0.4, band: 5, weight: 0.2}
      guided_3_layers:
        model.backbone: {name: small_cnn, reduction: 4, width: 24, standardize: true, kernels: [3, 3, 3]}
        model.guide_negative_seconds: 2.0
        model.guide_detached: true
        evaluate_args.aligner: {name: guided_dtw, max_step: 6, free_step: 2, step_penalty: 0.4, band: 5, weight: 0.2}
  seed:
    map:
      0: {seed_everything: 0, data.seed: 0}
      1: {seed_everything: 1, data.seed: 1}
      2: {seed_everything: 2, data.seed: 2}
seeds: seed
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: light_backbone_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/light_backbone_seeds
