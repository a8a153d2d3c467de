# Issue 11, twentieth round: the quickstart with the lens effects of a real camera in its augmentation (defocus,
# motion blur from the previous frame, a shaking mount, flickering exposure, JPEG; foldlab/data/augment.py), on
# the three looks, trained and tested on each, seeds 0-2. The plain quickstart's trials on the same seeds are
# the pairs (configs/sweep/looks_seeds.yaml, configs/sweep/camera_look_seeds.yaml): its training is
# deterministic, so they are the same runs (README "Training", twentieth round).
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab synth data/synth-camera60 --preset camera --train 60 --val 10
#   foldlab sweep --config configs/sweep/lens_seeds.yaml     # run it twice at once for two workers
base: ../quickstart.yaml
overrides:
  data.augment: {crop_scale: [1.0, 1.0], gain: 0.15, noise: 0.03,
                 blur: 0.02, ghost: 0.5, shake: 0.01, flicker: 0.1, jpeg: [20, 95]}
space:
  look:
    map:
      camera: {data.root: data/synth-camera60, data.synthesize: null}
      shifted: {data.root: data/synth-shifted60, data.synthesize: null}
      default: {data.root: data/synth-default}
  seed:
    map:
      0: {seed_everything: 0, data.seed: 0}
      1: {seed_everything: 1, data.seed: 1}
      2: {seed_everything: 2, data.seed: 2}
seeds: seed
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: lens_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/lens_seeds
