# The paper as published (Tables 1-2, Fig. 5, Algorithm 1): DenseNet-121 + 4 conv layers, 224 px, d 32, eps 3 s.
# Meant for a GPU:
#   foldlab fit --config paper --data.root /path/to/dataset --data.synthesize null
# Every value the paper states is here as it states it; README "paper.yaml against the paper" lists, row by row,
# what the paper leaves open, what foldlab chose there, and how quickstart.yaml differs.
seed_everything: 0
plugins: []
evaluate_after_fit: true
evaluate_args:
  aligner: {name: progress_dtw, max_step: 10}   # §5.3: steps of up to 10 frames (~1 s), open end, expert may go back
  fusion: {name: paper}                          # §4.3: reciprocal-cost weights, MAD outlier rejection
  coordinate: time                               # §4.3: expert frame j is progress j / (M - 1)
  cameras: mean                                  # silent on several cameras: their embeddings averaged
trainer:
  accelerator: auto
  devices: auto
  precision: 16-mixed             # not in the paper: GPU speed; `--trainer.precision 32` for full precision
  # Table 1's "500 epochs" as Algorithm 1 defines an epoch: one gradient step on a mini-batch of k anchors.
  max_steps: 500
  val_check_interval: 50          # validation every 50 steps (the sampler's epoch is the whole run)
  check_val_every_n_epoch: null
  log_every_n_steps: 10
  default_root_dir: runs/paper
  logger:
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: runs/paper, name: csv}
    - class_path: foldlab.loggers.WandbLogger
      init_args: {save_dir: runs/paper, project: foldlab, name: paper}
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint    # the best embedding on validation (§5.2:
      init_args:                                                 #   selection on the val triplet metrics)
        dirpath: runs/paper/checkpoints
        filename: best-{step}
        monitor: val/frac_pos_closer
        mode: max
        save_top_k: 1
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint    # last.ckpt every 100 steps: a killed run resumes
      init_args:                                                 #   with --ckpt_path last
        dirpath: runs/paper/checkpoints
        every_n_train_steps: 100
        save_top_k: 0
        save_last: true
model:
  # Fig. 5: the four trainable conv layers are appended to the output of the ImageNet-pretrained DenseNet
  # (out_index -1: its last feature map, 1024 channels at stride 32, 7 x 7 at 224 px), which stays frozen.
  backbone: {name: densenet121, pretrained: true, freeze: true, out_index: -1}
  embedding_dim: 32               # Table 2
  fc_dim: 2048                    # Fig. 5: FC 2048 -> FC 32
  pooling: soft_argmax            # Fig. 5: spatial soft-argmax
  # Algorithm 1: hardest positive, easiest semi-hard negative, anchors without one left out. No curriculum:
  # the window stays d(a,p*) < d(a,n) < d(a,p*) + margin; difficulty rises as the embedding learns.
  miner: {name: semi_hard, schedule: constant, difficulty_start: 0.0, positives: hardest, fallback: skip}
  margin: 0.2                     # Table 2
  eps_seconds: 3.0                # Table 2
  lr: 1.0e-3                      # Table 2, Adam (Table 1)
  lr_schedule: constant
  channels_last: true             # GPU memory layout only
data:
  root: data/synth-default
  synthesize: default             # the paper's data is its own; without --data.root this trains on synth-default
  image_size: 224                 # Table 1
  demos_per_batch: 4              # Table 2's batch of 32 anchors = 4 demos x 8 time steps, each with all cameras
  steps_per_demo: 8
  batches_per_epoch: 500
  val_batches: 20
  num_workers: 8
  augment: false                  # the paper names no augmentation (the datamodule's default is on)
  expert_fraction: 0.05           # §5.1: 5% of the demos are experts
