# Issue 11, seventh round, the next question: the `mean+max` head took off fastest on the shifted look
# (sweep/shifted_pool: val 0.25 at step 200 against 0.10). Does it lift the quickstart's weakest seed (seed 2:
# 0.64 on the shifted look at 1200 steps) without a loss in distribution?
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/pool_seed2.yaml     # run it twice at once for two workers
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
  model.pooling: mean+max
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: pool_seed2
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/pool_seed2
