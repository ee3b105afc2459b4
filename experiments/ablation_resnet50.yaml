# Backbone ablation (Fig. 7): ResNet50 trunks instead of DenseNet121.
base: paper.yaml
name: ablation_resnet50
model:
  backbone: resnet50
