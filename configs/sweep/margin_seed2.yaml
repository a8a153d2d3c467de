# Issue 11, seventh round, the next question: the quickstart's weakest seed on the shifted look (seed 2: 0.64 at
# 1200 steps; at 800 steps its triplet loss sat at the margin, 0.77 of 0.8, and never took off). Does a smaller
# margin (0.4; Table 2's range is 0.1-0.8) let it take off, without a loss in distribution?
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/margin_seed2.yaml     # run it twice at once for two workers
base: ../experiment/quickstart_round7.yaml   # the quickstart these rounds measured against
space:
  look:
    map:
      default: {data.root: data/synth-default}
      shifted: {data.root: data/synth-shifted60, data.synthesize: null}
  seed:
    map:
      2: {seed_everything: 2, data.seed: 2}
seeds: seed
overrides:
  model.margin: 0.4
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: margin_seed2
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/margin_seed2
