# Issue 11, fourteenth round: the full detached guide head trained on half of each batch's moments
# (`model.guide_subsample: 2`: every other (demo, time) of a batch, all its cameras, the other half at the next
# step), seeds 0, 1, 2 on both looks. Pooling the guide's input (sweep/guided_pool_seeds) cost the timing; this
# keeps its full maps and channels and cuts its work per step instead. The main head trains exactly as
# sweep/looks_seeds' plain runs. README "Training", fourteenth round.
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/guided_subsample_seeds.yaml     # run it twice at once for two workers
base: ../quickstart.yaml
space:
  recipe:
    map:
      guide_2s_detached_sub2:
        model.guide_negative_seconds: 2.0
        model.guide_detached: true
        model.guide_subsample: 2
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
study_name: guided_subsample_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/guided_subsample_seeds
