# Issue 11, round 2 of configs/sweep/recipes.yaml: camera-robust training, lighter and longer.
#   foldlab sweep --config configs/sweep/camera.yaml     # run it twice at once for two workers
#   python benchmarks/recipes_eval.py --sweep runs/sweeps/camera --data DIR_OF_A_SHIFTED_SET
# Round 1's `camera` recipe (every camera change at once, 800 steps) generalised (shifted nominal spearman
# 0.96 vs 0.64) but learnt the training look far slower (val frac_pos_closer 0.42 vs 0.87). Here:
#   light   standardised images, quarter turns and mirrors, sensor noise, milder channel gains; the
#           quickstart's own hue and saturation jitter, no grayscale; 800 steps
#   long    round 1's camera recipe (without TCC, which did not win round 1) at 1600 steps: inside the
#           10-minute quickstart budget on 2 cores (README)
base: ../experiment/quickstart_round6.yaml   # the quickstart these rounds measured against
space:
  recipe:
    map:
      light:
        model.backbone: {name: small_cnn, reduction: 4, width: 24, standardize: true}
        data.augment: {crop_scale: [1.0, 1.0], rot90: true, gain: 0.15, noise: 0.03}
      long:
        trainer.max_steps: 1600
        model.backbone: {name: small_cnn, reduction: 4, width: 24, standardize: true}
        data.augment: {crop_scale: [1.0, 1.0], brightness: 0.4, contrast: 0.4, saturation: 0.5, hue: 0.5,
                       rot90: true, gain: 0.3, grayscale: 0.1, noise: 0.03}
  seed:
    map:
      0: {seed_everything: 0, data.seed: 0}
      1: {seed_everything: 1, data.seed: 1}
seeds: seed
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: camera
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/camera
