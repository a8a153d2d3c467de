# Issue 11, seventh round: the photometric recipe at 1200 steps instead of 800 (still inside the quickstart's
# 10-minute budget on 2 cores), on both looks: trained and tested in distribution and on the shifted look.
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/photometric_long.yaml     # run it twice at once for two workers
base: ../experiment/quickstart_round6.yaml   # the quickstart these rounds measured against
space:
  look:
    map:
      default: {data.root: data/synth-default}
      shifted: {data.root: data/synth-shifted60, data.synthesize: null}
  seed:
    map:
      0: {seed_everything: 0, data.seed: 0}
      2: {seed_everything: 2, data.seed: 2}
seeds: seed
overrides:
  trainer.max_steps: 1200
  model.backbone: {name: small_cnn, reduction: 4, width: 24, standardize: true}
  data.augment: {crop_scale: [1.0, 1.0], gain: 0.15, noise: 0.03}
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: photometric_long
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/photometric_long
