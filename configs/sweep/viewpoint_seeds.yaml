# Issue 11, round 6: two more seeds of sweep/viewpoint's `persp` recipe (photometric + perspective 0.3), which
# led round 6 in distribution (seeds 0, 1: 13 and 12 verdicts, align_kendall 0.45, tiny_shirt 0.92-0.93).
#   foldlab sweep --config configs/sweep/viewpoint_seeds.yaml     # run it twice at once for two workers
#   python benchmarks/recipes_eval.py --sweep runs/sweeps/viewpoint runs/sweeps/viewpoint_seeds --data DIR
base: ../experiment/quickstart_round6.yaml   # the quickstart these rounds measured against
space:
  recipe:
    map:
      persp:
        model.backbone: {name: small_cnn, reduction: 4, width: 24, standardize: true}
        data.augment: {crop_scale: [1.0, 1.0], gain: 0.15, noise: 0.03, perspective: 0.3}
  seed:
    map:
      2: {seed_everything: 2, data.seed: 2}
      3: {seed_everything: 3, data.seed: 3}
seeds: seed
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: viewpoint_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/viewpoint_seeds
