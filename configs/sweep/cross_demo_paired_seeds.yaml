# Issue 11, seventeenth round over five seeds: the plain quickstart and the ramped cross-demo term
# (`experiment/cross_demo`) on the same seeds 0-4 of both looks, compared seed by seed (`paired: recipe`: results.md
# and paired.csv give ramped minus plain within each look). README "Training", seventeenth round: its seeds 0-2 are
# sweep/looks_seeds' and sweep/cross_demo_seeds' runs, its seeds 3 and 4 were run as this file's trials (stop 31).
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/cross_demo_paired_seeds.yaml     # run it twice at once for two workers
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
      3: {seed_everything: 3, data.seed: 3}
      4: {seed_everything: 4, data.seed: 4}
  recipe:
    map:
      plain: {model.margin: 0.4}                              # the quickstart as it is (its margin restated)
      cross_demo_0.2_warm:
        model.loss_terms: {cross_demo: {weight: 0.2, gap: 0.5, warmup: 0.5}}
seeds: seed
paired: recipe
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: cross_demo_paired_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/cross_demo_paired_seeds
