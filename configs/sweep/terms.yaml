# Issue 11, eighth round: the label-free loss terms again, on the quickstart of the seventh round (standardised
# images, gains + noise, 1200 steps), on both looks, seed 0 (its plain runs: sweep/photometric_long). TCC at a
# larger weight (0.5; round 4 tried 0.1 on the old recipe: level) aims at align_kendall, cross-view weighting
# (the paper's multi-view positives, 2x) at the fake fold and the arms.
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/terms.yaml     # run it twice at once for two workers
base: ../experiment/quickstart_round7.yaml   # the quickstart these rounds measured against
space:
  terms:
    map:
      tcc: {model.loss_terms: {tcc: {weight: 0.5}}}
      cross_view: {model.loss_terms: {cross_view_weight: 2.0}}
  look:
    map:
      default: {data.root: data/synth-default}
      shifted: {data.root: data/synth-shifted60, data.synthesize: null}
  seed:
    map:
      0: {seed_everything: 0, data.seed: 0}
seeds: seed
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: terms
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/terms
