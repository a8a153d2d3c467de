# Issue 11, fourteenth round: the detached guide head reading the backbone's features averaged over 2 x 2 cells
# (`model.guide_pool: 2`, 8 x 8 maps instead of 16 x 16), seeds 0, 1, 2 on both looks. The full detached guide
# (sweep/guided_detached_seeds) passed the most verdicts but costs 1.25-1.34x the quickstart's training step;
# pooled, the guide costs 1.07x (benchmarks/bench_recipes.py). The backbone and main head train exactly as
# sweep/looks_seeds' plain runs in both, so only the guide differs. README "Training", fourteenth round.
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/guided_pool_seeds.yaml     # run it twice at once for two workers
base: ../quickstart.yaml
space:
  recipe:
    map:
      guide_2s_detached_pool2:
        model.guide_negative_seconds: 2.0
        model.guide_detached: true
        model.guide_pool: 2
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
study_name: guided_pool_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/guided_pool_seeds
