# Overlay: the quickstart with negatives from other demos, ramped in over the first half of the run.
#   foldlab fit --config quickstart --config experiment/cross_demo
# The paper's triplets never compare two demos. `cross_demo` asks every frame of the batch's other demos that lies
# at least half a demo away (by its place in its demo) to be farther from the anchor than the anchor's hardest
# positive by the margin; its weight rises from 0 to 0.2 over the first 600 of the 1200 steps, so the look is
# learnt before demos are pushed apart (from step 0 it stalled the shifted look). Over seeds 0, 1, 2
# (configs/sweep/cross_demo_seeds.yaml, README "Training", seventeenth round), against the quickstart of the same
# draws: in distribution 13.7 verdicts of 19 against 12.7, align_kendall 0.47 against 0.43, random motion under
# 0.1 in every seed; on the shifted look align_kendall 0.57 against 0.54 but 14.3 verdicts against 15.0. Better in
# distribution, not on the shifted look: the quickstart stays without it. Its cost: one 96 x 96 distance matrix a
# step.
model:
  loss_terms:
    cross_demo: {weight: 0.2, gap: 0.5, warmup: 0.5}
