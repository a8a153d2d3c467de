# Overlay: the quickstart with a detached guide head and the guided aligner, the best recipe over seeds so far.
#   foldlab fit --config quickstart --config experiment/guided
# A second head on the backbone, the guide, is trained with negatives only beyond 2 s: it learns what changes over
# seconds (the task's state), not the arms. Detached, it reads the backbone's features through a stop-gradient, so
# the backbone and main head train exactly as the quickstart's. `guided_dtw` then follows the main half within 5
# expert frames of the guide half's path (0.2 per frame beyond). Over seeds 0, 1, 2 (README "Training", thirteenth
# round): 14.3 verdicts of 19 against the quickstart's 13.7 in distribution, 15.0 against 15.0 on the shifted look,
# the fake fold under 0.1 in every seed; with the noise drawn in the sixteenth round's order, 14.0 against 12.7,
# every run 14 or 15 verdicts where the quickstart's range from 10 to 15 (a floor more than a mean); on the shifted
# look 14.7 (15, 15, 14) against 15.0. It costs 1.25-1.34x the quickstart's training step
# (benchmarks/bench_recipes.py) and 1.17x its whole `foldlab fit` (14 min 39 s against 12 min 29 s side by side on
# a slow day; about 9 minutes on the day the quickstart took 7 min 40 s), so the quickstart stays without it.
# Cheaper versions lost verdicts: on 2 x 2-pooled features (`model.guide_pool: 2`) `speed`, on every other moment
# of a batch (`model.guide_subsample: 2`) nominal (fourteenth round); on a backbone whose last layer is 1 x 1 or
# missing the unseen location, and with 1000 steps instead of 1200 nominal or the unseen location (fifteenth).
model:
  guide_negative_seconds: 2.0
  guide_detached: true
evaluate_args:
  aligner: {name: guided_dtw, max_step: 6, free_step: 2, step_penalty: 0.4, band: 5, weight: 0.2}
