# Issue 11, eighth round: the paper's multi-view positives weighted 2x on the quickstart (margin 0.4), scored with
# max_step 2 as the README's figures were, seeds 0, 1, 2 on both looks; its plain runs are sweep/looks_seeds. The third round (400 steps) saw the lowest
# fake-fold and random-motion rises with it, and a slower triplet metric.
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/cross_view.yaml     # run it twice at once for two workers
base: ../quickstart.yaml
space:
  look:
    map:
      default: {data.root: data/synth-default}
      shifted: {data.root: data/synth-shifted60, data.synthesize: null}
  seed:
    map:
      0: {seed_everything: 0, data.seed: 0}
      1: {seed_everything: 1, data.seed: 1}
      2: {seed_everything: 2, data.seed: 2}
seeds: seed
overrides:
  model.loss_terms: {cross_view_weight: 2.0}
  evaluate_args.aligner: {name: progress_dtw, max_step: 2}
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: cross_view
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/cross_view
