# Issue 11, ninth round: random erasing (one rectangle in a quarter of the images) on the quickstart, seeds 0, 1, 2
# on both looks, to see whether hiding parts of the scene at random loosens the embedding's hold on the arms; its
# plain runs are sweep/looks_seeds (the third round tried erase 0.5 at 400 steps: learning slowed to val 0.43).
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/erase_seeds.yaml     # run it twice at once for two workers
base: ../quickstart.yaml
space:
  look:
    map:
      default: {data.root: data/synth-default}
      shifted: {data.root: data/synth-shifted60, data.synthesize: null}
  seed:
    map:
      0: {seed_everything: 0, data.seed: 0}
      1: {seed_everything: 1, data.seed: 1}
      2: {seed_everything: 2, data.seed: 2}
seeds: seed
overrides:
  data.augment: {crop_scale: [1.0, 1.0], gain: 0.15, noise: 0.03, erase: 0.25}
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: erase_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/erase_seeds
