# A tiny grid (2 x 2 = 4 short runs) on the quickstart config, to try `foldlab sweep` in a few minutes on a CPU:
#   foldlab sweep --config configs/sweep/quick.yaml
#   foldlab sweep --config configs/sweep/quick.yaml &  foldlab sweep --config configs/sweep/quick.yaml   # 2 workers
# Results: runs/sweeps/quick/results.md, results.csv, best_config.yaml (a ready `foldlab fit --config` file).
base: ../quickstart.yaml
overrides:
  data.root: data/synth-quick
  data.synthesize: quick                # generate the small synthetic dataset when it is missing
  data.batches_per_epoch: 100
  trainer.max_steps: 100
  trainer.val_check_interval: 50
space:
  model.lr: [1.0e-3, 1.0e-2]
  model.margin: [0.1, 0.2]
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: quick
pruning: {enabled: false}
heartbeat: {interval: 10, grace: 30}
logger: csv                             # `wandb` to group the runs in W&B (offline unless WANDB_MODE=online)
output_dir: runs/sweeps/quick
