# Overlay: the quickstart with negatives from other demos, ramped in over the first half of the run.
#   foldlab fit --config quickstart --config experiment/cross_demo
# The paper's triplets never compare two demos. `cross_demo` asks every frame of the batch's other demos that lies
# at least half a demo away (by its place in its demo) to be farther from the anchor than the anchor's hardest
# positive by the margin; its weight rises from 0 to 0.2 over the first 600 of the 1200 steps, so the look is
# learnt before demos are pushed apart (from step 0 it stalled the shifted look). Over seeds 0-4 of each look,
# paired with the quickstart on the same seeds (configs/sweep/cross_demo_seeds.yaml and stop 31's paired sweeps;
# README "Training", seventeenth round): in distribution 14.2 verdicts of 19 against 13.0, align_kendall 0.48
# against 0.44; on the shifted look 14.6 against 14.8, align_kendall 0.57 against 0.54 (higher in every seed),
# validation frac_pos_closer 0.82 against 0.86. Through other cameras (the camera look, seeds 0-2, nineteenth
# round) validation 0.62 against 0.69, lower in every seed, align_kendall level, 9.7 verdicts against 10.0: not
# the quickstart's default. Its cost: one 96 x 96 distance matrix a step.
model:
  loss_terms:
    cross_demo: {weight: 0.2, gap: 0.5, warmup: 0.5}
