# Issue 11, twenty-first round: the plain quickstart trained twice as long (2400 steps, the cosine schedule
# stretched to them) on the training look and the shifted look, seeds 0-1: does what the camera look gained from
# twice the steps (twentieth round, configs/sweep/camera_steps_seeds.yaml) hold on the looks the quickstart
# already learns? Pairs: the same seeds at 1200 steps in sweep/three_looks_seeds.
# About 16 minutes a trial two at once with one torch thread each, on a 2-core CPU: a GPU's minutes.
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   OMP_NUM_THREADS=1 foldlab sweep --config configs/sweep/three_looks_steps_seeds.yaml   # twice at once
base: ../quickstart.yaml
overrides:
  trainer.max_steps: 2400
space:
  seed:
    map:
      0: {seed_everything: 0, data.seed: 0}
      1: {seed_everything: 1, data.seed: 1}
  look:
    map:
      default: {data.root: data/synth-default}
      shifted: {data.root: data/synth-shifted60, data.synthesize: null}
seeds: seed
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: three_looks_steps_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/three_looks_steps_seeds
