# The paper's setting (Sec. IV-B): DenseNet121 trunks, both correlation terms on, 16 rotations,
# 224 x 224 heightmaps, 3000 iterations on 5-object general scenes. Meant for a GPU.
name: paper
iterations: 3000
device: auto
checkpoint_every: 100
env:
  scenario: general
  num_objects: 5
  heightmap_pixels: 224
model:
  backbone: densenet121
  weights: null          # "imagenet" once $TORCH_HOME/hub/checkpoints holds torchvision's file
  mode: faithful
  num_rotations: 16
  grasp_correlation: on
  place_depth_correlation: on
replay:
  capacity: 3000
  batch_size: 2
exploration:
  eps_init: 0.5
  eps_end: 0.1
  anneal_iterations: 2000
