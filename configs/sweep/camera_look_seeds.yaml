# Issue 11, nineteenth round: the plain quickstart and the ramped cross-demo term (`experiment/cross_demo`) on
# the camera look (the training scene through other cameras: low viewpoints, defocus, motion blur, shake,
# exposure drift and JPEG; foldlab.data.synth.looks.CAMERA), trained and tested on it, seeds 0-2, compared seed
# by seed (`paired: recipe`). A second shift, on another axis than the shifted look's: a recipe chosen on one
# shifted look has to hold on this one too (README "Training", nineteenth round).
#   foldlab synth data/synth-camera60 --preset camera --train 60 --val 10
#   foldlab sweep --config configs/sweep/camera_look_seeds.yaml     # run it twice at once for two workers
base: ../quickstart.yaml
overrides:
  data.root: data/synth-camera60
  data.synthesize: null
space:
  seed:
    map:
      0: {seed_everything: 0, data.seed: 0}
      1: {seed_everything: 1, data.seed: 1}
      2: {seed_everything: 2, data.seed: 2}
  recipe:
    map:
      plain: {model.margin: 0.4}                              # the quickstart as it is (its margin restated)
      cross_demo_0.2_warm:
        model.loss_terms: {cross_demo: {weight: 0.2, gap: 0.5, warmup: 0.5}}
seeds: seed
paired: recipe
evaluate: {split: test}
objective: {metric: val/frac_pos_closer, direction: maximize}
study_name: camera_look_seeds
heartbeat: {interval: 30, grace: 120}
logger: csv
plots: false
output_dir: runs/sweeps/camera_look_seeds
