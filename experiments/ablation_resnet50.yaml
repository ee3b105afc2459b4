# Backbone ablation (Fig. 7): ResNet50 trunks instead of DenseNet121.
base: paper.yaml
name: ablation_resnet50
model:
  weights: imagenet    # as the paper (explicit: every config names its weights)
  backbone: resnet50
