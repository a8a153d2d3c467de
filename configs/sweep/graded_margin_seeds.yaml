# Issue 11, twelfth round: a graded margin (`model.graded_margin_seconds`), seeds 0, 1, 2 on both looks. The
# eleventh round's window (negatives only beyond 2 s) kept the fake fold flat in every seed but lost the timing
# inside a step: the frames it left out are the ones that order a slow fold. Graded, a negative |dt| seconds from
# its anchor needs only the margin * min(1, |dt| / W): near moments stay ordered, as small distances, and what
# changes over W (the cloth) dominates the embedding. Its plain runs are sweep/looks_seeds; README "Training",
# twelfth round, has the results.
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/graded_margin_seeds.yaml     # run it twice at once for two workers
base: ../quickstart.yaml
space:
  graded:
    map:
      within_2s: {model.graded_margin_seconds: 2.0}
      within_4s: {model.graded_margin_seconds: 4.0}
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
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: graded_margin_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/graded_margin_seeds
