# Issue 11, twentieth round: the plain quickstart on the camera look (three low viewpoints and a real camera's
# lens) trained twice as long, 2400 steps (the cosine schedule stretched to them), seeds 0-2: are the low
# viewpoints hard, or only slow? Pairs: the same seeds at 1200 steps in sweep/camera_look_seeds (`plain`).
# About 22 minutes a trial two at once on a 2-core CPU: past the quickstart's budget, a GPU's minutes.
#   foldlab synth data/synth-camera60 --preset camera --train 60 --val 10
#   foldlab sweep --config configs/sweep/camera_steps_seeds.yaml     # run it twice at once for two workers
base: ../quickstart.yaml
overrides:
  data.root: data/synth-camera60
  data.synthesize: null
  trainer.max_steps: 2400
space:
  seed:
    map:
      0: {seed_everything: 0, data.seed: 0}
      1: {seed_everything: 1, data.seed: 1}
      2: {seed_everything: 2, data.seed: 2}
seeds: seed
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: camera_steps_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/camera_steps_seeds
