# Issue 11, thirteenth round: the detached guide head made lighter, seeds 0, 1, 2 on both looks. The full-size
# detached guide (sweep/guided_detached_seeds) costs 1.34x the quickstart's training step, more than the
# quickstart's 10 minutes allow. A guide of 8 channels and fc 128 (1.04x) lost nominal to counting frames in
# 2 seeds of 2 (stopped there); this one has 16 channels and fc 256 (1.10-1.18x, benchmarks/bench_recipes.py).
# README "Training", thirteenth round.
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/light_guide16_seeds.yaml     # run it twice at once for two workers
base: ../quickstart.yaml
space:
  recipe:
    map:
      light_guide_16:
        model.guide_negative_seconds: 2.0
        model.guide_detached: true
        model.guide_conv_channels: [16, 16, 16, 16]
        model.guide_fc_dim: 256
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
study_name: light_guide16_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/light_guide16_seeds
