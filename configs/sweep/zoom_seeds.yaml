# Issue 11, eighteenth round: a camera at another height (`data.augment.zoom`: each camera sequence scaled
# about its centre by a factor in [0.6, 1], the border filled with its mean colour), seeds 0, 1, 2 on both
# looks, against sweep/looks_seeds' plain runs of the same seeds (the quickstart's augmentation otherwise).
# Where the alignment is lost (metrics.json align_kendall_by_scenario) is the tiny shirt (0.2-0.3 against a
# ceiling of 0.98), the diagonal shirt and the unseen location: a shirt of another size in pixels, as a real
# camera mounted higher sees every shirt. README "Training", eighteenth round.
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/zoom_seeds.yaml     # run it twice at once for two workers
base: ../quickstart.yaml
space:
  recipe:
    map:
      zoom_0.6:
        data.augment: {crop_scale: [1.0, 1.0], gain: 0.15, noise: 0.03, zoom: [0.6, 1.0]}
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
study_name: zoom_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/zoom_seeds
