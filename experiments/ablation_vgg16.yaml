# Backbone ablation (Fig. 7): VGG16 trunks instead of DenseNet121.
base: paper.yaml
name: ablation_vgg16
model:
  weights: imagenet    # as the paper (explicit: every config names its weights)
  backbone: vgg16
