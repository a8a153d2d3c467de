# Issue 11, nineteenth round: which half of the camera look the quickstart fails on. Its viewpoints with a
# clean lens (camera_views) and its lens effects through the training cameras (camera_lens), the same demos as
# data/synth-camera60 (the same seed draws the same scenes and scripts), the plain quickstart, seed 0
# (README "Training", nineteenth round). Add seeds to the map to judge over seeds.
#   foldlab synth data/synth-camera_views60 --preset camera --look camera_views --train 60 --val 10
#   foldlab synth data/synth-camera_lens60 --preset camera --look camera_lens --train 60 --val 10
#   foldlab sweep --config configs/sweep/camera_parts.yaml     # run it twice at once for two workers
base: ../quickstart.yaml
overrides:
  data.synthesize: null
space:
  look:
    map:
      camera_views: {data.root: data/synth-camera_views60}
      camera_lens: {data.root: data/synth-camera_lens60}
  seed:
    map:
      0: {seed_everything: 0, data.seed: 0}
seeds: seed
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: camera_parts
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/camera_parts
