# Overlay: camera-robust training, for recordings made with other cameras, light or cloth than the training ones.
#   foldlab fit --config quickstart --config experiment/camera_robust
# The figures below were measured on top of the round-6 quickstart (experiment/quickstart_round6: plain images,
# 800 steps); the quickstart now standardises images and adds gains and noise itself, so this overlay's
# remaining change is the quarter turns.
# Each image standardised by its own channel statistics (exposure, white balance), and per camera sequence a
# random quarter turn and mirror (a camera can be mounted any way round), channel gains and sensor noise
# (foldlab/data/augment.py). Ranked over seeds against the plain quickstart (README "Training", fourth round):
# on the shifted set (`foldlab synth --preset shifted`) it passes 7 verdicts against 1 and follows nominal demos
# (spearman 0.96 vs 0.64), and in distribution a fake fold no longer moves it (rise 0.04-0.08, all seeds), but
# it learns the training look slower (val frac_pos_closer 0.47 vs 0.87 after 800 steps) and counts time worse
# there (nominal mae 0.09 vs 0.03). Give it more steps if the budget allows: at --trainer.max_steps 1600
# (sweep/camera_long) val 0.69, nominal mae 0.049, the fake fold still 0.05, 5.5 shifted verdicts. A compromise
# (README "Training", fifth round): a quarter of the sequences changed, `--data.augment '{crop_scale: [1.0, 1.0],
# rot90: true, gain: 0.15, noise: 0.03, camera_share: 0.25}'`: val 0.80, nominal mae 0.036, shifted nominal spearman 0.90 in all 3 seeds, 2.7 shifted verdicts.
model:
  backbone: {name: small_cnn, reduction: 4, width: 24, standardize: true}
data:
  augment: {crop_scale: [1.0, 1.0], rot90: true, gain: 0.15, noise: 0.03}
