# Issue 11, seventh round: sweep/margin_seed2 (margin 0.4) on seed 1, where margin 0.8 gave 0.85 on the shifted look (the third seed).
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/margin_seed1.yaml     # run it twice at once for two workers
base: ../experiment/quickstart_round7.yaml   # the quickstart these rounds measured against
space:
  look:
    map:
      default: {data.root: data/synth-default}
      shifted: {data.root: data/synth-shifted60, data.synthesize: null}
  seed:
    map:
      1: {seed_everything: 1, data.seed: 1}
seeds: seed
overrides:
  model.margin: 0.4
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: margin_seed1
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/margin_seed1
