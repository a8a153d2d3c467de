# The paper's hyper-parameter grid (Table 2, DESIGN.md §6): 4 x 3 x 3 x 3 x 4 x 3 = 1296 training runs.
#   foldlab sweep --config configs/sweep/table2.yaml                       # one worker, SQLite next to the outputs
#   foldlab sweep --config configs/sweep/table2.yaml --storage postgresql://user:pw@host/foldlab   # many machines
#   foldlab sweep --config configs/sweep/table2.yaml --storage journal:/shared/table2.log        # shared disk
# Start as many workers as you have GPUs (each claims grid points until none is left); kill one and start it
# again and it continues. Results: runs/sweeps/table2/results.md, results.csv and best_config.yaml.
# Paper's best: lr 1e-3, batch 32, d 32, eps 3 s, margin 0.2, DenseNet.
base: ../paper.yaml                     # relative to this file (or to the working directory)
overrides:
  trainer.max_steps: 500                # the paper's whole run (Algorithm 1's 500 "epochs" = 500 steps)
space:
  model.lr: [1.0e-4, 1.0e-3, 1.0e-2, 1.0e-1]
  # "batch size" counts anchor time steps (demos_per_batch x steps_per_demo), each with all of its cameras,
  # as configs/paper.yaml does: 32 = 4 demos x 8 time steps (x 3 cameras = 96 images).
  batch_size:
    map:
      16: {data.demos_per_batch: 2, data.steps_per_demo: 8}
      32: {data.demos_per_batch: 4, data.steps_per_demo: 8}
      64: {data.demos_per_batch: 8, data.steps_per_demo: 8}
  model.embedding_dim: [16, 32, 64]
  model.eps_seconds: [0.5, 1.0, 3.0]
  model.margin: [0.1, 0.2, 0.4, 0.8]
  model.backbone.name: [vgg16, resnet18, densenet121]
objective:
  metric: val/frac_pos_closer           # the paper selects on the validation triplet metrics
  direction: maximize
study_name: table2
storage: null                           # default: sqlite:///runs/sweeps/table2/study.db
pruning: {enabled: true, warmup: 150, startup_trials: 5}    # stop runs below the median after 150 steps
heartbeat: {interval: 60, grace: 300, retries: 2}
logger: wandb                           # W&B (offline unless WANDB_MODE=online), runs grouped by study
wandb: {project: foldlab, tags: [table2]}
output_dir: runs/sweeps/table2
