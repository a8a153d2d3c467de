# Issue 11, eighth round: a small dataset of another look. The shifted preset as it comes (8 training demos, 6
# val, the same 23 test demos as synth-shifted60): does the quickstart still take off with 8 demos instead of 60,
# and does the smaller margin (sweep/looks_seeds) help there too?
#   foldlab synth data/synth-shifted --preset shifted
#   foldlab sweep --config configs/sweep/small_shifted.yaml     # run it twice at once for two workers
base: ../experiment/quickstart_round7.yaml   # the quickstart these rounds measured against
space:
  margin:
    map:
      '0.8': {model.margin: 0.8}
      '0.4': {model.margin: 0.4}
  seed:
    map:
      0: {seed_everything: 0, data.seed: 0}
seeds: seed
overrides:
  data.root: data/synth-shifted
  data.synthesize: null
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: small_shifted
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/small_shifted
