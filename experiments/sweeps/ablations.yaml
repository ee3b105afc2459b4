# The paper's ablations (Sec. IV-E): backbones and correlation terms, on the paper's setting.
# rearrange sweep experiments/sweeps/ablations.yaml            (sequential; GPU recommended)
name: ablations
runs:
  - config: ../paper.yaml
  - config: ../ablation_resnet50.yaml
  - config: ../ablation_vgg16.yaml
  - config: ../ablation_no_grasp_correlation.yaml
  - config: ../ablation_no_place_depth_correlation.yaml
