# Issue 11, fifteenth round: the detached guide (experiment/guided) trained for 1000 steps instead of 1200, so
# that it fits the quickstart's 10 minutes: at 1.25-1.34x the plain step, 1000 guided steps cost about what
# 1080-1120 plain ones do. The cosine schedule and the miner's curriculum follow max_steps, so this is the
# whole schedule, shorter, not a cut run. Cheaper backbones lost verdicts (sweep/light_backbone_seeds).
# Seeds 0, 1, 2 on both looks; the training look comes first in the grid.
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/guided_1000_seeds.yaml     # run it twice at once for two workers
base: ../quickstart.yaml
space:
  look:
    map:
      default: {data.root: data/synth-default}
      shifted: {data.root: data/synth-shifted60, data.synthesize: null}
  recipe:
    map:
      guided_1000_steps:
        trainer.max_steps: 1000
        model.guide_negative_seconds: 2.0
        model.guide_detached: true
        evaluate_args.aligner: {name: guided_dtw, max_step: 6, free_step: 2, step_penalty: 0.4, band: 5, weight: 0.2}
  seed:
    map:
      0: {seed_everything: 0, data.seed: 0}
      1: {seed_everything: 1, data.seed: 1}
      2: {seed_everything: 2, data.seed: 2}
seeds: seed
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: guided_1000_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/guided_1000_seeds
