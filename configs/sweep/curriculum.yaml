# Issue 11, round 5: a camera curriculum. The light camera-robust recipe (experiment/camera_robust) breaks the
# arms shortcut and generalises to the shifted set, but turning every camera from step 0 learns the training
# look 2x slower (val frac_pos_closer 0.47 vs 0.87 at 800 steps). Here only a share of the sequences is turned:
#   ramp   no camera changes for 200 batches, then a share rising to all of them at batch 600
#   half   half of the sequences from the first batch
#   foldlab sweep --config configs/sweep/curriculum.yaml     # run it twice at once for two workers
#   python benchmarks/recipes_eval.py --sweep runs/sweeps/curriculum --data DIR_OF_A_SHIFTED_SET
base: ../experiment/quickstart_round6.yaml   # the quickstart these rounds measured against
space:
  recipe:
    map:
      ramp:
        model.backbone: {name: small_cnn, reduction: 4, width: 24, standardize: true}
        data.augment: {crop_scale: [1.0, 1.0], rot90: true, gain: 0.15, noise: 0.03, camera_ramp: [200, 600]}
      half:
        model.backbone: {name: small_cnn, reduction: 4, width: 24, standardize: true}
        data.augment: {crop_scale: [1.0, 1.0], rot90: true, gain: 0.15, noise: 0.03, camera_share: 0.5}
  seed:
    map:
      0: {seed_everything: 0, data.seed: 0}
      1: {seed_everything: 1, data.seed: 1}
seeds: seed
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: curriculum
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/curriculum
