# Issue 11, seventeenth round: negatives from other demos (`model.loss_terms.cross_demo`), seeds 0, 1, 2 on
# both looks, against sweep/looks_seeds' plain runs of the same seeds (the main loss, data and draws are the
# same; the term only adds triplets whose negative is another demo's frame at least half a demo away), at
# weights 0.2 and 1.
# README "Training", seventeenth round.
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/cross_demo_seeds.yaml     # run it twice at once for two workers
base: ../quickstart.yaml
space:
  recipe:
    map:
      cross_demo_0.2:
        model.loss_terms: {cross_demo: {weight: 0.2, gap: 0.5}}
      cross_demo_1:                                          # run on the training look's seeds 0, 1 only
        model.loss_terms: {cross_demo: {weight: 1.0, gap: 0.5}}
      cross_demo_0.2_warm:                                   # run on seed 0 of each look only
        model.loss_terms: {cross_demo: {weight: 0.2, gap: 0.5, warmup: 0.5}}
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
study_name: cross_demo_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/cross_demo_seeds
