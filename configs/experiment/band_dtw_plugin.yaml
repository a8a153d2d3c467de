# Overlay: the evaluation after fit uses the example plugin aligner band_dtw (plugins/band_dtw.py).
#   foldlab fit --config quickstart --config experiment/band_dtw_plugin
# The plugin path is relative to this file, so it resolves in the repository and inside an install.
plugins: [../../plugins/band_dtw.py]
evaluate_args:
  aligner: {name: band_dtw}
