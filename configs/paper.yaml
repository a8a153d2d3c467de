# The paper's setting (Table 1 and Table 2's best values): DenseNet-121 pretrained on ImageNet, 224 px,
# d = 32, eps = 3 s, margin 0.2, lr 1e-3, batch 32, 500 epochs. Meant for a GPU:
#   foldlab fit --config configs/paper.yaml --data.root /path/to/dataset
# "batch 32" counts anchor time steps: 4 demos x 8 time steps, each with all of its cameras.
seed_everything: 0
plugins: []
evaluate_after_fit: true
evaluate_args:
  aligner: {name: progress_dtw, max_step: 10}
  fusion: {name: paper}
trainer:
  accelerator: auto
  devices: auto
  precision: 16-mixed
  max_epochs: 500
  log_every_n_steps: 20
  default_root_dir: runs/paper
  logger:
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: runs/paper, name: csv}
    - class_path: foldlab.loggers.WandbLogger
      init_args: {save_dir: runs/paper, project: foldlab, name: paper}
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint    # the best embedding on validation
      init_args:
        dirpath: runs/paper/checkpoints
        filename: best-{step}
        monitor: val/frac_pos_closer
        mode: max
        save_top_k: 1
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint    # last.ckpt every 500 steps: a killed run resumes
      init_args:                                                 #   with --ckpt_path last
        dirpath: runs/paper/checkpoints
        every_n_train_steps: 500
        save_top_k: 0
        save_last: true
model:
  backbone: {name: densenet121, pretrained: true, freeze: false}
  embedding_dim: 32
  miner: {name: semi_hard}
  margin: 0.2
  eps_seconds: 3.0
  lr: 1.0e-3
  channels_last: true
data:
  root: data/synth-default
  synthesize: default
  image_size: 224
  demos_per_batch: 4
  steps_per_demo: 8
  batches_per_epoch: 100
  val_batches: 20
  num_workers: 8
