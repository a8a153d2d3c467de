# Issue 11, round 4 of configs/sweep/recipes.yaml: the light camera-robust recipe at 1600 steps.
# experiment/camera_robust's recipe, inside the 10-minute quickstart budget on this 2-core machine: does its
# precision in distribution come back with steps, as the full camera recipe's partly did (sweep/camera's `long`)?
#   foldlab sweep --config configs/sweep/camera_long.yaml     # run it twice at once for two workers
#   python benchmarks/recipes_eval.py --sweep runs/sweeps/camera_long --data DIR_OF_A_SHIFTED_SET
base: ../experiment/quickstart_round6.yaml   # the quickstart these rounds measured against
overrides:
  trainer.max_steps: 1600
space:
  recipe:
    map:
      light_long:
        model.backbone: {name: small_cnn, reduction: 4, width: 24, standardize: true}
        data.augment: {crop_scale: [1.0, 1.0], rot90: true, gain: 0.15, noise: 0.03}
  seed:
    map:
      0: {seed_everything: 0, data.seed: 0}
      1: {seed_everything: 1, data.seed: 1}
seeds: seed
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: camera_long
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/camera_long
