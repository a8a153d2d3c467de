# Issue 11, seventh round: a third seed of sweep/shifted_train's photometric recipe on the shifted look, and
# standardisation alone there.
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/shifted_seeds.yaml
base: ../experiment/quickstart_round6.yaml   # the quickstart these rounds measured against
space:
  recipe:
    map:
      photometric:
        model.backbone: {name: small_cnn, reduction: 4, width: 24, standardize: true}
        data.augment: {crop_scale: [1.0, 1.0], gain: 0.15, noise: 0.03}
      standardize:
        model.backbone: {name: small_cnn, reduction: 4, width: 24, standardize: true}
  seed:
    map:
      2: {seed_everything: 2, data.seed: 2}
seeds: seed
overrides:
  data.root: data/synth-shifted60
  data.synthesize: null
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: shifted_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/shifted_seeds
