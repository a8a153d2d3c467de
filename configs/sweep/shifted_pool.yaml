# Issue 11, seventh round: on the shifted look the round-6 quickstart learns nothing (sweep/shifted_train: val
# frac_pos_closer 0.00). Its soft-argmax head gives where each feature is in the image, which differs from
# camera to camera when they look from very different sides; these heads pool only what is present.
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/shifted_pool.yaml     # run it twice at once for two workers
base: ../experiment/quickstart_round6.yaml   # the quickstart these rounds measured against
space:
  pooling:
    map:
      mean: {model.pooling: mean}
      mean+max: {model.pooling: mean+max}
      soft_argmax+mean: {model.pooling: soft_argmax+mean}
  seed:
    map:
      0: {seed_everything: 0, data.seed: 0}
seeds: seed
overrides:
  data.root: data/synth-shifted60
  data.synthesize: null
  model.backbone: {name: small_cnn, reduction: 4, width: 24, standardize: true}
  data.augment: {crop_scale: [1.0, 1.0], gain: 0.15, noise: 0.03}
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: shifted_pool
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/shifted_pool
