# foldlab quickstart: the embedded default, on a CPU, in minutes.
#   foldlab fit --config configs/quickstart.yaml
# 1. synthesises the default dataset into data/synth-default when it is missing (`foldlab synth`),
# 2. trains a small TCN embedding on it (time-contrastive triplets, semi-hard mining),
# 3. scores the test split against the experts with the paper's aligner and fusion
#    (runs/quickstart/evaluation/: metrics.json, report.md, progress_<demo>.png).
seed_everything: 0
plugins: []                       # plugin files or folders, imported before this file is parsed
evaluate_after_fit: true
evaluate_args:
  # steps of 2 expert frames free, up to 6 at 0.4 per frame beyond 2: a one-frame look-alike does not make the
  # match jump, a demo 3x faster than the experts is still followed (README "Training", 9th round; paper: 10)
  aligner: {name: progress_dtw, max_step: 6, free_step: 2, step_penalty: 0.4}
  fusion: {name: paper}
  coordinate: arc_length   # label-free; never lost to the paper's j/(M-1) on 7 checkpoints (README, "Training")
trainer:
  accelerator: cpu
  devices: 1
  max_steps: 1200                 # 800 steps learnt the shifted look in 2 seeds of 3; 1200 in all (README "Training")
  val_check_interval: 200         # validate every 200 steps (the sampler's epochs are long)
  check_val_every_n_epoch: null
  log_every_n_steps: 10
  default_root_dir: runs/quickstart
  logger:
    - class_path: lightning.pytorch.loggers.CSVLogger
      init_args: {save_dir: runs/quickstart, name: csv}
    - class_path: foldlab.loggers.WandbLogger      # offline unless WANDB_MODE=online
      init_args: {save_dir: runs/quickstart, project: foldlab, name: quickstart}
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint    # the best embedding on validation
      init_args:
        dirpath: runs/quickstart/checkpoints
        filename: best-{step}
        monitor: val/frac_pos_closer
        mode: max
        save_top_k: 1
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint    # last.ckpt every 100 steps: a killed run resumes
      init_args:                                                 #   with --ckpt_path last
        dirpath: runs/quickstart/checkpoints
        every_n_train_steps: 100
        save_top_k: 0
        save_last: true
    # val/align_kendall at every validation: the val demos aligned with the experts, label-free; it sees what
    # frac_pos_closer does not (a camera's blur and shake: README "Training", nineteenth round). 2.8 s each.
    - class_path: foldlab.evaluate.during_fit.ValAlignment
model:
  # 16 x 16 maps: finer detail than 8 x 8; each image standardised by its own channel statistics (exposure,
  # white balance): on another look the quickstart learns with it and nothing without it (README "Training")
  backbone: {name: small_cnn, reduction: 4, width: 24, standardize: true}
  embedding_dim: 32
  conv_channels: [32, 32, 32, 32]   # lighter than the paper's head (CPU); configs/paper.yaml keeps Fig. 5's sizes
  fc_dim: 512
  miner: {name: semi_hard, positives: all}   # a triplet per (anchor, positive): learns faster early (README)
  margin: 0.4                       # Table 2: [0.1 .. 0.8]; 0.4 > 0.8 on the shifted look (README "Training")
  eps_seconds: 0.5                  # Table 2's 0.5 s; 1 s and 3 s learn slower at this budget
  lr: 1.0e-3
  lr_schedule: cosine               # decays to 0 by max_steps: +0.03 frac_pos_closer over constant (README)
data:
  root: data/synth-default
  synthesize: default             # generate the dataset when root is missing
  image_size: 64
  demos_per_batch: 4
  steps_per_demo: 8               # batch = 4 demos x 8 time steps x 3 cameras = 96 images
  batches_per_epoch: 1000
  val_batches: 10
  num_workers: 0
  # colour jitter, per-camera channel gains and sensor noise; no crop: it slowed learning 2-3x at this budget
  augment: {crop_scale: [1.0, 1.0], gain: 0.15, noise: 0.03}
