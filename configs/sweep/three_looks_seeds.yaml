# The plain quickstart on the three looks (the training look, the shifted look, the camera look), trained and
# tested on each, seeds 0-2: nine checkpoints to score evaluation-only options on (README "Training", twenty-first
# round: smoothing the embeddings over time) without training again.
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab synth data/synth-camera60 --preset camera --train 60 --val 10
#   foldlab sweep --config configs/sweep/three_looks_seeds.yaml     # run it twice at once for two workers
base: ../quickstart.yaml
space:
  seed:
    map:
      0: {seed_everything: 0, data.seed: 0}
      1: {seed_everything: 1, data.seed: 1}
      2: {seed_everything: 2, data.seed: 2}
  look:
    map:
      default: {data.root: data/synth-default}
      camera: {data.root: data/synth-camera60, data.synthesize: null}
      shifted: {data.root: data/synth-shifted60, data.synthesize: null}
seeds: seed
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: three_looks_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/three_looks_seeds
