# Issue 11, eighteenth round: the cross_demo term on the detached guide head (`loss_terms.cross_demo.head:
# guide`), seeds 0, 1, 2 on both looks, against sweep/guided_detached_seeds' runs of the same seeds. On the
# main head the term at weight 1 learnt the task's state but lost the timing (seventeenth round); the guide is
# there for the state alone, and detached it cannot change the backbone or the main head: every difference
# from guided_detached_seeds is the guide's, read through guided_dtw. README "Training", eighteenth round.
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/guide_cross_demo_seeds.yaml     # run it twice at once for two workers
base: ../quickstart.yaml
space:
  recipe:
    map:
      guide_2s_detached_cross_demo:
        model.guide_negative_seconds: 2.0
        model.guide_detached: true
        model.loss_terms: {cross_demo: {weight: 1.0, gap: 0.5, head: guide}}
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
study_name: guide_cross_demo_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/guide_cross_demo_seeds
