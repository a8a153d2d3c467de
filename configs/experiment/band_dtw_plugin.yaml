# An overlay that uses the example plugin aligner (plugins/band_dtw.py) for the evaluation after fit:
#   foldlab fit --config configs/quickstart.yaml --config configs/experiment/band_dtw_plugin.yaml
plugins: [plugins/band_dtw.py]
evaluate_args:
  aligner: {name: band_dtw}
