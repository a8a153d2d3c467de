# Issue 11, seventh round: the photometric recipe (each image standardised by its own channel statistics,
# channel gains and sensor noise) learns the shifted look where the quickstart learns nothing
# (sweep/shifted_train). In distribution: a third seed of it, and standardisation alone (which part costs?).
#   foldlab sweep --config configs/sweep/standardize.yaml     # run it twice at once for two workers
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
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: standardize
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/standardize
