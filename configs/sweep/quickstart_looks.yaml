# Issue 11, seventh round: the quickstart (photometric, 1200 steps) trained and tested on both looks, seed 1;
# seeds 0 and 2 are sweep/photometric_long's (the same recipe).
#   foldlab synth data/synth-shifted60 --preset shifted --train 60 --val 10
#   foldlab sweep --config configs/sweep/quickstart_looks.yaml     # run it twice at once for two workers
base: ../experiment/quickstart_round7.yaml   # the quickstart these rounds measured against
space:
  look:
    map:
      default: {data.root: data/synth-default}
      shifted: {data.root: data/synth-shifted60, data.synthesize: null}
  seed:
    map:
      1: {seed_everything: 1, data.seed: 1}
seeds: seed
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: quickstart_looks
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/quickstart_looks
