# Issue 11, tenth round: the quickstart trained and scored on still frames, each camera video replaced by its
# centred temporal median over `window` frames (moving arms fade, what stays put remains), seeds 0, 1, 2 on both
# looks. Its plain runs are sweep/looks_seeds; README "Training", tenth round, has the results (not adopted; the
# 9-frame shifted trials were not run). Write the four datasets first:
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   python benchmarks/median_frames.py data/synth-default data/synth-med9 --window 9
#   python benchmarks/median_frames.py data/synth-shifted60 data/synth-shifted60-med9 --window 9
#   (and the same with 5 for data/synth-med5, data/synth-shifted60-med5)
#   foldlab sweep --config configs/sweep/median_seeds.yaml     # run it twice at once for two workers
base: ../quickstart.yaml
space:
  frames:   # the window and the look: each names its dataset
    map:
      med9: {data.root: data/synth-med9, data.synthesize: null}
      med9_shifted: {data.root: data/synth-shifted60-med9, data.synthesize: null}
      med5: {data.root: data/synth-med5, data.synthesize: null}
      med5_shifted: {data.root: data/synth-shifted60-med5, data.synthesize: null}
  seed:
    map:
      0: {seed_everything: 0, data.seed: 0}
      1: {seed_everything: 1, data.seed: 1}
      2: {seed_everything: 2, data.seed: 2}
seeds: seed
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: median_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/median_seeds
