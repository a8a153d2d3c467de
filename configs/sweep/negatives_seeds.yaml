# Issue 11, eleventh round: negatives only beyond a window (`model.min_negative_seconds`), seeds 0, 1, 2 on both
# looks. A negative 0.6 s from its anchor differs from it mostly by the arms' pose (the cloth has barely moved),
# so the paper's negatives (every frame more than eps away) teach the embedding the arms; leaving out those
# closer than the window asks it to tell apart only moments between which the task's state has changed. Its
# plain runs are sweep/looks_seeds; README "Training", eleventh round, has the results (there each window ran as
# a study of its own: runs/sweeps/negatives_1s, negatives_15s and, for 2 s, negatives_seeds).
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/negatives_seeds.yaml     # run it twice at once for two workers
base: ../quickstart.yaml
space:
  negatives:
    map:
      beyond_1s: {model.min_negative_seconds: 1.0}
      beyond_1.5s: {model.min_negative_seconds: 1.5}
      beyond_2s: {model.min_negative_seconds: 2.0}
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
objective: {metric: val/frac_pos_closer, direction: maximize}   # the paper's negatives, whatever the window
study_name: negatives_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/negatives_seeds
