# Issue 11, twelfth round: a guide head and the guided aligner, seeds 0, 1, 2 on both looks. The eleventh round's
# window (negatives only beyond 2 s) kept the fake fold flat in every seed but lost the timing inside a step; the
# plain embedding times a step well but follows the arms. `model.guide_negative_seconds: 2` trains both heads on
# one backbone (the embedding is [main | guide]) and `guided_dtw` follows the main half within a band of the
# guide's path. Its plain runs are sweep/looks_seeds; README "Training", twelfth round, has the results.
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/guided_seeds.yaml     # run it twice at once for two workers
base: ../quickstart.yaml
space:
  recipe:
    map:
      guide_2s:
        model.guide_negative_seconds: 2.0
        evaluate_args.aligner: {name: guided_dtw, max_step: 6, free_step: 2, step_penalty: 0.4, band: 5, weight: 0.2}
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
study_name: guided_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/guided_seeds
