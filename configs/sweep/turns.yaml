# Issue 11, round 3 of configs/sweep/recipes.yaml: quarter turns per demo instead of per camera.
#   foldlab sweep --config configs/sweep/turns.yaml
#   python benchmarks/recipes_eval.py --sweep runs/sweeps/turns --data DIR_OF_A_SHIFTED_SET
# Round 2's `light` recipe (configs/sweep/camera.yaml) turned every camera of a demo its own way, so a triplet's
# cross-view positives differed in orientation and the network had to learn rotation invariance before it
# could learn time (val frac_pos_closer 0.47 after 800 steps, against 0.87 without camera changes). Here all
# cameras of a demo share one turn (rot90: demo): a triplet's images keep one orientation, demos still differ.
base: ../experiment/quickstart_round6.yaml   # the quickstart these rounds measured against
space:
  recipe:
    map:
      demo_turn:
        model.backbone: {name: small_cnn, reduction: 4, width: 24, standardize: true}
        data.augment: {crop_scale: [1.0, 1.0], rot90: demo, gain: 0.15, noise: 0.03}
  seed:
    map:
      0: {seed_everything: 0, data.seed: 0}
      1: {seed_everything: 1, data.seed: 1}
seeds: seed
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: turns
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/turns
