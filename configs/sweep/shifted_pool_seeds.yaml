# Issue 11, seventh round: sweep/shifted_pool's `mean+max` head took off fastest on the shifted look (val
# frac_pos_closer 0.25 at step 200 against the soft-argmax's 0.10); two more seeds of it there.
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/shifted_pool_seeds.yaml     # run it twice at once for two workers
base: ../experiment/quickstart_round6.yaml   # the quickstart these rounds measured against
space:
  pooling:
    map:
      mean+max: {model.pooling: mean+max}
  seed:
    map:
      1: {seed_everything: 1, data.seed: 1}
      2: {seed_everything: 2, data.seed: 2}
seeds: seed
overrides:
  data.root: data/synth-shifted60
  data.synthesize: null
  model.backbone: {name: small_cnn, reduction: 4, width: 24, standardize: true}
  data.augment: {crop_scale: [1.0, 1.0], gain: 0.15, noise: 0.03}
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: shifted_pool_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/shifted_pool_seeds
