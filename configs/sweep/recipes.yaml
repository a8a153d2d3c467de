# Issue 11: rank training recipes over seeds, in distribution and for other cameras.
#   foldlab sweep --config configs/sweep/recipes.yaml          # one worker; run it twice at once for two
# Every trial trains the quickstart with one recipe and one seed, then scores the test split (verdicts, mae,
# the band, align_kendall). results.md gives each recipe's mean and spread over the seeds.
# For the shifted set, score each trial's checkpoint on it afterwards:
#   python benchmarks/recipes_eval.py --sweep runs/sweeps/recipes --data DIR_OF_foldlab_synth_--preset_shifted
#   plain   the quickstart as it is
#   tcc     + TCC's cycle-back loss across the batch's demos (weight 0.1; README "Training", third round)
#   camera  + TCC + camera-robust training: each image standardised by its own channel statistics (exposure,
#           white balance), and per sequence a random quarter turn and mirror, channel gains, grayscale, noise
#           and a full hue rotation (foldlab/data/augment.py)
# Ranked 2026-12-16 (README "Training", fourth round); round 2 of the camera recipe: configs/sweep/camera.yaml.
base: ../experiment/quickstart_round6.yaml   # the quickstart these rounds measured against
space:
  recipe:
    map:
      plain: {model.loss_terms: null}     # the base config (no extra loss term)
      tcc: {model.loss_terms: {tcc: {weight: 0.1}}}
      camera:
        model.loss_terms: {tcc: {weight: 0.1}}
        model.backbone: {name: small_cnn, reduction: 4, width: 24, standardize: true}
        data.augment: {crop_scale: [1.0, 1.0], brightness: 0.4, contrast: 0.4, saturation: 0.5, hue: 0.5,
                       rot90: true, gain: 0.3, grayscale: 0.1, noise: 0.03}
  seed:
    map:
      0: {seed_everything: 0, data.seed: 0}
      1: {seed_everything: 1, data.seed: 1}
      2: {seed_everything: 2, data.seed: 2}
seeds: seed
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: recipes
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/recipes
