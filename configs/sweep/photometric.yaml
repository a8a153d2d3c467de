# Issue 11, round 5: which part of the camera-robust recipe carries the shifted set? The light recipe
# (experiment/camera_robust) without its quarter turns: standardised images, channel gains and sensor noise only.
#   foldlab sweep --config configs/sweep/photometric.yaml     # run it twice at once for two workers
#   python benchmarks/recipes_eval.py --sweep runs/sweeps/photometric --data DIR_OF_A_SHIFTED_SET
base: ../experiment/quickstart_round6.yaml   # the quickstart these rounds measured against
space:
  recipe:
    map:
      photometric:
        model.backbone: {name: small_cnn, reduction: 4, width: 24, standardize: true}
        data.augment: {crop_scale: [1.0, 1.0], gain: 0.15, noise: 0.03}
  seed:
    map:
      0: {seed_everything: 0, data.seed: 0}
      1: {seed_everything: 1, data.seed: 1}
seeds: seed
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: photometric
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/photometric
