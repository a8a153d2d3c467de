# Issue 11, thirteenth round: a detached guide head and the guided aligner, seeds 0, 1, 2 on both looks. The
# twelfth round's guide head (sweep/guided_seeds) shared the backbone's gradient and changed what the main
# head learnt (a step timed less well). `model.guide_detached: true` stops the guide's gradient at the
# features: the backbone and main head train exactly as sweep/looks_seeds' plain runs, and the guide head
# learns to read the task's state (negatives only beyond 2 s) from them. README "Training", thirteenth round.
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/guided_detached_seeds.yaml     # run it twice at once for two workers
base: ../quickstart.yaml
space:
  recipe:
    map:
      guide_2s_detached:
        model.guide_negative_seconds: 2.0
        model.guide_detached: true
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
study_name: guided_detached_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/guided_detached_seeds
