# Issue 11, tenth round: milder random erasing on the quickstart, seeds 0, 1, 2 on both looks. The ninth round's
# erasing (sweep/erase_seeds: a rectangle of 2-15 % of the image in a quarter of the images) raised align_kendall
# in every seed on the training look (0.48 vs 0.42) but stopped the shifted look from learning (val 0.35 vs 0.83).
#   small  a quarter of the images, rectangles of 1-5 % of the image (smaller than the shifted look's shirt)
#   rare   a tenth of the images, the ninth round's rectangles
# Its plain runs are sweep/looks_seeds. README "Training", tenth round, has the `small` trials (not adopted);
# the `rare` ones were not run.
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/erase_mild_seeds.yaml     # run it twice at once for two workers
base: ../quickstart.yaml
space:
  erase:
    map:
      small: {data.augment: {crop_scale: [1.0, 1.0], gain: 0.15, noise: 0.03, erase: 0.25, erase_scale: [0.01, 0.05]}}
      rare: {data.augment: {crop_scale: [1.0, 1.0], gain: 0.15, noise: 0.03, erase: 0.1}}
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
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: erase_mild_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/erase_mild_seeds
