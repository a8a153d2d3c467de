# Issue 11, round 6: a milder perspective warp (0.15 instead of sweep/viewpoint's 0.3), on the photometric
# recipe: does less viewpoint change keep the in-distribution precision that 0.3 lost in two of four seeds?
#   foldlab sweep --config configs/sweep/viewpoint_mild.yaml     # run it twice at once for two workers
#   python benchmarks/recipes_eval.py --sweep runs/sweeps/viewpoint_mild --data DIR_OF_A_SHIFTED_SET
base: ../experiment/quickstart_round6.yaml   # the quickstart these rounds measured against
space:
  recipe:
    map:
      persp15:
        model.backbone: {name: small_cnn, reduction: 4, width: 24, standardize: true}
        data.augment: {crop_scale: [1.0, 1.0], gain: 0.15, noise: 0.03, perspective: 0.15}
  seed:
    map:
      0: {seed_everything: 0, data.seed: 0}
      1: {seed_everything: 1, data.seed: 1}
seeds: seed
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: viewpoint_mild
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/viewpoint_mild
