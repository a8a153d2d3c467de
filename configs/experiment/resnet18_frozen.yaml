# An overlay: only what differs from the base. Use it after the base config:
#   foldlab fit --config configs/quickstart.yaml --config configs/experiment/resnet18_frozen.yaml
model:
  backbone: {name: resnet18, pretrained: false, freeze: false}
data:
  image_size: 96
