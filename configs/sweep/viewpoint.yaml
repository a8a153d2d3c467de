# Issue 11, round 6: viewpoint. On the shifted set's unseen cameras the camera, not the scene, dominates the
# embedding (README "Training", fifth round: cross-view match 0.20-0.38). Does a random perspective warp per
# camera sequence (`augment.perspective`, another camera placement) teach the views to meet?
#   persp          the photometric recipe (sweep/photometric) + perspective 0.3 on every sequence
#   persp_quarter  the quarter recipe (sweep/share) + perspective 0.3 among its camera changes
#   foldlab sweep --config configs/sweep/viewpoint.yaml     # run it twice at once for two workers
#   python benchmarks/recipes_eval.py --sweep runs/sweeps/viewpoint --data DIR_OF_A_SHIFTED_SET
base: ../experiment/quickstart_round6.yaml   # the quickstart these rounds measured against
space:
  recipe:
    map:
      persp:
        model.backbone: {name: small_cnn, reduction: 4, width: 24, standardize: true}
        data.augment: {crop_scale: [1.0, 1.0], gain: 0.15, noise: 0.03, perspective: 0.3}
      persp_quarter:
        model.backbone: {name: small_cnn, reduction: 4, width: 24, standardize: true}
        data.augment: {crop_scale: [1.0, 1.0], rot90: true, gain: 0.15, noise: 0.03, perspective: 0.3,
                       camera_share: 0.25}
  seed:
    map:
      0: {seed_everything: 0, data.seed: 0}
      1: {seed_everything: 1, data.seed: 1}
seeds: seed
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: viewpoint
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/viewpoint
