# Issue 11, twentieth round: do the augmentation's lens effects (`blur`, `ghost`, `shake`, `flicker`, `jpeg`, as
# in sweep/lens_seeds) undo what a real camera's lens does to the alignment? The camera look's lens half (its
# defocus, motion blur, shake, exposure drift and JPEG through the training cameras), where the plain quickstart
# validates at 0.92 but aligns demos at 0.34 (nineteenth round), trained and tested on it, paired by seed.
#   foldlab synth data/synth-camlens60 --preset camera --look camera_lens --train 60 --val 10
#   foldlab sweep --config configs/sweep/camera_lens_seeds.yaml     # run it twice at once for two workers
base: ../quickstart.yaml
overrides:
  data.root: data/synth-camlens60
  data.synthesize: null
space:
  recipe:
    map:
      lens: {data.augment: {crop_scale: [1.0, 1.0], gain: 0.15, noise: 0.03,
                            blur: 0.02, ghost: 0.5, shake: 0.01, flicker: 0.1, jpeg: [20, 95]}}
      plain: {model.margin: 0.4}                              # the quickstart as it is (its margin restated)
  seed:
    map:
      1: {seed_everything: 1, data.seed: 1}
      0: {seed_everything: 0, data.seed: 0}
seeds: seed
paired: recipe
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: camera_lens_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/camera_lens_seeds
