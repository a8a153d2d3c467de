# Issue 11, eighth round: the quickstart over seeds 0, 1, 2 on both looks, trained and tested on each: the source
# of the README's seed tables ("What the quickstart gives", "Training", eighth round). results.md has each look's
# mean and spread over the seeds, scored with the quickstart's aligner (max_step 3 in the eighth round, penalised
# steps since the ninth). Re-score a trial with `foldlab evaluate --ckpt ... --max-step S` (or `--aligner ...`) to
# compare aligners on the same embeddings (the README's step tables).
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/looks_seeds.yaml     # run it twice at once for two workers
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
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: looks_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/looks_seeds
