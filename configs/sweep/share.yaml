# Issue 11, round 6. Round 5 (sweep/curriculum) turned half of the sequences (`half`): the fake fold stayed under
# 0.1 and val frac_pos_closer rose from the light recipe's 0.47 to 0.69 at 800 steps. Does a quarter keep the
# first and come closer to the plain recipe's 0.87?
#   foldlab sweep --config configs/sweep/share.yaml     # run it twice at once for two workers
#   python benchmarks/recipes_eval.py --sweep runs/sweeps/share --data DIR_OF_A_SHIFTED_SET
base: ../experiment/quickstart_round6.yaml   # the quickstart these rounds measured against
space:
  recipe:
    map:
      quarter:
        model.backbone: {name: small_cnn, reduction: 4, width: 24, standardize: true}
        data.augment: {crop_scale: [1.0, 1.0], rot90: true, gain: 0.15, noise: 0.03, camera_share: 0.25}
  seed:
    map:
      0: {seed_everything: 0, data.seed: 0}
      1: {seed_everything: 1, data.seed: 1}
      2: {seed_everything: 2, data.seed: 2}
seeds: seed
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: share
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/share
