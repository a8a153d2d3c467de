# Overlay: ResNet-18 (timm) at 96 px instead of small_cnn; only what differs from the base.
#   foldlab fit --config quickstart --config experiment/resnet18_frozen
# Random weights here (no download on this machine), so it fine-tunes; with ImageNet weights, freeze it:
#   --model.backbone.pretrained true --model.backbone.freeze true   (or pretrained: PATH to a local file)
model:
  backbone: {name: resnet18, pretrained: false, freeze: false}
data:
  image_size: 96
