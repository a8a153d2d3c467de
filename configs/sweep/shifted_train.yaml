# Issue 11: does a recipe *learn* on another look? The round-6 quickstart and two recipes, trained and tested on a shifted
# set (other cameras, dim light, tiles, a small dull plaid shirt drawn another way), the stand-in for
# recordings rendered differently from the generator. Make the set once, then run the sweep twice at once:
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/shifted_train.yaml
base: ../experiment/quickstart_round6.yaml   # the quickstart these rounds measured against
space:
  recipe:
    map:
      plain: {data.augment: {crop_scale: [1.0, 1.0]}}   # the quickstart as it is
      photometric:
        model.backbone: {name: small_cnn, reduction: 4, width: 24, standardize: true}
        data.augment: {crop_scale: [1.0, 1.0], gain: 0.15, noise: 0.03}
      persp:
        model.backbone: {name: small_cnn, reduction: 4, width: 24, standardize: true}
        data.augment: {crop_scale: [1.0, 1.0], gain: 0.15, noise: 0.03, perspective: 0.3}
  seed:
    map:
      0: {seed_everything: 0, data.seed: 0}
      1: {seed_everything: 1, data.seed: 1}
seeds: seed
overrides:
  data.root: data/synth-shifted60
  data.synthesize: null
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: shifted_train
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/shifted_train
